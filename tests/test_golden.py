"""Golden runs: the metrics.jsonl of short runs, recorded before the architecture change of issue 11.

The same seeds must give the same records (all but ``wall_s``) for the GA, random search, CMA-ES and
Q-learning on both engines. Integers, strings and flags must match exactly and scores to 1e-9 relative:
the records are bit-identical on the engine release they were recorded with, but an engine release may
reorder floating-point sums (MuJoCo 4.1 against the 3.x these were recorded with: differences of 1e-15 m),
which is not a change of results. Regenerate only for an intended change of results, and say so in the
commit. Bit-identity itself (same seed, any number of workers) is tested on one engine build elsewhere
(tests/test_executors.py, tests/test_multi.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import start_run


def same(a, b, path="records", rel=1e-9) -> None:
    """Assert that JSON data ``a`` equals ``b``: floats to ``rel`` relative (1e-12 absolute), the rest exactly."""
    if isinstance(b, float) and isinstance(a, (int, float)) and not isinstance(a, bool):
        assert a == pytest.approx(b, rel=rel, abs=1e-12), f"{path}: {a!r} != {b!r}"
    elif isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in b:
            same(a[k], b[k], f"{path}.{k}", rel)
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]", rel)
    else:
        assert a == b and type(a) is type(b), f"{path}: {a!r} != {b!r}"


def test_same_is_strict_where_it_must_be():
    same([{"best": 1.0, "n": 2}], [{"best": 1.0 + 1e-15, "n": 2}])
    for a, b in ([{"best": 1.001}], [{"best": 1.0}]), ([{"n": 3}], [{"n": 2}]), ([{"f": "flipped"}], [{"f": None}]):
        with pytest.raises(AssertionError):
            same(a, b)
        with pytest.raises(AssertionError):
            same(a, b, rel=1e-6)


GOLDEN = json.loads((Path(__file__).parent / "golden" / "metrics.json").read_text())
#: Looser float tolerance per case. CMA-ES samples through the eigendecomposition of its covariance
#: (numpy's LAPACK), whose last bits vary with the BLAS build and the CPU it dispatches to; the episodes
#: then amplify them: a fresh install (numpy 2.4.6) gave 1e-8 relative differences after 2-3 generations
#: on both engines. A change of results moves these numbers by far more (see the test above).
TOLERANCE = {"cmaes": 1e-6}
CASES = {
    "ga": dict(optimizer="ga"),
    "random": dict(optimizer="random"),
    "cmaes": dict(optimizer="cmaes"),
    "qlearning": dict(optimizer="qlearning", controller="poses"),
}


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_metrics(tmp_path, engine, case):
    cfg = RunConfig(backend=engine, generations=3, seed=7, duration=1.5, executor="serial", **CASES[case])
    start_run(cfg, out=tmp_path / "r")
    records = [json.loads(line) for line in (tmp_path / "r" / "metrics.jsonl").read_text().splitlines()]
    for r in records:
        r.pop("wall_s")
    same(records, GOLDEN[f"{engine}-{case}"], rel=TOLERANCE.get(case, 1e-9))
