"""Q-learning of a discrete pose gait on the backends' step interface, through `gaitlab run`."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.controllers.poses import PosesController
from gaitlab.engine.evaluate import Evaluator
from gaitlab.fitnesses.distance import DistanceFitness
from gaitlab.optimizers.qlearning_gait import PoseGaitEnv, QLearningGait


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_step_interface_matches_the_open_loop_rollout(robot, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    model = be.build(robot)
    ctrl = PosesController(robot)
    env = PoseGaitEnv(be.session(model), ctrl, 0.01, be.substeps(0.01), duration=2.0)
    actions = np.random.default_rng(3).integers(0, ctrl.n_actions, size=env.max_steps)
    s, _ = env.reset()
    assert s == ctrl.state_index(ctrl.initial_state())
    total, truncated, terminated = 0.0, False, False
    for a in actions:
        assert not truncated
        s, r, terminated, truncated, _ = env.step(int(a))
        total += r
    assert truncated and not terminated
    params = np.resize(actions.astype(float), ctrl.config.n_steps)
    ro = Evaluator(be, model, ctrl, DistanceFitness(), duration=2.0)(params[None]).rollout
    np.testing.assert_allclose(env.session.observe()["base_pos"], ro.base_pos[0, -1], atol=1e-9)
    assert total == pytest.approx(ro.base_pos[0, -1, 0] - ro.base_start[0, 0], abs=1e-9)


def test_poses_tripod_preset_walks_on_both_engines(robot, mujoco_backend, pybullet_backend):
    ctrl = PosesController(robot)
    for be in (mujoco_backend, pybullet_backend):
        res = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration=10.0)(ctrl.preset("tripod")[None])
        assert res.scores[0] > 1.0 and not res.rollout.flipped[0]


def test_greedy_gait_follows_the_policy(robot):
    ctrl = PosesController(robot)
    opt = QLearningGait(ctrl.space, {}, rng=np.random.default_rng(0), controller=ctrl)
    opt.agent.q[:] = 0.0
    opt.agent.q[:, 4] = 1.0  # always (front, front)
    assert np.all(opt.gait() == 4)


@pytest.mark.slow
def test_qlearning_run_learns_a_forward_gait_on_mujoco(tmp_path):
    out = tmp_path / "q"
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--optimizer", "qlearning", "--generations", "6",
                           "--optimizer-opt", "episodes_per_generation=5", "--seed", "2", "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    metrics = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(metrics) == 6 and metrics[-1]["evaluations"] == 30
    gait = json.loads((out / "best_gait.json").read_text())
    assert gait["controller"]["name"] == "poses"
    assert gait["scores"]["mujoco"] > 0.2  # the learned gait moves forward
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["controller"] == "poses" and config["optimizer"] == "qlearning"
    # the learned gait replays open loop on the other engine
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "eval", str(out / "best_gait.json"), "--backend",
                           "pybullet", "--json"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["distance_m"] > 0.2


@pytest.mark.slow
def test_qlearning_runs_on_pybullet_and_rejects_other_controllers(tmp_path):
    out = tmp_path / "qpb"
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--backend", "pybullet", "--optimizer", "qlearning",
                           "--generations", "2", "--optimizer-opt", "episodes_per_generation=2", "--duration", "2",
                           "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 2
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--optimizer", "qlearning", "--controller", "sincos",
                           "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2 and "--controller poses" in proc.stderr


def test_state_round_trip_continues_exactly(robot, mujoco_backend):
    ctrl = PosesController(robot, {"n_steps": 8})
    model = mujoco_backend.build(robot)

    def make(seed):
        env = PoseGaitEnv(mujoco_backend.session(model), ctrl, 0.01, mujoco_backend.substeps(0.01), duration=2.0)
        return QLearningGait(ctrl.space, {"episodes_per_generation": 3}, rng=np.random.default_rng(seed),
                             controller=ctrl), env

    a, env_a = make(0)
    a.learn(env_a)
    state = a.state_dict()
    b, env_b = make(99)
    b.load_state_dict(state)
    ra, rb = a.learn(env_a), b.learn(env_b)
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(a.agent.q, b.agent.q)
    np.testing.assert_array_equal(a.gait(), b.gait())
