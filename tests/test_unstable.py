"""Unstable physics: diverged episodes are flagged in the Rollout, scored as failures, counted in the
metrics, and the run goes on -- on both engines."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.api.types import Rollout
from gaitlab.engine import registry as plugins
from gaitlab.engine.checks import MAX_BASE_SPEED, check_rollout, unstable_episodes
from gaitlab.engine.damage import build_defects
from gaitlab.engine.evaluate import Evaluator
from gaitlab.robots import hexapod


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_exploding_robot_is_flagged_by_the_backend_and_scored_failed(engine, request, absurd_gains):
    backend = request.getfixturevalue(f"{engine}_backend")
    registry = plugins.get_registry()
    defects = build_defects([{"name": "absurd-gains"}], hexapod(), registry)
    controller = registry.get("controller", "sincos")(defects.robot)
    evaluator = Evaluator(backend, backend.build(defects.robot), controller, registry.get("fitness", "distance")(),
                          duration=0.5, defects=defects)
    params = np.concatenate([controller.preset("tripod")[None], controller.space.sample(np.random.default_rng(0), 3)])
    targets = evaluator.targets(params)
    raw = backend.rollout(evaluator.model, targets, 0.01)
    assert raw.unstable.all(), f"{engine} did not flag its own diverged episodes"
    result = evaluator(params)
    assert result.failures == ["unstable"] * 4
    np.testing.assert_array_equal(result.scores, -10.0)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_run_with_an_unstable_robot_completes_with_failures_counted(tmp_path, engine, absurd_gains):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    cfg = RunConfig(backend=engine, defects=({"name": "absurd-gains"},), generations=2, duration=0.5,
                    optimizer_config={"pop_size": 4, "init": "random"}, executor="serial")
    result = start_run(cfg, out=tmp_path / "run")
    assert result.generations == 2 and result.best_score == -10.0
    metrics = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [m["unstable"] for m in metrics] == [4, 4]
    assert all(m["best_score"] == m["min_score"] == -10.0 for m in metrics)
    assert (tmp_path / "run" / "best_gait.json").is_file()


def test_absurd_timestep_run_completes_on_the_command_line(tmp_path):
    """A 50 ms step with MuJoCo's sub-steps off (they would integrate it at 5 ms: tests/test_stiff_servos.py)."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--timestep", "0.05", "--control-dt", "0.05",
                           "--backend-opt", "servo_step_limit=0",
                           "--generations", "2", "--pop-size", "8", "--init", "random", "--duration", "1",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(metrics) == 2 and all(m["unstable"] >= 4 for m in metrics), metrics
    assert "unstable " in proc.stdout
    assert "simulation is unstable" not in proc.stderr  # counted, not printed once per episode


def test_frictionless_floor_stays_stable_on_mujoco(mujoco_backend):
    """A zero-friction pyramidal cone used to make every MuJoCo step diverge (now condim 1)."""
    registry = plugins.get_registry()
    defects = build_defects([{"name": "friction", "factor": 0.0}], hexapod(), registry)
    controller = registry.get("controller", "sincos")(defects.robot)
    evaluator = Evaluator(mujoco_backend, mujoco_backend.build(defects.robot), controller,
                          registry.get("fitness", "distance")(), duration=1.0, defects=defects)
    result = evaluator(controller.space.sample(np.random.default_rng(1), 4))
    assert "unstable" not in result.failures


# ------------------------------------------------------------------------ engine-free detection
def calm_rollout(b=5, t=20, j=18, legs=6) -> dict:
    pos = np.zeros((b, t, 3))
    pos[..., 0] = np.linspace(0.0, 0.2, t)  # 1 m/s forward
    pos[..., 2] = 0.13
    quat = np.zeros((b, t, 4))
    quat[..., 0] = 1.0
    return dict(t=0.01 * np.arange(1, t + 1), base_pos=pos, base_quat=quat, base_start=pos[:, 0].copy(),
                joint_pos=np.zeros((b, t, j)), joint_vel=np.zeros((b, t, j)), joint_torque=np.zeros((b, t, j)),
                foot_pos=np.zeros((b, t, legs, 3)), foot_vel=np.zeros((b, t, legs, 3)),
                foot_contact=np.zeros((b, t, legs), bool), unstable=np.zeros(b, bool), engine="test")


def test_detection_of_nan_thrown_away_shot_up_and_too_fast():
    f = calm_rollout()
    f["joint_pos"][0, 5, 3] = np.nan  # NaN state
    f["base_pos"][1, 7:, 1] = 150.0  # thrown 150 m sideways
    f["base_pos"][2, 9:, 2] = 6.0  # shot into the air
    f["base_pos"][3, 12:, 0] += 1.1 * MAX_BASE_SPEED * 0.01  # one jump faster than any walk
    f["joint_vel"][4, 3, 0] = np.inf
    rollout = Rollout(**f)
    assert unstable_episodes(rollout).tolist() == [True] * 5
    assert not unstable_episodes(Rollout(**calm_rollout())).any()
    checked = check_rollout(rollout, "test", 5, 20, 18, 6)
    assert checked.unstable.all() and not rollout.unstable.any()
