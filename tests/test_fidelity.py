"""Fidelity profiles (issue 16): what ``--fidelity`` resolves to, and a run at ``fast`` re-scored at reference."""

from __future__ import annotations

import json

import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.cli import main
from gaitlab.engine.fidelity import resolve_fidelity, score_key
from gaitlab.engine.registry import get_registry
from gaitlab.runs.build import build_components
from gaitlab.runs.config import RunConfig

#: The profiles benchmarks/fidelity.py chose (docs/performance.md); a change must come with a new study.
MUJOCO_FAST = {"solver_iterations": 10}
MUJOCO_DRAFT = {"timestep": 0.005}


def test_profiles_resolve_to_backend_options():
    reg = get_registry()
    mj = reg.get("backend", "mujoco")
    assert resolve_fidelity(mj, "reference", {}) == {}
    assert resolve_fidelity(mj, "fast", {}) == MUJOCO_FAST
    assert resolve_fidelity(mj, "draft", {}) == MUJOCO_DRAFT
    assert resolve_fidelity(reg.get("backend", "pybullet"), "fast", {}) == {}
    # the user's own options win over the profile's
    assert resolve_fidelity(mj, "fast", {"solver_iterations": 7, "threads": 1}) == {"solver_iterations": 7, "threads": 1}
    with pytest.raises(ConfigError, match="no fidelity profile 'draft'"):  # none measured for PyBullet
        resolve_fidelity(reg.get("backend", "pybullet"), "draft", {})
    assert score_key("mujoco", "reference") == "mujoco" and score_key("mujoco", "fast") == "mujoco@fast"
    comps = build_components(RunConfig(fidelity="fast", duration=0.5, executor="serial"), reg)
    try:  # the run's backend is built with the profile's options
        for key, value in MUJOCO_FAST.items():
            assert getattr(comps.backend.config, key) == value
        assert not comps.evaluator.early_stop
    finally:
        comps.close()


def test_fast_run_records_search_and_reference_scores(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "--fidelity", "fast", "--early-stop", "--generations", "2", "--pop-size", "4", "--init", "random",
               "--duration", "1", "--scenario", "study-heavy", "--executor", "serial", "--quiet", "--out", str(out)])
    assert rc in (0, None)
    assert "re-scored at reference" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["config"]["fidelity"] == "fast" and cfg["config"]["early_stop"] is True
    best = json.loads((out / "best_gait.json").read_text())
    assert set(best["scores"]) == {"mujoco", "mujoco@fast"}
    top = json.loads((out / "top_gaits.json").read_text())["gaits"]
    assert top and all(set(g["scores"]) == {"mujoco", "mujoco@fast"} for g in top)
    status = json.loads((out / "status.json").read_text())
    rescore = status["reference_rescore"]
    assert rescore["fidelity"] == "fast" and rescore["best"]["reference"] == best["scores"]["mujoco"]
    assert [pair[1] for pair in rescore["top"]] == [g["scores"]["mujoco"] for g in top]
    # the recorded reference score is what 'gaitlab eval' (reference by default) measures for the gait
    main(["eval", str(out / "best_gait.json"), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["score"] == best["scores"]["mujoco"]
