"""PyBullet backend: the same robot from URDF, in DIRECT mode, episodes played one after another.

Servos are the same explicit PD law as MuJoCo's position actuators,
``tau = clip(kp (q* - q) - kv dq, +-torque_limit)``, computed every physics step and applied with
``setJointMotorControlArray(..., TORQUE_CONTROL)`` (PyBullet's own POSITION_CONTROL is a velocity
constraint whose gains have no physical units, so it would not be the same servo on both engines).
Contacts use PyBullet's product rule for friction: foot (``foot_friction``) times floor
(``floor_friction``), which the MJCF reproduces.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from gaitlab.api.interfaces import Backend, BackendCapabilities, StepSession
from gaitlab.api.types import Rollout, RolloutCost
from gaitlab.backends.pybullet_model import PybulletModel
from gaitlab.backends.substeps import servo_divisions
from gaitlab.engine.checks import MAX_BASE_SPEED, MAX_JOINT_SPEED
from gaitlab.engine.checks import MAX_DISTANCE as EXPLODED_DISTANCE
from gaitlab.engine.checks import MAX_HEIGHT as EXPLODED_HEIGHT
from gaitlab.robots.spec import RobotSpec
from gaitlab.robots.urdf import urdf_xml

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
        stable_servos: play a robot whose servos the explicit step cannot keep stable in sub-steps. The PD
            law is computed from the state before each step; linearised about the initial pose
            (:func:`gaitlab.backends.substeps.servo_step_radius`) that step grows without bound once
            ``kv h / I`` or ``omega h`` of a light segment is too large (a leg cut to 30 %: at 2 ms, and still
            at 0.5 ms). Such a robot is played in the fewest equal sub-steps of ``timestep`` under which it
            does not (at most :data:`gaitlab.backends.substeps.MAX_DIVIDE`), the servo law computed every
            sub-step: its episodes are those of a backend built at that step. The intact hexapod needs none
            at 1, 2 or 5 ms. A mid-episode fault keeps the sub-steps of the robot it starts from. False:
            never divide.
    """

    timestep: float = 0.002
    solver_iterations: int = 50
    stable_servos: bool = True

    def __post_init__(self):
        if not 0 < self.timestep <= 0.05:
            raise ValueError(f"timestep must be in (0, 0.05] s, got {self.timestep}")
        if self.solver_iterations < 1:
            raise ValueError("solver_iterations must be >= 1")


