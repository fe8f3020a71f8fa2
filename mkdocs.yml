site_name: gaitlab
site_description: Evolve and learn gaits for damaged legged robots, cross-validated on MuJoCo and PyBullet.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Tutorials:
      - Evolve a gait: tutorials/evolve-a-gait.md
      - Damage and recover: tutorials/damage-and-recover.md
      - Validate on two engines: tutorials/validate-on-two-engines.md
      - Write a plugin: tutorials/write-a-plugin.md
  - How-to:
      - Controllers (gait laws): controllers.md
      - Defects and damage scenarios: defects.md
      - Optimizers: optimizers.md
      - Robots (parametric and imported): robot.md
      - Validation on several engines: validation.md
      - Gaits that transfer: transfer.md
      - Gymnasium environment: gymnasium.md
      - Plugins: plugins.md
  - Reference:
      - Architecture: architecture.md
      - Reliability: reliability.md
      - Performance: performance.md
      - API (gaitlab.api): api.md
  - Benchmarks:
      - Damage recovery: benchmarks.md
      - Transfer tables: bench/transfer.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
