"""Contract checks for Defect plugins.

Call :func:`check_defect` from a plugin's test suite with a defect instance::

    from gaitlab.testing import check_defect
    check_defect(MyDefect({"leg": 0}))

Each rule that fails raises ``AssertionError`` naming the defect and the rule.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from gaitlab.api.defects import Defect
from gaitlab.robots.spec import RobotSpec


def _check(ok, d: Defect, rule: str) -> None:
    if not ok:
        raise AssertionError(f"defect {d.name!r}: {rule}")


def check_defect(defect: Defect, robot: RobotSpec | None = None, registry=None) -> RobotSpec:
    """Config, both phases, determinism and the spec round trip; returns the damaged robot."""
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.registry import get_registry
    from gaitlab.robots import hexapod

    robot = robot or hexapod()
    registry = registry or get_registry()
    _check(isinstance(defect, Defect), defect, "must be a subclass of gaitlab.api.defects.Defect")
    _check(isinstance(defect.name, str) and defect.name, defect, "needs a non-empty name")
    _check(dataclasses.is_dataclass(defect.config), defect, "config must be a (frozen) dataclass instance")
    defect.check(robot)
    snapshot = copy.deepcopy(robot)
    damaged = defect.modify_robot(robot)
    _check(isinstance(damaged, RobotSpec), defect, "modify_robot must return a RobotSpec")
    _check(damaged.n_legs == robot.n_legs, defect, "modify_robot must keep the leg slots (set present=False instead)")
    _check(robot == snapshot, defect, "modify_robot must not change the robot it is given")
    _check(defect.modify_robot(robot) == damaged, defect, "modify_robot must be deterministic")
    if defect.structural:
        _check(damaged != robot, defect, "a structural defect must change the robot")
    t = 0.01 * np.arange(200)
    targets = 0.3 * np.sin(6 * t)[None, :, None] * np.ones((3, 1, robot.n_joints))
    lim = damaged.joint_limits
    targets = np.clip(targets, lim[:, 0], lim[:, 1])
    before = targets.copy()
    out = defect.modify_targets(targets, t, damaged)
    _check(np.array_equal(targets, before), defect, "modify_targets must not modify its input in place")
    _check(np.shape(out) == targets.shape, defect, f"modify_targets must keep the shape {targets.shape}")
    _check(np.all(np.isfinite(out)), defect, "modify_targets returned non-finite targets")
    _check(np.array_equal(out, defect.modify_targets(targets, t, damaged)), defect, "modify_targets must be deterministic")
    spec = defect.to_spec()
    _check(isinstance(spec, dict) and spec.get("name") == defect.name, defect,
           "to_spec() must return {'name': NAME, **options}")
    rebuilt = build_defects([spec], robot, registry)
    _check(rebuilt.robot == damaged, defect, "build_defects(to_spec()) must rebuild the same damage")
    if tuple(damaged.model_edits) != tuple(robot.model_edits):
        check_model_edits(defect, robot)
    return damaged


def engine_mass_properties(robot, engines=("mujoco", "pybullet")) -> dict[str, tuple[float, np.ndarray]]:
    """Per installed engine: (total mass [kg], centre of mass (3,) [m] in the world) of ``robot`` as that engine
    compiled it, at the initial pose."""
    import importlib.util

    out = {}
    if "mujoco" in engines and importlib.util.find_spec("mujoco") and importlib.util.find_spec("dm_control"):
        import mujoco

        from gaitlab.backends.mujoco import MujocoBackend

        with MujocoBackend() as be:
            m = be.build(robot)
            data = mujoco.MjData(m.model)
            mujoco.mj_setState(m.model, data, m.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_forward(m.model, data)
            torso = m.model.body("torso").id
            out["mujoco"] = (float(m.model.body_subtreemass[torso]), np.array(data.subtree_com[torso]))
    if "pybullet" in engines and importlib.util.find_spec("pybullet"):
        from gaitlab.backends.pybullet import PybulletBackend

        with PybulletBackend() as be:
            m = be.build(robot)
            p, cid = be._p, be._client
            masses, coms = [], []
            for link in range(-1, p.getNumJoints(m.body, physicsClientId=cid)):
                masses.append(p.getDynamicsInfo(m.body, link, physicsClientId=cid)[0])
                if link < 0:
                    coms.append(p.getBasePositionAndOrientation(m.body, physicsClientId=cid)[0])
                else:
                    coms.append(p.getLinkState(m.body, link, computeForwardKinematics=True, physicsClientId=cid)[0])
            masses = np.array(masses)
            out["pybullet"] = (float(masses.sum()), (masses[:, None] * np.array(coms)).sum(0) / masses.sum())
    return out


def check_model_edits(defect: Defect, robot: RobotSpec | None = None, tol_mass: float = 1e-6,
                      tol_com: float = 1e-3) -> None:
    """A defect that edits the engines' models: both engines compile the same total mass (the robot
    description's ``total_mass``) and the same centre of mass (within ``tol_com`` [m]), at the initial pose.
    Engines that are not installed are skipped."""
    from gaitlab.robots import hexapod

    robot = robot or hexapod()
    damaged = defect.modify_robot(robot)
    props = engine_mass_properties(damaged)
    for engine, (mass, _) in props.items():
        _check(abs(mass - damaged.total_mass) <= tol_mass, defect,
               f"{engine} compiles {mass:.6f} kg, the robot description says {damaged.total_mass:.6f} kg")
    if len(props) == 2:
        (_, ca), (_, cb) = props["mujoco"], props["pybullet"]
        _check(np.all(np.abs(ca - cb) <= tol_com), defect,
               f"the engines' centres of mass differ: MuJoCo {np.round(ca, 4)}, PyBullet {np.round(cb, 4)}")
