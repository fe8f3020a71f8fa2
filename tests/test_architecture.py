"""Guards of the architecture (docs/architecture.md): no import cycle, a kernel that imports no plugin, no
probing of components, no decision by a plugin's name in the kernel and runs, one episode builder and one
gait-to-episode function.

Each check is a function of a source tree that returns its violations; each is run on the real tree (none
allowed) and on a copy with one planted violation (which it must find), so that no check passes vacuously.
"""

from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "gaitlab"
#: The kernel: the contracts and the evaluation engine.
KERNEL = ("api", "engine")
#: What the kernel may import of gaitlab: itself, and the engine the plain-data file formats.
KERNEL_MAY_IMPORT = {"api": ("api",), "engine": ("api", "formats", "engine")}
ENGINES = ("mujoco", "dm_control", "pybullet", "pydrake")
#: Where an Evaluator may be constructed: the episode builder, and the validation report, whose batches carry
#: per-episode noise seeds and sweep defects (a DefectSet of its own) through the same Evaluator and checks.
EVALUATOR_BUILDERS = {"engine/episode.py", "reports/validation/simulate.py"}
#: The one function that turns a gait file (plus options) into an episode.
GAIT_EPISODE = "engine/gait_episode.py"
#: The one Markdown table writer, and the modules still writing their own (to move to it).
TABLE_WRITER = "reports/tables.py"
OWN_TABLES = {"studies/adapt.py", "studies/transfer.py"}
#: Probes of objects that are not gaitlab components (the thread-local caches of a backend, an installed
#: library's version-dependent fields, an entry point's optional distribution): path -> the attribute names.
NOT_COMPONENTS = {
    "backends/mujoco.py": {"datas", "player"},  # threading.local slots of this backend's own worker threads
    "backends/render_mujoco.py": {"light_type"},  # a field of mujoco.MjModel that MuJoCo >= 3.3 has
    "engine/executors/workers.py": {"evaluators"},  # threading.local slot of a worker's evaluator cache
    "engine/registry.py": {"dist"},  # importlib.metadata.EntryPoint.dist (None for some installers)
    "optimizers/cmaes.py": {"sm", "randn"},  # pycma's internal sampler, whose layout differs by version
}

#: Where nothing is decided by a plugin's name: the kernel and the runs (behaviour comes from declared
#: attributes; a default value may still name a built-in).
NO_NAME_DECISIONS = ("api", "engine", "runs")
#: Plugin kinds whose registered names are looked for. Defect, measure, scenario and executor names double as
#: keys of other things (the randomised range 'latency', a defect's claim 'friction', the backend option
#: 'threads'), so they are not.
NAMED_KINDS = ("backend", "controller", "optimizer", "robot", "fitness")
#: Built-in names that are not plugins: the built-in controllers' starting preset.
BUILTIN_PRESETS = {"tripod"}


