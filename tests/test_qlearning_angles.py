"""Tabular Q-learning over selectable joint angles (the study's proposed state-action space)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.controllers.angles import AnglesController
from gaitlab.engine.evaluate import Evaluator
from gaitlab.fitnesses.distance import DistanceFitness
from gaitlab.optimizers.qlearning_angles import QLearningAngles
from gaitlab.optimizers.qlearning_gait import PoseGaitEnv


@pytest.mark.parametrize("options, states, actions", [
    ({}, 3 ** 4, 12),
    ({"joints": "all"}, 3 ** 6, 18),
    ({"groups": "legs"}, 3 ** 12, 36),
    ({"groups": "legs", "joints": "all"}, 3 ** 18, 54),
    ({"levels": 5}, 5 ** 4, 20),
])
def test_state_space_sizes(robot, options, states, actions):
    ctrl = AnglesController(robot, options)
    assert (ctrl.n_states, ctrl.n_actions) == (states, actions)
    assert ctrl.state_index(np.full(ctrl.n_actuators, ctrl.config.levels - 1)) == states - 1


def test_a_table_too_large_is_refused(robot):
    ctrl = AnglesController(robot, {"groups": "legs"})
    with pytest.raises(ConfigError, match="531,441 states"):
        QLearningAngles(ctrl.space, {}, rng=np.random.default_rng(0), controller=ctrl)


def test_actions_set_one_actuator_and_the_trajectory_ramps_between_states(robot):
    ctrl = AnglesController(robot)
    s0 = ctrl.initial_state()
    assert list(s0) == [1, 2, 1, 2]  # coxas centred, femurs down
    s1 = ctrl.apply(s0, 3 * 1 + 0)  # actuator 1 (tripod 0's femur) to level 0: lifted
    assert list(s1) == [1, 0, 1, 2]
    q = ctrl.joint_angles(s1)
    lifted = -ctrl.config.lift
    assert np.allclose(q[1::6], lifted) and np.allclose(q[4::6], ctrl.config.stance)  # femurs of legs 0, 2, 4 | 1, 3, 5
    t = np.array([0.0, 0.1, 0.2, 0.3])  # step_time 0.2 s
    actions = np.array([[3.0, 3.0] + [3.0] * (ctrl.config.n_steps - 2)])
    traj = ctrl.trajectory(actions, t)[0]
    assert np.allclose(traj[0], 0.0)  # from the initial pose
    assert np.allclose(traj[1], 0.5 * q) and np.allclose(traj[2], q) and np.allclose(traj[3], q)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_env_steps_match_the_open_loop_gait_and_the_preset_walks(robot, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    model = be.build(robot)
    ctrl = AnglesController(robot)
    env = PoseGaitEnv(be.session(model), ctrl, 0.01, be.substeps(0.01), duration=4.0)
    actions = ctrl.preset("tripod")
    env.reset()
    total = 0.0
    for a in actions[:env.max_steps]:
        _, r, term, trunc, _ = env.step(int(a))
        total += r
    assert trunc and not term
    res = Evaluator(be, model, ctrl, DistanceFitness(), duration=4.0)(actions[None])
    assert total == pytest.approx(res.scores[0], abs=1e-9)
    assert res.scores[0] > 0.3  # metres in 4 s: the tripod preset walks forward


def test_qlearning_angles_run_learns_and_is_deterministic(tmp_path):
    from gaitlab.cli import main

    records = []
    for name in ("a", "b"):
        out = tmp_path / name
        rc = main(["run", "--optimizer", "qlearning-angles", "--controller", "angles", "--generations", "3",
                   "--optimizer-opt", "episodes_per_generation=4", "--duration", "2", "--seed", "4", "--quiet",
                   "--out", str(out)])
        assert rc == 0
        rec = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
        records.append([{k: v for k, v in r.items() if k != "wall_s"} for r in rec])
    assert records[0] == records[1]
    assert records[0][-1]["evaluations"] == 12
    assert records[0][-1]["best_so_far"] > 0.0  # the greedy gait walks forward
