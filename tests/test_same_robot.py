"""Both engines build the same robot from one RobotSpec: mass, kinematics, standing height."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.api.interfaces import Controller
from gaitlab.api.types import ParamSpace
from gaitlab.engine.evaluate import Evaluator
from gaitlab.fitnesses.distance import DistanceFitness


def mujoco_feet(backend, robot, q):
    """(L', 3) foot positions of the present legs at joint angles q (J,), MuJoCo."""
    import mujoco

    model = backend.build(robot)
    physics = model.physics
    present = robot.joint_present
    for name, value in zip(np.array(robot.joint_names)[present], np.asarray(q)[present]):
        physics.named.data.qpos[name] = value
    mujoco.mj_kinematics(model.model, physics.data.ptr)
    return np.array([physics.named.data.site_xpos[f"{leg.name}.foot"] for leg in robot.legs if leg.present])


def pybullet_feet(backend, robot, q):
    """(L', 3) foot positions of the present legs at joint angles q (J,), PyBullet."""
    p = backend._p
    model = backend.build(robot)
    for j, value in zip(model.joints, np.asarray(q)[robot.joint_present]):
        p.resetJointState(model.body, j, value, 0.0, physicsClientId=backend._client)
    return np.array([p.getLinkState(model.body, f, computeForwardKinematics=1,
                                    physicsClientId=backend._client)[4] for f in model.feet])


def test_total_mass_is_equal(robot, mujoco_backend, pybullet_backend):
    mj = mujoco_backend.build(robot)
    mass_mj = float(np.sum(mj.model.body_mass))
    pb = pybullet_backend.build(robot)
    p = pybullet_backend._p
    n = p.getNumJoints(pb.body, physicsClientId=pybullet_backend._client)
    mass_pb = sum(p.getDynamicsInfo(pb.body, j, physicsClientId=pybullet_backend._client)[0] for j in range(-1, n))
    assert mass_mj == pytest.approx(robot.total_mass, abs=1e-9)
    assert mass_pb == pytest.approx(robot.total_mass, abs=1e-9)
    assert 1.5 <= robot.total_mass <= 3.0


def test_forward_kinematics_agree_at_random_configurations(robot, mujoco_backend, pybullet_backend):
    rng = np.random.default_rng(7)
    lim = robot.joint_limits
    for _ in range(5):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        base = np.array([0.0, 0.0, robot.spawn_height()])
        ref = robot.foot_positions(q, base)
        mj = mujoco_feet(mujoco_backend, robot, q)
        pb = pybullet_feet(pybullet_backend, robot, q)
        assert np.max(np.abs(mj - pb)) < 1e-3, "MuJoCo and PyBullet feet differ by more than 1 mm"
        assert np.max(np.abs(mj - ref)) < 1e-6, "MuJoCo disagrees with RobotSpec.foot_positions"
    # and the configurations were not trivially the standing pose
    assert np.ptp(ref[:, 2]) > 0.01


class HoldController(Controller):
    """All joints held at zero: the standing pose."""

    name = "hold"

    def __init__(self, robot):
        super().__init__(robot)
        self.space = ParamSpace(("unused",), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))

    def _trajectory(self, params, t):
        return np.zeros((params.shape[0], t.size, self.n_joints))


def test_standing_height_after_settling_is_equal(robot, mujoco_backend, pybullet_backend):
    heights = {}
    for be in (mujoco_backend, pybullet_backend):
        ev = Evaluator(be, be.build(robot), HoldController(robot), DistanceFitness(), duration=2.0)
        ro = ev(np.zeros((1, 1))).rollout
        z = ro.base_pos[0, -50:, 2]
        assert np.ptp(z) < 1e-3, f"{be.name}: robot has not settled"
        heights[be.name] = float(z.mean())
        assert not ro.flipped[0]
    assert abs(heights["mujoco"] - heights["pybullet"]) < 0.01, heights
    assert abs(heights["mujoco"] - robot.standing_height) < 0.01
