"""The transfer benchmark's arithmetic (engine-free) and, where pydrake is installed, one miniature run of it
with Drake as the third engine (its best gait played on all three)."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

from gaitlab.studies import transfer as tr


def played(**scores):
    return {e: {"score": s, "distance_m": s, "slip_distance_ratio": 0.1, "failure": "flipped" if s == -10 else None}
            for e, s in scores.items()}


def test_ratios_with_three_engines():
    p = played(mujoco=1.0, pybullet=0.5, drake=0.8)
    assert tr.kept("mujoco", p) == {"pybullet": 0.5, "drake": 0.8}
    assert tr.transfer_ratio("mujoco", p) == 0.5  # the worst other engine
    assert tr.transfer_ratio("drake", p) == pytest.approx(0.5 / 0.8)
    assert tr.transfer_ratio("both", p) == 0.5  # worse / better of its own engines (MuJoCo, PyBullet)
    assert tr.transfer_ratio("all", p) == 0.5
    assert tr.transfer_ratio("randomized", p) == 0.5  # evolved on MuJoCo
    assert tr.balance(p) == 0.5
    flipped = played(mujoco=1.0, pybullet=-10, drake=0.8)
    assert tr.transfer_ratio("mujoco", flipped) == 0.0 and tr.balance(flipped) == 0.0
    assert tr.transfer_ratio("drake", played(mujoco=1.0, pybullet=1.0, drake=-0.1)) is None  # own score <= 0
    two = played(mujoco=1.0, pybullet=0.7)  # a row from before Drake: two engines
    assert tr.transfer_ratio("mujoco", two) == 0.7 and tr.kept("both", two) == {}


def test_summary_and_the_evolved_on_played_on_matrix():
    rows = []
    for seed, (m, p, d) in enumerate([(1.0, 0.5, 0.9), (1.2, 0.7, 1.1), (0.8, 0.2, 0.6)]):
        for mode, scores in (("mujoco", (m, p, d)), ("pybullet", (p, 2 * p, d)), ("drake", (d, p, 1.5 * d)),
                             ("both", (m, m, d))):
            rows.append({"scenario": "S1", "mode": mode, "seed": seed, "gaits": 8, "episodes": 8, "wall_s": 1.0,
                         "played": played(**dict(zip(("mujoco", "pybullet", "drake"), scores)))})
    summary = tr.summarise(rows)
    assert [s["mode"] for s in summary] == ["mujoco", "pybullet", "drake", "both"]
    s = summary[0]
    assert s["engines"] == ["mujoco", "pybullet", "drake"] and s["evolved_on"] == ["mujoco"]
    assert s["mujoco_score"] == 1.0 and s["pybullet_kept"] == 0.5 and s["drake_kept"] == 0.9
    assert s["transfer_ratio"] == 0.5
    table = tr.markdown_table(summary)
    assert "| MuJoCo score [m] | PyBullet score [m] | Drake score [m] |" in table
    assert "flipped M / P / D" in table and table.count("\n| S1 |") == 4
    matrix = tr.matrix_table(summary).splitlines()
    assert matrix[2] == "| evolved on \\ played on | MuJoCo | PyBullet | Drake |"
    assert matrix[4] == "| MuJoCo (mujoco) | 1.000 | 0.500 (50 %) | 0.900 (90 %) |"
    assert len([line for line in matrix if line.startswith("| ") and "(" in line.split("|")[1]]) == 3  # no 'both'


def test_no_decision_by_a_plugin_name():
    """What a mode evolves on comes from its run config; no comparison of a name with a built-in's."""
    tree = ast.parse(Path(tr.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for side in [node.left, *node.comparators]:
                assert not (isinstance(side, ast.Constant) and side.value in ("mujoco", "pybullet", "drake", "ga")), \
                    ast.unparse(node)


def test_modes_need_their_engines(monkeypatch, tmp_path):
    from gaitlab.api.errors import ConfigError

    monkeypatch.setattr(tr, "installed", lambda engine, registry=None: engine != "drake")
    assert tr.default_modes() == ["mujoco", "pybullet", "both", "randomized"]
    assert tr.played_engines() == ("mujoco", "pybullet")
    with pytest.raises(ConfigError, match="needs the drake backend"):
        tr.run_transfer(["intact"], ["drake"], [0], 1, tmp_path)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("pydrake") is None, reason="pydrake is not installed")
def test_miniature_benchmark_with_drake(tmp_path):
    data = tr.run_transfer(["intact"], ["drake"], [0], 1, tmp_path, init="tripod", duration=0.5)
    (row,) = data["rows"]
    assert set(row["played"]) == {"mujoco", "pybullet", "drake"}
    # the best gait was evolved on Drake and is replayed there at the same settings: the same score
    assert row["played"]["drake"]["score"] == pytest.approx(row["search_score"]["drake"], abs=1e-9)
    assert set(row["kept"]) == {"mujoco", "pybullet"}
    assert "| Drake (drake) |" in (tmp_path / "transfer.md").read_text()
