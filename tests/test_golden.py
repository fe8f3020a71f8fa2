"""Golden runs: the metrics.jsonl of short runs, recorded before the architecture change of issue 11.

The same seeds must give bit-identical records (all but ``wall_s``) for the GA, random search, CMA-ES and
Q-learning on both engines. Regenerate only for an intended change of results, and say so in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitlab.core.runner import RunConfig, start_run

GOLDEN = json.loads((Path(__file__).parent / "golden" / "metrics.json").read_text())
CASES = {
    "ga": dict(optimizer="ga"),
    "random": dict(optimizer="random"),
    "cmaes": dict(optimizer="cmaes"),
    "qlearning": dict(optimizer="qlearning", controller="poses"),
}


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_metrics(tmp_path, engine, case):
    cfg = RunConfig(backend=engine, generations=3, seed=7, duration=1.5, executor="serial", **CASES[case])
    start_run(cfg, out=tmp_path / "r")
    records = [json.loads(line) for line in (tmp_path / "r" / "metrics.jsonl").read_text().splitlines()]
    for r in records:
        r.pop("wall_s")
    assert records == GOLDEN[f"{engine}-{case}"]
