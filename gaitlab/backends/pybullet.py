"""PyBullet backend: the same robot from URDF, in DIRECT mode, episodes played one after another.

Servos are the same explicit PD law as MuJoCo's position actuators,
``tau = clip(kp (q* - q) - kv dq, +-torque_limit)``, computed every physics step and applied with
``setJointMotorControlArray(..., TORQUE_CONTROL)`` (PyBullet's own POSITION_CONTROL is a velocity
constraint whose gains have no physical units, so it would not be the same servo on both engines).
Contacts use PyBullet's product rule for friction: foot (``foot_friction``) times floor
(``floor_friction``), which the MJCF reproduces.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np

from gaitlab.core.interfaces import Backend
from gaitlab.core.types import Rollout
from gaitlab.robots.spec import RobotSpec
from gaitlab.robots.urdf import urdf_xml

EXPLODED_DISTANCE = 100.0
EXPLODED_HEIGHT = 5.0
GRAVITY = 9.81
#: Error reduction parameter of joint-limit constraints.
LIMIT_ERP = 0.8


def import_pybullet():
    """Import pybullet without its C-level "build time" banner on stderr."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


@dataclass(frozen=True)
class PybulletConfig:
    """Options of the PyBullet backend.

    Attributes:
        timestep: physics step [s].
        solver_iterations: constraint-solver iterations per step (PyBullet's default is 50).
    """

    timestep: float = 0.002
    solver_iterations: int = 50

    def __post_init__(self):
        if not 0 < self.timestep <= 0.05:
            raise ValueError(f"timestep must be in (0, 0.05] s, got {self.timestep}")
        if self.solver_iterations < 1:
            raise ValueError("solver_iterations must be >= 1")


@dataclass
class PybulletModel:
    """A robot loaded in this backend's physics client."""

    robot: RobotSpec
    body: int
    plane: int
    joints: list[int]  # PyBullet joint indices of the present joints, in RobotSpec order
    feet: list[int]  # PyBullet link indices of the present feet
    kp: np.ndarray  # (J',) servo gains in force now
    kv: np.ndarray
    tau_max: np.ndarray
    z0: float
    dynamics_of: RobotSpec | None = None  # the robot whose servos / limits / friction are applied