def _modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module under ``root``'s ``gaitlab`` package."""
    out = {}
    for path in sorted((root / "gaitlab").rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """gaitlab modules that ``path`` (module ``name``) imports anywhere, lazy imports inside functions
    included: ``from a.b import c`` is the module ``a.b.c`` where that is a module, else ``a.b``."""
    out = set()
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                pkg = pkg[: len(pkg) - node.level + 1]
                base = ".".join(pkg + ([node.module] if node.module else []))
            for alias in node.names:
                full = f"{base}.{alias.name}"
                out.add(full if full in modules else base)
    return {m for m in out if m in modules and m != name}


def import_graph(root: Path) -> dict[str, set[str]]:
    modules = _modules(root)
    return {name: _imports(path, name, modules) for name, path in modules.items()}


def import_cycles(root: Path) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    graph = import_graph(root)
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def kernel_violations(root: Path) -> list[str]:
    """Imports of the kernel (api, engine) that leave it: plugins, runs, studies, the CLI, or an engine."""
    bad = []
    modules = _modules(root)
    for name, path in modules.items():
        parts = name.split(".")
        if len(parts) < 2 or parts[1] not in KERNEL:
            continue
        allowed = KERNEL_MAY_IMPORT[parts[1]]
        for node in ast.walk(ast.parse(path.read_text())):
            targets = ([a.name for a in node.names] if isinstance(node, ast.Import)
                       else [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level else [])
            for t in targets:
                tp = t.split(".")
                if tp[0] in ENGINES or (tp[0] == "gaitlab" and len(tp) > 1 and tp[1] not in allowed):
                    bad.append(f"{name}: imports {t}")
    return bad


_PROBE = re.compile(r"""\b(hasattr\(\s*[^,()]+,\s*["'](\w+)["']\s*\)|getattr\(\s*[^,()]+,\s*["'](\w+)["']\s*,)""")


def probes(root: Path) -> list[str]:
    """``hasattr(x, "name")`` and ``getattr(x, "name", default)`` in the package and in benchmarks/: a caller
    asking a component whether it has something, where the contract should declare it."""
    hits = []
    for path in sorted(list((root / "gaitlab").rglob("*.py")) + list((root / "benchmarks").rglob("*.py"))):
        rel = str(path.relative_to(root / "gaitlab")) if path.is_relative_to(root / "gaitlab") else str(
            path.relative_to(root))
        for i, line in enumerate(path.read_text().splitlines()):
            for m in _PROBE.finditer(line):
                attr = m.group(2) or m.group(3)
                if attr not in NOT_COMPONENTS.get(rel, ()):
                    hits.append(f"{rel}:{i + 1}: {m.group(1)}")
    return hits


def builtin_names() -> set[str]:
    """The registered names of the plugin kinds of :data:`NAMED_KINDS`, and the built-in presets."""
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    return {n for kind in NAMED_KINDS for n in registry.names(kind)} | BUILTIN_PRESETS


def _strings(node: ast.AST, constants: dict[str, set[str]]) -> set[str]:
    """The string constants ``node`` stands for: a literal, a tuple / list / set of them, or a module-level
    name bound to one (``MAP_OPTIMIZERS = ("ite", "map-ga")``)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return set().union(*(_strings(e, constants) for e in node.elts)) if node.elts else set()
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("set", "frozenset", "tuple") \
            and node.args:
        return _strings(node.args[0], constants)
    if isinstance(node, ast.Name):
        return constants.get(node.id, set())
    return set()


def name_decisions(root: Path, names: set[str]) -> list[str]:
    """Comparisons (``==``, ``!=``, ``in``, ``match`` cases) with one of ``names`` in the modules of
    :data:`NO_NAME_DECISIONS`: a decision by a plugin's name where a declared attribute should decide."""
    hits = []
    for sub in NO_NAME_DECISIONS:
        for path in sorted((root / "gaitlab" / sub).rglob("*.py")):
            tree = ast.parse(path.read_text())
            constants = {}
            for node in tree.body:
                if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
                    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                    for t in targets:
                        if isinstance(t, ast.Name):
                            constants[t.id] = _strings(node.value, {})
            rel = path.relative_to(root / "gaitlab")
            for node in ast.walk(tree):
                operands = ([node.left, *node.comparators] if isinstance(node, ast.Compare)
                            else [node.value] if isinstance(node, ast.MatchValue) else [])
                found = set().union(*(_strings(o, constants) for o in operands)) & names if operands else set()
                hits.extend(f"{rel}:{node.lineno}: {name!r}" for name in sorted(found))
    return hits


def table_writers(root: Path) -> set[str]:
    """Modules that write a Markdown table's separator row (``|---|``) themselves."""
    pkg = root / "gaitlab"
    return {str(p.relative_to(pkg)) for p in pkg.rglob("*.py") if re.search(r"\|-{3}", p.read_text())}


def evaluator_builders(root: Path) -> set[str]:
    pkg = root / "gaitlab"
    return {str(p.relative_to(pkg)) for p in pkg.rglob("*.py") if re.search(r"\bEvaluator\(", p.read_text())}


def gait_episode_builders(root: Path) -> set[str]:
    """Modules outside the gait-to-episode function that read a gait and write its EpisodeSpec themselves."""
    pkg = root / "gaitlab"
    out = set()
    for p in pkg.rglob("*.py"):
        text = p.read_text()
        if re.search(r"\b(load_gait|gait_from_json)\(", text) and re.search(r"\bEpisodeSpec\(", text):
            out.add(str(p.relative_to(pkg)))
    return out - {GAIT_EPISODE}


# --------------------------------------------------------------------------------- the real tree
def test_no_import_cycle():
    assert import_cycles(ROOT) == []


def test_the_kernel_imports_no_plugin_module_and_no_engine():
    assert kernel_violations(ROOT) == []


def test_no_component_is_probed():
    assert probes(ROOT) == []


def test_the_kernel_and_runs_decide_nothing_by_a_plugin_name():
    names = builtin_names()
    assert {"mujoco", "pybullet", "ga", "ite", "map-ga", "sincos", "hexapod", "tripod"} <= names
    assert name_decisions(ROOT, names) == []


def test_the_chain_is_assembled_in_one_place():
    found = evaluator_builders(ROOT)
    assert found <= EVALUATOR_BUILDERS, f"Evaluator built outside the episode builder: {found - EVALUATOR_BUILDERS}"


def test_one_function_turns_a_gait_file_into_an_episode():
    assert (PKG / GAIT_EPISODE).exists()
    assert gait_episode_builders(ROOT) == set()


def test_markdown_tables_have_one_writer():
    from gaitlab.reports.tables import markdown_table

    assert markdown_table(["a", "b|c"], [[1, "x|y"]]) == "| a | b\\|c |\n|---|---|\n| 1 | x\\|y |\n"
    assert table_writers(ROOT) - OWN_TABLES == {TABLE_WRITER}


def test_no_module_is_over_600_lines():
    long = {str(p.relative_to(ROOT)): n for p in PKG.rglob("*.py") if (n := len(p.read_text().splitlines())) > 600}
    assert not long, long


# ------------------------------------------------------------------------------ planted violations
@pytest.fixture(scope="module")
def planted_tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("tree")
    shutil.copytree(PKG, root / "gaitlab", ignore=shutil.ignore_patterns("__pycache__", "data"))
    (root / "benchmarks").mkdir()
    return root


def _plant(path: Path, text: str):
    original = path.read_text()
    path.write_text(original + text)
    return original


def test_a_planted_lazy_import_cycle_is_found(planted_tree):
    path = planted_tree / "gaitlab/api/errors.py"
    original = _plant(path, "\n\ndef _late():\n    from gaitlab.api.faults import PluginFault  # noqa\n")
    try:
        cycles = import_cycles(planted_tree)
    finally:
        path.write_text(original)
    assert any({"gaitlab.api.errors", "gaitlab.api.faults"} <= set(c) for c in cycles), cycles


def test_a_planted_kernel_import_of_a_plugin_is_found(planted_tree):
    path = planted_tree / "gaitlab/engine/evaluate.py"
    original = _plant(path, "\n\ndef _late():\n    import gaitlab.backends.mujoco  # noqa\n")
    try:
        bad = kernel_violations(planted_tree)
    finally:
        path.write_text(original)
    assert bad == ["gaitlab.engine.evaluate: imports gaitlab.backends.mujoco"]


def test_a_planted_probe_is_found(planted_tree):
    path = planted_tree / "gaitlab/runs/loop.py"
    original = _plant(path, "\n\ndef _late(robot):\n    return hasattr(robot, 'legs')\n")
    try:
        hits = probes(planted_tree)
    finally:
        path.write_text(original)
    assert len(hits) == 1 and hits[0].startswith("runs/loop.py:") and "'legs'" in hits[0], hits


def test_a_planted_decision_by_a_plugin_name_is_found(planted_tree):
    path = planted_tree / "gaitlab/runs/loop.py"
    original = _plant(path, "\n\ndef _late(cfg):\n    return cfg.optimizer in ('ite', 'map-ga')\n")
    planted = planted_tree / "gaitlab/engine/evaluate.py"
    original2 = _plant(planted, "\n\nTHREADED = frozenset({'mujoco'})\n\n\ndef _late2(backend):\n"
                                "    return backend.name not in THREADED or backend.name == 'no-such-plugin'\n")
    try:
        hits = name_decisions(planted_tree, builtin_names())
    finally:
        path.write_text(original)
        planted.write_text(original2)
    assert len(hits) == 3, hits
    assert hits[0].startswith("engine/evaluate.py:") and hits[0].endswith("'mujoco'"), hits
    assert [h.split(": ")[1] for h in hits[1:]] == ["'ite'", "'map-ga'"] and hits[1].startswith("runs/loop.py:"), hits


def test_a_planted_table_writer_is_found(planted_tree):
    path = planted_tree / "gaitlab/reports/plots.py"
    original = _plant(path, "\n\ndef _late(rows):\n    return '| a |\\n|---|\\n' + rows\n")
    try:
        found = table_writers(planted_tree)
    finally:
        path.write_text(original)
    assert "reports/plots.py" in found


def test_a_planted_second_builder_is_found(planted_tree):
    path = planted_tree / "gaitlab/cli/render.py"
    original = _plant(path, "\n\ndef _late(spec):\n    return Evaluator(spec)  # noqa\n")
    planted = planted_tree / "gaitlab/cli/tools.py"
    original2 = _plant(planted, "\n\ndef _late2(p):\n    return EpisodeSpec(controller=load_gait(p).controller)  # noqa\n")
    try:
        builders, gait_fns = evaluator_builders(planted_tree), gait_episode_builders(planted_tree)
    finally:
        path.write_text(original)
        planted.write_text(original2)
    assert "cli/render.py" in builders and gait_fns == {"cli/tools.py"}