class PybulletBackend(Backend):
    """PyBullet in DIRECT mode (no GUI), one physics client per backend instance."""

    name = "pybullet"
    Config = PybulletConfig
    capabilities = BackendCapabilities(batch=False, threads=False, timestep=True, step_session=True,
                                       render=True, model_edits=True, pushes=True, early_stop=True)
    #: Named fidelity profiles (``--fidelity``), measured by benchmarks/fidelity.py (docs/performance.md): no
    #: setting kept Spearman >= 0.95 and top-10 overlap >= 8/10 against the defaults, so ``fast`` is the defaults.
    fidelity_profiles = {"reference": {}, "fast": {}}
    #: Physics steps per second on one core for the hexapod (docs/performance.md: ~15k).
    nominal_steps_per_second = 14_000.0

    @classmethod
    def rollout_cost(cls, config, robot, control_steps: int, substeps: int) -> RolloutCost:
        """One episode at a time; it records at the control rate only (one episode's arrays, and their copy
        into the batch's)."""
        from gaitlab.engine.budget import rollout_bytes

        cost = super().rollout_cost(config, robot, control_steps, substeps)
        return dataclasses.replace(cost, working_bytes=2 * rollout_bytes(control_steps, robot.n_joints, robot.n_legs))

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
        from gaitlab.robots.imported import ImportedRobot

        if isinstance(robot, ImportedRobot):
            from gaitlab.backends.pybullet_import import build_imported

            return self._divide(build_imported(self, robot))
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
        return self._divide(model)

    def _joint_inertia(self, model: PybulletModel) -> np.ndarray:
        """(J', J') the present joints' block of PyBullet's joint-space inertia in the initial pose [kg m^2]."""
        p, cid = self._p, self._client
        self.reset(model)
        movable = [j for j in range(p.getNumJoints(model.body, physicsClientId=cid))
                   if p.getJointInfo(model.body, j, physicsClientId=cid)[2] != p.JOINT_FIXED]
        q = [s[0] for s in p.getJointStates(model.body, movable, physicsClientId=cid)]
        full = np.array(p.calculateMassMatrix(model.body, q, physicsClientId=cid))
        base = full.shape[0] - len(movable)  # 6 for a floating base
        dofs = [base + movable.index(j) for j in model.joints]
        return full[np.ix_(dofs, dofs)]

    def _divide(self, model: PybulletModel) -> PybulletModel:
        """Set the client's step to ``timestep / k`` for the sub-steps ``model``'s servos need
        (:func:`gaitlab.backends.substeps.servo_divisions`); ``model.divide = k``."""
        h = self.config.timestep
        if self.config.stable_servos and len(model.joints):
            model.divide = servo_divisions(self._joint_inertia(model), model.kp, model.kv, h)
        if model.divide > 1:
            self._p.setPhysicsEngineParameter(fixedTimeStep=h / model.divide, physicsClientId=self._client)
            model.approximations = tuple(model.approximations) + (
                f"integrated at {h / model.divide * 1e3:.3g} ms ({model.divide} sub-steps of the {h * 1e3:.3g} ms "
                "step): the explicit servo step would grow at the step asked for",)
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

    def model_mass(self, model: PybulletModel) -> float:
        """Total mass of the loaded robot [kg] (what PyBullet simulates)."""
        from gaitlab.backends.pybullet_import import model_mass

        return model_mass(self, model)

    def model_approximations(self, model: PybulletModel) -> tuple[str, ...]:
        """What PyBullet approximates in ``model`` (an imported robot's joint armature), in words."""
        return tuple(model.approximations)

    def urdf(self, robot: RobotSpec) -> str:
        """The URDF text this backend loads for ``robot``."""
        return urdf_xml(robot)

    # -------------------------------------------------------------------------- rollout
    def reset(self, model: PybulletModel) -> None:
        """Put the robot back to its initial state: standing pose, at rest, its own dynamics."""
        p, cid = self._p, self._client
        if model.dynamics_of is not model.robot:
            self._apply_dynamics(model, model.robot)
        if model.base_inertial is None:
            p.resetBasePositionAndOrientation(model.body, [0, 0, model.z0], [0, 0, 0, 1], physicsClientId=cid)
        else:  # the centre of mass and inertial frame of the base standing upright at z0
            com, orn = model.base_inertial
            p.resetBasePositionAndOrientation(model.body, [com[0], com[1], model.z0 + com[2]], orn,
                                              physicsClientId=cid)
        p.resetBaseVelocity(model.body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        q0 = model.robot.initial_joint_angles()[model.robot.joint_present]
        for j, q in zip(model.joints, q0):
            p.resetJointState(model.body, j, float(q), 0.0, physicsClientId=cid)

    def rollout(self, model: PybulletModel, targets: np.ndarray, control_dt: float, fault=None, pushes=(),
                early_stop: bool = False) -> Rollout:
        targets = np.asarray(targets, dtype=float)
        robot = model.robot
        if targets.ndim != 3 or targets.shape[2] != robot.n_joints:
            raise ValueError(f"targets must be (B, T, {robot.n_joints}), got {targets.shape}")
        n_sub = self.substeps(control_dt) * model.divide  # physics steps per control step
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
            ep = self._episode(model, targets[i][:, jp], n_sub, k_fault, fault.robot if fault else None, pushes,
                               early_stop)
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

    def _servo_steps(self, model: PybulletModel, target: list, servos: list, n_sub: int, states,
                     forces: list | None = None) -> tuple:
        """Hold ``target`` (J' floats) [rad] for ``n_sub`` physics steps under the PD servo law.

        ``states`` are the joint states before the first step; returns the states after the last one
        and the (J',) torques [N m] of the last step. The law is computed in plain floats (for 18
        joints cheaper than numpy's per-call overhead; the same IEEE operations as
        ``clip(kp (q* - q) - kv dq, -tau_max, tau_max)``). ``forces``: optional per-step (3,) world-frame
        forces [N] (or None) on the base's centre of mass (pushes).
        """
        p, cid, body, joints = self._p, self._client, model.body, model.joints
        torque_mode = p.TORQUE_CONTROL
        tau: list = []
        for step in range(n_sub):
            if forces is not None and forces[step] is not None:
                com = p.getBasePositionAndOrientation(body, physicsClientId=cid)[0]
                p.applyExternalForce(body, -1, forces[step], com, p.WORLD_FRAME, physicsClientId=cid)
            tau = []
            for (q, dq, _, _), q_star, (kp, kv, tmax) in zip(states, target, servos):
                f = kp * (q_star - q) - kv * dq
                tau.append(tmax if f > tmax else -tmax if f < -tmax else f)
            p.setJointMotorControlArray(body, joints, torque_mode, forces=tau, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
            states = p.getJointStates(body, joints, physicsClientId=cid)
        return states, tau

    def _push_forces(self, pushes, n_sub: int, h: float) -> dict[int, list]:
        """Control step -> (n_sub,) per-physics-step forces (3 floats or None) of the pushes acting in it, for
        physics steps of ``h`` [s]."""
        out: dict[int, list] = {}
        for push in pushes:
            first, last = push.steps(h)
            for step in range(max(first, 0), last):
                k, sub = divmod(step, n_sub)
                row = out.setdefault(k, [None] * n_sub)
                prev = row[sub] or (0.0, 0.0, 0.0)
                row[sub] = tuple(a + float(b) for a, b in zip(prev, push.force))
        return out

    def _episode(self, model: PybulletModel, targets: np.ndarray, n_sub: int, k_fault: int | None = None,
                 robot_after: RobotSpec | None = None, pushes=(), early_stop: bool = False) -> dict:
        """One episode: targets (T, J') for the present joints -> per-step records.

        With ``early_stop`` the episode ends at the first control step at which the body is upside down
        (up axis z < 0, the test of :attr:`Rollout.flipped`); its later records repeat that step's."""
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
        servos = model.servo_list()
        unstable = False
        tau = [0.0] * nj
        rows = targets.tolist()
        get_base, get_links, get_contacts = p.getBasePositionAndOrientation, p.getLinkStates, p.getContactPoints
        isfinite, dist = math.isfinite, math.dist
        h = self.config.timestep / model.divide
        max_step = MAX_BASE_SPEED * n_sub * h
        contact = rec["foot_contact"]
        # the record, as flat lists of floats turned into arrays after the loop: no per-step containers are
        # kept, so the garbage collector has nothing to scan while the episode runs
        q_rec, dq_rec, tau_rec, base_rec, foot_rec = [], [], [], [], []
        orn_rec = [] if model.foot_points is not None else None  # foot link orientations (imported robots)
        done = 0
        stopped = False
        last = (0.0, 0.0, model.z0)
        # The inner loop is the servo law in plain floats: for 18 joints Python arithmetic is cheaper than
        # numpy's per-call overhead, and it is the same IEEE operations as clip(kp (q* - q) - kv dq). Joint
        # states are read once per physics step: they drive the next step's servos and, at the end of a
        # control step, the record.
        states = p.getJointStates(body, joints, physicsClientId=cid)
        push_forces = self._push_forces(pushes, n_sub, h)
        for k in range(t_ctrl):
            if k == k_fault:
                self._apply_dynamics(model, robot_after)
                servos = model.servo_list()
            states, tau = self._servo_steps(model, rows[k], servos, n_sub, states, push_forces.get(k))
            q, dq = [s[0] for s in states], [s[1] for s in states]
            q_rec += q
            dq_rec += dq
            tau_rec += tau
            pos, orn = get_base(body, physicsClientId=cid)
            base_rec += pos
            base_rec += orn
            links = get_links(body, feet, computeLinkVelocity=1, physicsClientId=cid)
            for ls in links:
                foot_rec += ls[4]
                foot_rec += ls[6]
            if orn_rec is not None:
                for ls in links:
                    orn_rec += ls[5]
            for c in get_contacts(bodyA=body, bodyB=model.plane, physicsClientId=cid):
                slot = foot_slot.get(c[3])
                if slot is not None:
                    contact[k, slot] = True
            done += 1
            if not (isfinite(pos[0]) and isfinite(pos[1]) and isfinite(pos[2]) and abs(pos[0]) < EXPLODED_DISTANCE
                    and abs(pos[1]) < EXPLODED_DISTANCE and pos[2] < EXPLODED_HEIGHT
                    and all(abs(v) < MAX_JOINT_SPEED for v in dq) and dist(pos, last) < max_step):
                unstable = True  # NaN, thrown away, shot up, or moving faster than the robot can
                break
            last = pos
            if early_stop and 1.0 - 2.0 * (orn[0] * orn[0] + orn[1] * orn[1]) < 0.0:  # Rollout.up_z < 0
                stopped = True
                break
        if done:
            rec["joint_pos"][:done] = np.reshape(q_rec, (done, nj))
            rec["joint_vel"][:done] = np.reshape(dq_rec, (done, nj))
            rec["joint_torque"][:done] = np.reshape(tau_rec, (done, nj))
            base = np.reshape(base_rec, (done, 7))
            rec["base_pos"][:done] = base[:, :3]
            rec["base_quat"][:done] = base[:, [6, 3, 4, 5]]  # PyBullet's (x, y, z, w) -> (w, x, y, z)
            foot = np.reshape(foot_rec, (done, nf, 6))
            rec["foot_pos"][:done] = foot[..., :3]
            rec["foot_vel"][:done] = foot[..., 3:]
            if model.base_inertial is not None:  # an imported robot: link frames, not inertial frames
                from gaitlab.backends.pybullet_import import link_frames

                link_frames(model, rec, done, orn_rec)
        if stopped:
            for arr in rec.values():
                arr[done:] = arr[done - 1]
        rec["unstable"] = unstable
        return rec

    def session(self, model: PybulletModel) -> PybulletSession:
        return PybulletSession(self, model)

    def render(self, model: PybulletModel, states, camera, options) -> np.ndarray:
        """(F, H, W, 3) uint8 frames of poses of ``model``'s robot, drawn by TinyRenderer in a client of their
        own (:mod:`gaitlab.backends.render_pybullet`); an imported robot from its model file."""
        from gaitlab.backends.render_pybullet import render_frames

        if not isinstance(model.robot, RobotSpec):  # an imported robot: drawn from its own model file
            return render_frames(self._p, None, model, states, camera, options)
        return render_frames(self._p, self.urdf(model.robot), model, states, camera, options)

    def close(self) -> None:
        if self._client is not None:
            try:
                self._p.disconnect(physicsClientId=self._client)
            except Exception:  # already disconnected
                pass
            self._client = None


class PybulletSession(StepSession):
    """Closed-loop stepping of a loaded robot with the same explicit PD servos as ``rollout``.

    One session at a time per backend: it drives the backend's physics client and loaded body. An imported
    robot's ``foot_pos`` / ``foot_vel`` are its foot links' frames (``rollout`` moves them to the foot points).
    """

    def __init__(self, backend: PybulletBackend, model: PybulletModel):
        self.backend = backend
        self.model = model
        self._jp = model.robot.joint_present
        self._lp = model.robot.present
        self.time = 0.0
        self._tau = [0.0] * len(model.joints)
        self._slot = {link: k for k, link in enumerate(model.feet)}
        self.reset()

    def reset(self) -> dict:
        self.backend.reset(self.model)
        self.time = 0.0
        self._tau = [0.0] * len(self.model.joints)
        return self.observe()

    def step(self, targets: np.ndarray, n_substeps: int) -> dict:
        be, m = self.backend, self.model
        target = np.asarray(targets, dtype=float)[self._jp].tolist()
        states = be._p.getJointStates(m.body, m.joints, physicsClientId=be._client)
        _, self._tau = be._servo_steps(m, target, m.servo_list(), int(n_substeps) * m.divide, states)
        self.time += n_substeps * be.timestep
        return self.observe()

    def apply_fault(self, robot) -> None:
        """The servos, limits and friction of ``robot`` from now on (``reset`` restores the robot's own)."""
        self.backend._apply_dynamics(self.model, robot)

    def observe(self) -> dict:
        p, cid, m = self.backend._p, self.backend._client, self.model
        pos, orn = p.getBasePositionAndOrientation(m.body, physicsClientId=cid)
        states = p.getJointStates(m.body, m.joints, physicsClientId=cid)
        n_j, n_l = m.robot.n_joints, m.robot.n_legs
        q, dq, tau = np.zeros(n_j), np.zeros(n_j), np.zeros(n_j)
        q[self._jp] = [s[0] for s in states]
        dq[self._jp] = [s[1] for s in states]
        tau[self._jp] = self._tau
        foot_pos, foot_vel = np.zeros((n_l, 3)), np.zeros((n_l, 3))
        links = p.getLinkStates(m.body, m.feet, computeLinkVelocity=1, physicsClientId=cid)
        foot_pos[self._lp] = [ls[4] for ls in links]
        foot_vel[self._lp] = [ls[6] for ls in links]
        touching = np.zeros(len(m.feet), dtype=bool)
        for c in p.getContactPoints(bodyA=m.body, bodyB=m.plane, physicsClientId=cid):
            slot = self._slot.get(c[3])
            if slot is not None:
                touching[slot] = True
        contact = np.zeros(n_l, dtype=bool)
        contact[self._lp] = touching
        return {"time": self.time, "base_pos": np.array(pos), "base_quat": np.array([orn[3], orn[0], orn[1], orn[2]]),
                "joint_pos": q, "joint_vel": dq, "joint_torque": tau, "foot_pos": foot_pos, "foot_vel": foot_vel,
                "foot_contact": contact}