class PybulletBackend(Backend):
    """PyBullet in DIRECT mode (no GUI), one physics client per backend instance."""

    name = "pybullet"
    Config = PybulletConfig
    supports_batch = False

    def __init__(self, config=None):
        super().__init__(config)
        self._p = import_pybullet()
        self._client: int | None = None

    @property
    def timestep(self) -> float:
        return self.config.timestep

    def _connect(self) -> int:
        p = self._p
        if self._client is None:
            self._client = p.connect(p.DIRECT)
        else:
            p.resetSimulation(physicsClientId=self._client)
        cid = self._client
        p.setGravity(0, 0, -GRAVITY, physicsClientId=cid)
        # erp: error reduction of non-contact constraints, here only joint limits; 0.8 (default 0.2) makes a
        # limit (and a locked joint) a stiff stop, like the MJCF's limit solref of two timesteps.
        p.setPhysicsEngineParameter(fixedTimeStep=self.config.timestep,
                                    numSolverIterations=self.config.solver_iterations, erp=LIMIT_ERP,
                                    physicsClientId=cid)
        return cid

    # ---------------------------------------------------------------------------- build
    def build(self, robot: RobotSpec) -> PybulletModel:
        """Load ``robot`` (replacing whatever this backend had loaded before)."""
        p = self._p
        cid = self._connect()
        plane_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        plane = p.createMultiBody(0, plane_shape, physicsClientId=cid)
        p.changeDynamics(plane, -1, lateralFriction=robot.floor_friction, restitution=0.0, physicsClientId=cid)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, f"{robot.name}.urdf")
            with open(path, "w") as f:
                f.write(urdf_xml(robot))
            z0 = robot.spawn_height()
            body = p.loadURDF(path, [0, 0, z0], [0, 0, 0, 1], flags=p.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=cid)
        index = {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=cid))}
        joints, feet = [], []
        for leg in robot.legs:
            if leg.present:
                joints.extend(index[f"{leg.name}.{kind}"] for kind in ("coxa", "femur", "tibia"))
                feet.append(index[f"{leg.name}.foot"])
        for link in range(-1, p.getNumJoints(body, physicsClientId=cid)):
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0, restitution=0.0,
                             physicsClientId=cid)
        # switch off PyBullet's default velocity motors so that only our torques act
        p.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints),
                                    physicsClientId=cid)
        model = PybulletModel(robot=robot, body=body, plane=plane, joints=joints, feet=feet,
                              kp=np.zeros(0), kv=np.zeros(0), tau_max=np.zeros(0), z0=z0)
        self._apply_dynamics(model, robot)
        return model

    def _apply_dynamics(self, model: PybulletModel, robot: RobotSpec) -> None:
        """Servo gains, joint limits (locks) and friction of ``robot`` on the loaded body.

        Used at build time and when a mid-episode fault switches the robot (same structure).
        """
        p, cid = self._p, self._client
        legs = [leg for leg in robot.legs if leg.present]
        model.kp = np.array([s.kp for leg in legs for s in leg.servos], dtype=float)
        model.kv = np.array([s.kv for leg in legs for s in leg.servos], dtype=float)
        model.tau_max = np.array([s.torque_limit for leg in legs for s in leg.servos], dtype=float)
        p.changeDynamics(model.plane, -1, lateralFriction=robot.floor_friction, physicsClientId=cid)
        for leg, link in zip(legs, model.feet):
            p.changeDynamics(model.body, link, lateralFriction=leg.foot_friction, physicsClientId=cid)
        joints = iter(model.joints)
        for leg in legs:
            for j in range(3):
                lo, hi = leg.effective_limits(j)
                p.changeDynamics(model.body, next(joints), jointLowerLimit=lo, jointUpperLimit=hi,
                                 physicsClientId=cid)
        model.dynamics_of = robot

    def urdf(self, robot: RobotSpec) -> str:
        """The URDF text this backend loads for ``robot``."""
        return urdf_xml(robot)

    # -------------------------------------------------------------------------- rollout
    def reset(self, model: PybulletModel) -> None:
        """Put the robot back to its initial state: standing pose, at rest, its own dynamics."""
        p, cid = self._p, self._client
        if model.dynamics_of is not model.robot:
            self._apply_dynamics(model, model.robot)
        p.resetBasePositionAndOrientation(model.body, [0, 0, model.z0], [0, 0, 0, 1], physicsClientId=cid)
        p.resetBaseVelocity(model.body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        q0 = model.robot.initial_joint_angles()[model.robot.joint_present]
        for j, q in zip(model.joints, q0):
            p.resetJointState(model.body, j, float(q), 0.0, physicsClientId=cid)

    def rollout(self, model: PybulletModel, targets: np.ndarray, control_dt: float, fault=None) -> Rollout:
        targets = np.asarray(targets, dtype=float)
        robot = model.robot
        if targets.ndim != 3 or targets.shape[2] != robot.n_joints:
            raise ValueError(f"targets must be (B, T, {robot.n_joints}), got {targets.shape}")
        n_sub = self.substeps(control_dt)
        b, t_ctrl, n_j = targets.shape
        k_fault = self.fault_step(fault, control_dt, t_ctrl)
        n_l = robot.n_legs
        jp, lp = robot.joint_present, robot.present
        out = {
            "base_pos": np.zeros((b, t_ctrl, 3)),
            "base_quat": np.zeros((b, t_ctrl, 4)),
            "joint_pos": np.zeros((b, t_ctrl, n_j)),
            "joint_vel": np.zeros((b, t_ctrl, n_j)),
            "joint_torque": np.zeros((b, t_ctrl, n_j)),
            "foot_pos": np.zeros((b, t_ctrl, n_l, 3)),
            "foot_vel": np.zeros((b, t_ctrl, n_l, 3)),
            "foot_contact": np.zeros((b, t_ctrl, n_l), dtype=bool),
        }
        unstable = np.zeros(b, dtype=bool)
        for i in range(b):
            ep = self._episode(model, targets[i][:, jp], n_sub, k_fault, fault.robot if fault else None)
            unstable[i] = ep.pop("unstable")
            for key in ("joint_pos", "joint_vel", "joint_torque"):
                out[key][i][:, jp] = ep[key]
            for key in ("foot_pos", "foot_vel", "foot_contact"):
                out[key][i][:, lp] = ep[key]
            out["base_pos"][i] = ep["base_pos"]
            out["base_quat"][i] = ep["base_quat"]
        start = np.tile([0.0, 0.0, model.z0], (b, 1))
        return Rollout(t=control_dt * np.arange(1, t_ctrl + 1), base_start=start, unstable=unstable,
                       engine=self.name, **out)

    def _episode(self, model: PybulletModel, targets: np.ndarray, n_sub: int, k_fault: int | None = None,
                 robot_after: RobotSpec | None = None) -> dict:
        """One episode: targets (T, J') for the present joints -> per-step records."""
        p, cid = self._p, self._client
        body, joints, feet = model.body, model.joints, model.feet
        t_ctrl, nj = targets.shape
        nf = len(feet)
        rec = {
            "base_pos": np.zeros((t_ctrl, 3)), "base_quat": np.zeros((t_ctrl, 4)),
            "joint_pos": np.zeros((t_ctrl, nj)), "joint_vel": np.zeros((t_ctrl, nj)),
            "joint_torque": np.zeros((t_ctrl, nj)), "foot_pos": np.zeros((t_ctrl, nf, 3)),
            "foot_vel": np.zeros((t_ctrl, nf, 3)), "foot_contact": np.zeros((t_ctrl, nf), dtype=bool),
        }
        foot_slot = {link: k for k, link in enumerate(feet)}
        self.reset(model)
        kp, kv, tmax = model.kp, model.kv, model.tau_max
        torque_mode = p.TORQUE_CONTROL
        unstable = False
        tau = np.zeros(nj)
        for k in range(t_ctrl):
            if k == k_fault:
                self._apply_dynamics(model, robot_after)
                kp, kv, tmax = model.kp, model.kv, model.tau_max
            target = targets[k]
            for _ in range(n_sub):
                states = p.getJointStates(body, joints, physicsClientId=cid)
                q = np.fromiter((s[0] for s in states), float, nj)
                dq = np.fromiter((s[1] for s in states), float, nj)
                tau = np.clip(kp * (target - q) - kv * dq, -tmax, tmax)
                p.setJointMotorControlArray(body, joints, torque_mode, forces=tau, physicsClientId=cid)
                p.stepSimulation(physicsClientId=cid)
            states = p.getJointStates(body, joints, physicsClientId=cid)
            rec["joint_pos"][k] = [s[0] for s in states]
            rec["joint_vel"][k] = [s[1] for s in states]
            rec["joint_torque"][k] = tau
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            rec["base_pos"][k] = pos
            rec["base_quat"][k] = (orn[3], orn[0], orn[1], orn[2])
            links = p.getLinkStates(body, feet, computeLinkVelocity=1, physicsClientId=cid)
            for f, ls in enumerate(links):
                rec["foot_pos"][k, f] = ls[4]
                rec["foot_vel"][k, f] = ls[6]
            for c in p.getContactPoints(bodyA=body, bodyB=model.plane, physicsClientId=cid):
                slot = foot_slot.get(c[3])
                if slot is not None:
                    rec["foot_contact"][k, slot] = True
            if not (np.all(np.isfinite(pos)) and abs(pos[0]) < EXPLODED_DISTANCE and abs(pos[1]) < EXPLODED_DISTANCE
                    and pos[2] < EXPLODED_HEIGHT):
                unstable = True
                break
        rec["unstable"] = unstable
        return rec

    def close(self) -> None:
        if self._client is not None:
            try:
                self._p.disconnect(physicsClientId=self._client)
            except Exception:  # already disconnected
                pass
            self._client = None
