"""The example third-party plugin package (examples/gaitlab-straight) loads and works through the entry point."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np

from gaitlab.engine import registry as plugins

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "gaitlab-straight"


def test_example_plugin_registers_and_scores(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    real = plugins._entry_points()
    ep = importlib.metadata.EntryPoint("straight", "gaitlab_straight.plugin", "gaitlab")
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [ep])
    registry = plugins.get_registry()
    assert "straight" in registry.names("fitness") and not registry.failures
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    result = start_run(RunConfig(fitness="straight", fitness_config={"drift_weight": 2.0}, generations=2,
                                 duration=2.0), out=tmp_path / "run")
    assert np.isfinite(result.best_score)
    # the penalty applies: the straight score is below the plain forward distance of the same gait
    from gaitlab.runs.store import RunStore

    assert RunStore(result.path).read_metrics()[-1]["best_so_far"] == result.best_score
    distance = registry.get("fitness", "distance")()
    straight = registry.get("fitness", "straight")({"drift_weight": 2.0})
    from gaitlab.backends.mujoco import MujocoBackend
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.robots import hexapod

    robot = hexapod()
    ctrl = SinCosController(robot)
    with MujocoBackend() as be:
        ro = Evaluator(be, be.build(robot), ctrl, distance, duration=3.0)(ctrl.preset("tripod")).rollout
    assert straight(ro)[0] < distance(ro)[0]


def test_example_plugin_adds_a_robot_a_scenario_and_a_measure(monkeypatch, tmp_path):
    """The package's gaitlab_register_robots, gaitlab_register_scenarios and gaitlab_register_measures hooks:
    a long-legged hexapod, a rear-leg loss and a lateral-drift measure, used in one run."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    real = plugins._entry_points()
    ep = importlib.metadata.EntryPoint("straight", "gaitlab_straight.plugin", "gaitlab")
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [ep])
    registry = plugins.get_registry()
    assert not registry.failures
    assert "hexapod-long-legs" in registry.names("robot") and "rear-loss" in registry.names("scenario")
    assert registry.spec("measure", "lateral-drift").plugin == "straight"
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run
    from gaitlab.runs.store import RunStore

    cfg = RunConfig(robot="hexapod-long-legs", scenario="rear-loss", measures=("lateral-drift",), generations=2,
                    duration=2.0)
    comps = build_components(cfg, registry)
    try:
        robot = comps.robot
        assert robot.legs[0].tibia.length == 0.15 and list(robot.present) == [True, True, False, False, True, True]
        res = comps.evaluator(comps.controller.preset("tripod")[None])
        assert res.measures.shape == (1, 1) and res.measures[0, 0] >= 0
    finally:
        comps.close()
    run = start_run(cfg, out=tmp_path / "run")
    rows = RunStore(run.path).read_evaluations()
    assert len(rows) == 16 and rows[0]["measure_labels"] == ["drift"] and len(rows[5]["measures"]) == 1


def test_example_plugin_robot_from_a_model_file_of_another_package(monkeypatch, tmp_path):
    """A third-party package's robot hook returns a robot imported from a model file that a third package
    (Gymnasium) installs; a run uses it by its registered name, with options."""
    import pytest

    pytest.importorskip("gymnasium")
    monkeypatch.syspath_prepend(str(EXAMPLE))
    real = plugins._entry_points()
    ep = importlib.metadata.EntryPoint("straight", "gaitlab_straight.plugin", "gaitlab")
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [ep])
    registry = plugins.get_registry()
    assert registry.spec("robot", "gymnasium-ant").plugin == "straight"
    from gaitlab.engine.robots import build_robot
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    ant = build_robot("gymnasium-ant", registry)
    assert ant.name == "gymnasium-ant" and ant.n_legs == 4 and ant.n_joints == 8
    res = start_run(RunConfig(robot="gymnasium-ant", controller="sine", generations=2, duration=0.5,
                              optimizer_config={"init": "random", "pop_size": 4}), out=tmp_path / "run")
    assert np.isfinite(res.best_score) and res.evaluations == 8
