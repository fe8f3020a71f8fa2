"""The intact tripod preset walks on both engines; the Rollout record is complete and consistent."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.controllers.sincos import SinCosController
from gaitlab.engine.evaluate import Evaluator
from gaitlab.fitnesses.distance import DistanceFitness


@pytest.fixture(scope="module")
def tripod_rollouts(robot, mujoco_backend, pybullet_backend):
    ctrl = SinCosController(robot)
    out = {}
    for be in (mujoco_backend, pybullet_backend):
        ev = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration=10.0, control_dt=0.01)
        out[be.name] = ev(ctrl.preset("tripod")[None])
    return out


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_tripod_walks_forward_half_a_metre(tripod_rollouts, engine):
    res = tripod_rollouts[engine]
    ro = res.rollout
    assert not ro.flipped[0] and not ro.unstable[0]
    assert res.scores[0] >= 0.5, f"{engine}: tripod walked only {res.scores[0]:.3f} m in 10 s"
    # it walks, rather than sliding or falling forward: feet alternate between floor and air
    duty = ro.foot_contact[0].mean(axis=0)
    assert np.all((duty > 0.2) & (duty < 0.9)), duty


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_rollout_record_shapes_and_units(tripod_rollouts, robot, engine):
    ro = tripod_rollouts[engine].rollout
    t, j, n_l = 1000, robot.n_joints, robot.n_legs
    assert ro.t.shape == (t,) and ro.t[0] == pytest.approx(0.01) and ro.t[-1] == pytest.approx(10.0)
    assert ro.base_pos.shape == (1, t, 3) and ro.base_quat.shape == (1, t, 4)
    assert ro.joint_pos.shape == ro.joint_vel.shape == ro.joint_torque.shape == (1, t, j)
    assert ro.foot_pos.shape == ro.foot_vel.shape == (1, t, n_l, 3)
    assert ro.foot_contact.shape == (1, t, n_l) and ro.foot_contact.dtype == bool
    np.testing.assert_allclose(np.linalg.norm(ro.base_quat, axis=-1), 1.0, atol=1e-6)
    # servo torques respect the torque limit; joints stay inside their limits (small tolerance)
    tau_max = np.array([s.torque_limit for leg in robot.legs for s in leg.servos])
    assert np.all(np.abs(ro.joint_torque) <= tau_max + 1e-6)
    lim = robot.joint_limits
    assert np.all(ro.joint_pos >= lim[:, 0] - 0.05) and np.all(ro.joint_pos <= lim[:, 1] + 0.05)
    # a foot in contact is near the floor
    z = ro.foot_pos[..., 2][ro.foot_contact]
    assert np.all(z < robot.legs[0].foot_radius + 0.01)
    # foot velocity is the time derivative of foot position
    v_num = np.gradient(ro.foot_pos[0, :, 0, 0], ro.t)
    assert np.corrcoef(v_num[10:-10], ro.foot_vel[0, 10:-10, 0, 0])[0, 1] > 0.95


def test_engines_agree_on_the_tripod_roughly(tripod_rollouts):
    """Same gait, two engines: distances within 30 % of each other (cross-validation's first check)."""
    d_mj = tripod_rollouts["mujoco"].scores[0]
    d_pb = tripod_rollouts["pybullet"].scores[0]
    assert abs(d_mj - d_pb) / max(d_mj, d_pb) < 0.3, (d_mj, d_pb)


def test_flipped_robot_scores_minus_ten(robot, mujoco_backend):
    """A robot started upside down is scored as flipped, as in the study."""
    from dataclasses import replace

    ctrl = SinCosController(robot)
    model = mujoco_backend.build(robot)
    state = model.initial_state.copy()
    state[4:8] = [0.0, 1.0, 0.0, 0.0]  # qpos quaternion: rotated 180 deg about x
    state[3] += 0.1
    upside_down = replace(model, initial_state=state)
    res = Evaluator(mujoco_backend, upside_down, ctrl, DistanceFitness(), duration=1.0)(ctrl.preset("tripod"))
    assert res.rollout.flipped[0]
    assert res.scores[0] == -10.0
    assert res.failures == ["flipped"]
