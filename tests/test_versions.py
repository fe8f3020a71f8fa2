"""Engine versions: the record, the comparison and the one-line warning of 'gaitlab adapt' on a map made with
other engine versions (gaitlab.engine.versions)."""

from __future__ import annotations

import importlib.metadata

import numpy as np
from click.testing import CliRunner

from gaitlab.engine.versions import ENGINES, engine_versions, version_differences, version_warning


def test_versions_are_read_from_the_installed_distributions():
    v = engine_versions()
    assert v["numpy"] == importlib.metadata.version("numpy") == np.__version__
    assert version_differences(v) == {} and version_warning(v, "map m") is None
    assert version_warning(None, "map m") is None and version_warning({}, "map m") is None  # nothing to compare
    old = {**v, "numpy": "1.0.0", "dm_control": "0.0.1", "gaitlab": "0.0.0"}  # gaitlab itself is not compared
    diff = version_differences(old, installed=v)
    assert set(diff) == {"numpy"} | ({"dm-control"} if "dm-control" in v else set())
    line = version_warning(old, "map m", installed=v)
    assert line.count("\n") == 0 and "numpy 1.0.0 (installed: " in line and "constraints.txt" in line
    assert "(installed: none)" in version_warning({"drake": "0.1"}, "map m", installed={})


def test_adapt_warns_when_the_map_was_made_with_other_engines(tmp_path):
    from gaitlab.cli import cli
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import shipped_maps

    d = load_npz(shipped_maps()["hexapod-square-duty"])
    d["versions"] = {"mujoco": "0.0.1"}
    (tmp_path / "old.npz").write_bytes(dump_npz(d))
    res = CliRunner().invoke(cli, ["adapt", "--scenario", "intact", "--map", str(tmp_path / "old.npz"), "--trials", "1",
                                   "--duration", "0.2", "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    warnings = [ln for ln in res.output.splitlines() if ln.startswith("warning: map old.npz")]
    assert len(warnings) == 1 and "mujoco 0.0.1 (installed: " in warnings[0]


def test_a_map_is_compared_on_the_engines_its_scores_were_made_on():
    from gaitlab.engine.versions import scoring_dists

    assert scoring_dists(("mujoco", "mujoco@fine", "pybullet")) == ("mujoco", "dm-control", "pybullet", "numpy")
    assert scoring_dists(("drake",)) == ("drake", "numpy")
    assert scoring_dists(("someone-elses-engine",)) == ENGINES  # unknown: every engine counts
    recorded = {"mujoco": "0.0.1", "drake": "0.0.2", "numpy": "0.0.3"}
    line = version_warning(recorded, "map m", installed={"mujoco": "3", "numpy": "2"},
                           dists=scoring_dists(("mujoco", "pybullet")))
    assert "mujoco 0.0.1 (installed: 3)" in line and "numpy 0.0.3" in line and "drake" not in line


def test_adapt_does_not_warn_about_an_engine_the_map_was_not_scored_on(tmp_path):
    from gaitlab.cli import cli
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import shipped_maps

    d = load_npz(shipped_maps()["hexapod-square-duty"])  # scored on MuJoCo alone
    d["versions"] = {**engine_versions(), "drake": "0.0.1"}
    (tmp_path / "old.npz").write_bytes(dump_npz(d))
    res = CliRunner().invoke(cli, ["adapt", "--scenario", "intact", "--map", str(tmp_path / "old.npz"), "--trials", "1",
                                   "--duration", "0.2", "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    assert not [ln for ln in res.output.splitlines() if ln.startswith("warning: map old.npz")], res.output
