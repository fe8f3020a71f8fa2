"""Plugin packages for the reliability tests, installed for real: a module and its ``.dist-info`` (with the
``gaitlab`` entry point) written into a folder that the test puts on a gaitlab subprocess's ``PYTHONPATH``,
where ``importlib.metadata`` finds it as it finds any installed distribution."""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Components that return values of the wrong kind (no exception: the checks at the boundary catch them).
BAD_RETURNS = textwrap.dedent('''
    import numpy as np

    from gaitlab.api.hookspecs import hookimpl
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.optimizers.random_search import RandomSearch


    class AskShape(RandomSearch):
        name = "ask-shape"

        def _ask(self):
            return np.zeros((4, 3))


    class AskNan(RandomSearch):
        name = "ask-nan"

        def _ask(self):
            return np.full((4, self.space.size), np.nan)


    class AskWords(RandomSearch):
        name = "ask-words"

        def _ask(self):
            return [["fast", "slow"]]


    class TrajShape(SinCosController):
        name = "traj-shape"

        def _trajectory(self, params, t):
            return np.zeros((params.shape[0], t.size, 2))


    class TrajNan(SinCosController):
        name = "traj-nan"

        def _trajectory(self, params, t):
            return np.full((params.shape[0], t.size, self.n_joints), np.nan)


    class Plain(RandomSearch):
        name = "plain-rs"


    @hookimpl
    def gaitlab_register_optimizers(register):
        register("ask-shape", AskShape)
        register("ask-nan", AskNan)
        register("ask-words", AskWords)
        register("plain-rs", Plain)


    @hookimpl
    def gaitlab_register_controllers(register):
        register("traj-shape", TrajShape)
        register("traj-nan", TrajNan)
''')

#: A plugin whose registration fails at two stages (two hooks raise).
BROKEN_TWICE = textwrap.dedent('''
    from gaitlab.api.hookspecs import hookimpl


    @hookimpl
    def gaitlab_register_optimizers(register):
        raise RuntimeError("optimizer table missing")


    @hookimpl
    def gaitlab_register_controllers(register):
        raise RuntimeError("controller table missing")
''')


def install(site: Path, dist: str, module: str, source: str, entry: str) -> Path:
    """Write ``module.py`` and ``<dist>-0.1.dist-info`` advertising it as the gaitlab plugin ``entry``."""
    site.mkdir(parents=True, exist_ok=True)
    (site / f"{module}.py").write_text(source)
    info = site / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[gaitlab]\n{entry} = {module}\n")
    (info / "top_level.txt").write_text(f"{module}\n")
    return site


def env_with(*sites: Path, **extra: str) -> dict:
    """The environment of a gaitlab subprocess that sees the worktree's gaitlab and the plugin ``sites``."""
    path = os.pathsep.join([str(ROOT), *map(str, sites)])
    return {**os.environ, "PYTHONPATH": path, "GAITLAB_NO_REPORT": "1", "GAITLAB_NO_PLUGIN_COMMANDS": "1", **extra}


def gaitlab_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "gaitlab", *map(str, args)]
