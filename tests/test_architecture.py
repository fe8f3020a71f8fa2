"""Guards of the architecture (issue 11): one place assembles the evaluation chain, core imports no plugin
module, and capabilities are declared, not probed."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "gaitlab"
PLUGIN_PACKAGES = ("backends", "controllers", "optimizers", "defects", "robots", "reports")
#: Where an Evaluator may be constructed: the episode builder, and the validation report, whose batches carry
#: per-episode noise seeds and sweep defects (a DefectSet of its own) through the same Evaluator and checks.
EVALUATOR_BUILDERS = {"core/episode.py", "reports/validation/simulate.py"}
CAPABILITY_NAMES = ("episodic", "supports_batch", "threads", "timestep", "delayed", "wraps", "target_order",
                    "_comparable", "controller_name", "render", "session")


def _py(folder: Path):
    return sorted(p for p in folder.rglob("*.py"))


def test_the_chain_is_assembled_in_one_place():
    found = {str(p.relative_to(PKG)) for p in _py(PKG) if re.search(r"\bEvaluator\(", p.read_text())}
    assert found <= EVALUATOR_BUILDERS, f"Evaluator built outside the episode builder: {found - EVALUATOR_BUILDERS}"


def test_core_imports_no_plugin_module():
    bad = []
    for path in _py(PKG / "core"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for n in names:
                parts = n.split(".")
                if parts[0] == "gaitlab" and len(parts) > 1 and parts[1] in PLUGIN_PACKAGES + ("plugins",):
                    bad.append(f"{path.relative_to(PKG)}: {n}")
                if parts[0] in ("mujoco", "dm_control", "pybullet"):
                    bad.append(f"{path.relative_to(PKG)}: {n}")
    assert not bad, bad


def test_core_does_not_probe_capabilities():
    names = "|".join(CAPABILITY_NAMES)
    pattern = re.compile(r"""(getattr|hasattr)\([^,]+,\s*["'](""" + names + r""")["']""")
    hits = [f"{p.relative_to(PKG)}:{i + 1}" for p in _py(PKG / "core")
            for i, line in enumerate(p.read_text().splitlines()) if pattern.search(line)]
    assert not hits, hits
