"""Drake backend: the same robot from the same URDF, in a discrete MultibodyPlant, episodes one after another.

The model (:mod:`gaitlab.backends.drake_model`) is the PyBullet backend's URDF in a discrete-time
``MultibodyPlant`` (time step ``timestep``, contact solved by SAP by default) with a ``HalfSpace`` floor. Servos
are Drake's PD-controlled joint actuators, ``tau = clip(kp (q* - q) - kv dq, +-torque_limit)``, the servo law
of the other engines (Drake treats it implicitly in the contact solver, which is stable at any gain); the
desired angles are held over each control period, the desired speeds are zero. Friction follows gaitlab's
product rule ``foot_friction * floor_friction`` exactly (see :func:`gaitlab.backends.drake_model.friction_pair`).

Defects: structural ones and payloads come through the RobotSpec and its URDF, locks as narrowed joint limits,
freed / weakened servos as missing actuators / lower effort limits, friction as contact coefficients, pushes as
``ExternallyAppliedSpatialForce`` on the torso, and a ``fault-at`` switches to a second model of the damaged
robot at the fault's control step, carrying over the whole state (q, v: Drake's discrete state).

``joint_torque`` and ``foot_contact`` are those of the last physics step (Drake's sampled output ports), as on
PyBullet. Rendering draws the Rollout's poses with Drake's VTK render engine, headless
(:mod:`gaitlab.backends.render_drake`). pydrake is imported when the backend is made, never when gaitlab is
imported.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gaitlab.api.interfaces import Backend, BackendCapabilities, StepSession
from gaitlab.api.types import Rollout, RolloutCost
from gaitlab.engine.checks import MAX_BASE_SPEED, MAX_JOINT_SPEED
from gaitlab.engine.checks import MAX_DISTANCE as EXPLODED_DISTANCE
from gaitlab.engine.checks import MAX_HEIGHT as EXPLODED_HEIGHT

CONTACTS = ("point", "hydroelastic")
APPROXIMATIONS = ("sap", "similar", "lagged")


@dataclass(frozen=True)
class DrakeConfig:
    """Options of the Drake backend.

    Attributes:
        timestep: physics step [s] (the plant's discrete time step).
        contact: ``point`` (point contact, compliant with the penetration allowance below) or ``hydroelastic``
            (compliant hydroelastic robot geometries on a rigid floor; Drake falls back to point contact
            where a pair has no hydroelastic representation).
        approximation: the discrete contact approximation: ``sap`` (the default: Drake's convex SAP solver),
            ``similar`` or ``lagged`` (SAP-family approximations of Hunt-Crossley dissipation). TAMSI is not
            offered: it does not support PD-controlled actuators implicitly.
        penetration_allowance: point-contact stiffness, as the static penetration Drake sizes it for [m].
        hydroelastic_modulus: hydroelastic modulus of the robot's geometries [Pa] (``contact=hydroelastic``).
        hunt_crossley_dissipation: their Hunt-Crossley dissipation [s/m] (``contact=hydroelastic``).
    """

    timestep: float = 0.002
    contact: str = "point"
    approximation: str = "sap"
    penetration_allowance: float = 0.001
    hydroelastic_modulus: float = 5e6
    hunt_crossley_dissipation: float = 5.0

    def __post_init__(self):
        if not 0 < self.timestep <= 0.05:
            raise ValueError(f"timestep must be in (0, 0.05] s, got {self.timestep}")
        if self.contact not in CONTACTS:
            raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {self.contact!r}")
        if self.approximation not in APPROXIMATIONS:
            raise ValueError(f"approximation must be one of {', '.join(APPROXIMATIONS)}, got {self.approximation!r}")
        if not self.penetration_allowance > 0 or not self.hydroelastic_modulus > 0:
            raise ValueError("penetration_allowance and hydroelastic_modulus must be > 0")
        if not self.hunt_crossley_dissipation >= 0:
            raise ValueError("hunt_crossley_dissipation must be >= 0")


class DrakeBackend(Backend):
    """Drake's MultibodyPlant (discrete, SAP), one episode after another in this process."""

    name = "drake"
    Config = DrakeConfig
    capabilities = BackendCapabilities(batch=False, threads=False, timestep=True, step_session=True,
                                       render=True, model_edits=True, pushes=True, early_stop=True)
    fidelity_profiles = {"reference": {}}
    #: Physics steps per second on one core for the hexapod walking (point contact, SAP; ~1.6 s per 10 s episode).
    nominal_steps_per_second = 3_000.0

    @classmethod
    def rollout_cost(cls, config, robot, control_steps: int, substeps: int) -> RolloutCost:
        """One episode at a time, recorded at the control rate (one episode's arrays and their copy)."""
        from gaitlab.engine.budget import rollout_bytes

        cost = super().rollout_cost(config, robot, control_steps, substeps)
        return dataclasses.replace(cost, working_bytes=2 * rollout_bytes(control_steps, robot.n_joints, robot.n_legs))

    def __init__(self, config=None):
        super().__init__(config)
        import pydrake.multibody.plant  # noqa: F401  (fail here, not in build, when Drake is missing)

    @property
    def timestep(self) -> float:
        return self.config.timestep

    # ---------------------------------------------------------------------------- build
    def build(self, robot):
        """Compile ``robot`` (a parametric RobotSpec, or a robot imported from a URDF / MJCF file:
        :mod:`gaitlab.backends.drake_import`) -> :class:`gaitlab.backends.drake_model.DrakeModel`."""
        from gaitlab.backends.drake_model import compile_model

        return compile_model(robot, self.config)

    def model_mass(self, model) -> float:
        """Total mass of the compiled robot [kg] (what Drake simulates)."""
        return float(model.plant.CalcTotalMass(model.plant_context))

    def model_approximations(self, model) -> tuple[str, ...]:
        """What Drake leaves out of an imported model in words: an MJCF file's contact ``margin`` (MuJoCo
        makes contact that far [m] before the surfaces touch, so a robot stands that much higher there)."""
        from gaitlab.backends.drake_import import ignored_margin
        from gaitlab.robots.spec import RobotSpec

        if isinstance(model.robot, RobotSpec):
            return ()
        margin = ignored_margin(model.robot.path)
        return (f"contact margin {margin:g} m of the MJCF file ignored on Drake",) if margin > 0 else ()

    def urdf(self, robot) -> str:
        """The URDF text this backend parses for ``robot`` (the PyBullet backend's)."""
        from gaitlab.robots.urdf import urdf_xml

        return urdf_xml(robot)

    def _fault_model(self, model, robot):
        """The model of the robot after a mid-episode fault (cached on the model it follows)."""
        cache = model.fault_cache
        if robot not in cache:
            after = self.build(robot)
            if after.plant.num_positions() != model.plant.num_positions():
                raise ValueError("a fault must keep the robot's structure")
            cache.clear()
            cache[robot] = after
        return cache[robot]

    # -------------------------------------------------------------------------- stepping
    @staticmethod
    def reset(model) -> None:
        """The initial state (standing pose at rest, time 0), no push, servos holding the initial angles."""
        model.context.SetTimeStateAndParametersFrom(model.initial)
        q0 = model.robot.initial_joint_angles()[model.robot.joint_present]
        fix_targets(model, q0)
        model.force_port.FixValue(model.plant_context, [])
        model.simulator.Initialize()

    @staticmethod
    def switch(model, after) -> None:
        """Continue the state reached in ``model`` (time, q, v) in the model ``after`` of the same structure."""
        after.context.SetTimeStateAndParametersFrom(after.initial)
        after.context.SetTime(model.context.get_time())
        after.plant.SetPositionsAndVelocities(after.plant_context,
                                              model.plant.GetPositionsAndVelocities(model.plant_context))
        fix_targets(after, after.robot.initial_joint_angles()[after.robot.joint_present])
        after.force_port.FixValue(after.plant_context, [])
        after.simulator.Initialize()

    def _push_forces(self, pushes, n_sub: int) -> dict[int, list]:
        """Control step -> (n_sub,) per-physics-step forces (3,) or None of the pushes acting in it."""
        out: dict[int, list] = {}
        for push in pushes:
            first, last = push.steps(self.config.timestep)
            for step in range(max(first, 0), last):
                k, sub = divmod(step, n_sub)
                row = out.setdefault(k, [None] * n_sub)
                row[sub] = (row[sub] if row[sub] is not None else np.zeros(3)) + np.asarray(push.force, float)
        return out

    def advance(self, model, step: int, n_sub: int, forces: list | None = None) -> None:
        """From physics step ``step`` play ``n_sub`` steps under the targets set (with per-step ``forces``)."""
        h = self.config.timestep
        if forces is None:
            model.simulator.AdvanceTo((step + n_sub) * h)
            return
        port = model.force_port
        for s, f in enumerate(forces):
            port.FixValue(model.plant_context, [] if f is None else [_torso_force(model, f)])
            model.simulator.AdvanceTo((step + s + 1) * h)
        port.FixValue(model.plant_context, [])

    # -------------------------------------------------------------------------- rollout
    def rollout(self, model, targets: np.ndarray, control_dt: float, fault=None, pushes=(),
                early_stop: bool = False) -> Rollout:
        targets = np.asarray(targets, dtype=float)
        robot = model.robot
        if targets.ndim != 3 or targets.shape[2] != robot.n_joints:
            raise ValueError(f"targets must be (B, T, {robot.n_joints}), got {targets.shape}")
        n_sub = self.substeps(control_dt)
        b, t_ctrl, n_j = targets.shape
        k_fault = self.fault_step(fault, control_dt, t_ctrl)
        after = self._fault_model(model, fault.robot) if k_fault is not None else None
        n_l = robot.n_legs
        jp, lp = robot.joint_present, robot.present
        out = {"base_pos": np.zeros((b, t_ctrl, 3)), "base_quat": np.zeros((b, t_ctrl, 4)),
               "joint_pos": np.zeros((b, t_ctrl, n_j)), "joint_vel": np.zeros((b, t_ctrl, n_j)),
               "joint_torque": np.zeros((b, t_ctrl, n_j)), "foot_pos": np.zeros((b, t_ctrl, n_l, 3)),
               "foot_vel": np.zeros((b, t_ctrl, n_l, 3)), "foot_contact": np.zeros((b, t_ctrl, n_l), dtype=bool)}
        unstable = np.zeros(b, dtype=bool)
        push_forces = self._push_forces(pushes, n_sub)
        for i in range(b):
            ep = self._episode(model, targets[i][:, jp], n_sub, k_fault, after, push_forces, early_stop)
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

    def _episode(self, model, targets: np.ndarray, n_sub: int, k_fault, after, push_forces: dict,
                 early_stop: bool) -> dict:
        """One episode: targets (T, J') of the present joints -> per-control-step records (T, ...).

        Each control step sets the servos' desired angles in place, advances the simulator and reads the state
        straight into the record's rows (:func:`read_state`); nothing else is made per step."""
        t_ctrl, nj = targets.shape
        nf = len(model.feet)
        rec = {"base_pos": np.zeros((t_ctrl, 3)), "base_quat": np.zeros((t_ctrl, 4)),
               "joint_pos": np.zeros((t_ctrl, nj)), "joint_vel": np.zeros((t_ctrl, nj)),
               "joint_torque": np.zeros((t_ctrl, nj)), "foot_pos": np.zeros((t_ctrl, nf, 3)),
               "foot_vel": np.zeros((t_ctrl, nf, 3)), "foot_contact": np.zeros((t_ctrl, nf), dtype=bool)}
        rows = tuple(rec[key] for key in READ_ORDER)
        base_pos, base_quat, joint_vel = rec["base_pos"], rec["base_quat"], rec["joint_vel"]
        self.reset(model)
        m = model
        simulator = m.simulator
        h = self.config.timestep
        unstable = stopped = False
        done = 0
        last = (0.0, 0.0, model.z0)
        max_step = MAX_BASE_SPEED * n_sub * h
        for k in range(t_ctrl):
            if k == k_fault:
                self.switch(m, after)
                m = after
                simulator = m.simulator
            set_targets(m, targets[k])
            forces = push_forces.get(k) if push_forces else None
            try:
                if forces is None:
                    simulator.AdvanceTo((k * n_sub + n_sub) * h)
                else:
                    self.advance(m, k * n_sub, n_sub, forces)
            except RuntimeError:  # the contact solver gave up (a diverging state)
                unstable = True
                break
            read_state(m, *(row[k] for row in rows))
            done += 1
            x, y, z = pos = base_pos[k].tolist()
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and abs(x) < EXPLODED_DISTANCE
                    and abs(y) < EXPLODED_DISTANCE and z < EXPLODED_HEIGHT
                    and (nj == 0 or np.abs(joint_vel[k]).max() < MAX_JOINT_SPEED) and math.dist(pos, last) < max_step):
                unstable = True  # NaN, thrown away, shot up, or moving faster than the robot can
                break
            last = pos
            if early_stop:
                quat = base_quat[k]
                if 1.0 - 2.0 * (quat[1] * quat[1] + quat[2] * quat[2]) < 0.0:  # Rollout.up_z < 0
                    stopped = True
                    break
        if stopped:
            for arr in rec.values():
                arr[done:] = arr[done - 1]
        rec["unstable"] = unstable
        return rec

    def render(self, model, states, camera, options) -> np.ndarray:
        """(F, H, W, 3) uint8 frames of poses of ``model``'s robot, drawn by Drake's VTK render engine in a
        plant of its own (:mod:`gaitlab.backends.render_drake`)."""
        from gaitlab.backends.render_drake import render_frames

        return render_frames(model, states, camera, options)

    def session(self, model) -> DrakeSession:
        return DrakeSession(self, model)


def fix_targets(model, q: np.ndarray) -> None:
    """Fix the PD actuators' desired-state input to the angles q (J',) [rad] of the present joints (desired
    speeds zero) and keep the FixedInputPortValue, which :func:`set_targets` then writes in place."""
    xd = model.xd
    xd[model.drive_to] = np.asarray(q, dtype=float)[model.drive_from]
    model.desired = model.desired_port.FixValue(model.plant_context, xd)


def set_targets(model, q: np.ndarray) -> None:
    """Desired angles (J',) [rad] of the present joints (desired speeds zero) for the PD actuators, written
    into the input value fixed at the last reset (which notifies the plant that its input changed)."""
    if model.desired is None:  # not reset yet
        fix_targets(model, q)
        return
    xd = model.xd
    xd[model.drive_to] = np.asarray(q, dtype=float)[model.drive_from]
    model.desired.GetMutableData().get_mutable_value().SetFromVector(xd)


def _torso_force(model, force):
    """An ExternallyAppliedSpatialForce of ``force`` (3,) [N] (world frame) at the torso's origin (its centre
    of mass, as PyBullet's base)."""
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce

    f = ExternallyAppliedSpatialForce()
    f.body_index = model.torso.index()
    f.p_BoBq_B = np.zeros(3)
    f.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(force, dtype=float))
    return f


#: The Rollout fields :func:`read_state` fills, in its argument order.
READ_ORDER = ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel", "foot_contact")


def read_state(model, base_pos, base_quat, joint_pos, joint_vel, joint_torque, foot_pos, foot_vel,
               foot_contact) -> None:
    """Write the state now into the given arrays, in place: the base pose (3,), (4,) (w, x, y, z), the present
    joints' angles, speeds and the last step's torques (J',), the present feet's positions and velocities
    (L', 3) and contacts (L',) (set where a foot touches; the array comes in all False)."""
    plant, pc = model.plant, model.plant_context
    x = plant.GetPositionsAndVelocities(pc)
    b = model.base_q
    quat = x[b:b + 4]
    base_quat[:] = quat / math.sqrt(quat.dot(quat))  # np.linalg.norm's sum for a vector, without its overhead
    base_pos[:] = x[b + 4:b + 7]
    joint_pos[:] = x[model.q_index]
    joint_vel[:] = x[model.xv_index]
    joint_torque[model.drive_from] = model.actuation_port.Eval(pc)[model.drive_to]
    points = model.foot_points
    for k, body in enumerate(model.feet):
        if points is None:
            foot_pos[k] = plant.EvalBodyPoseInWorld(pc, body).translation()
            foot_vel[k] = plant.EvalBodySpatialVelocityInWorld(pc, body).translational()
        else:  # an imported robot's contact point in the foot body
            pose = plant.EvalBodyPoseInWorld(pc, body)
            r = pose.rotation().multiply(points[k])
            foot_pos[k] = pose.translation() + r
            foot_vel[k] = plant.EvalBodySpatialVelocityInWorld(pc, body).Shift(r).translational()
    # every contact pair is the robot against the floor (the robot's own pairs are filtered out): a foot is
    # on one side of a pair, never on both
    results = model.contact_port.EvalAbstract(pc).get_value()
    slot = model.foot_slot
    for i in range(results.num_point_pair_contacts()):
        pair = results.point_pair_contact_info(i).point_pair()
        k = slot.get(pair.id_A)
        if k is None:
            k = slot.get(pair.id_B)
        if k is not None:
            foot_contact[k] = True
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        k = slot.get(surface.id_M())
        if k is None:
            k = slot.get(surface.id_N())
        if k is not None:
            foot_contact[k] = True


def observe(model) -> dict:
    """The present joints' and feet's state now (J', L' rows), the base pose and the last step's torques and
    contacts, in new arrays (:func:`read_state`)."""
    nj, nf = len(model.q_index), len(model.feet)
    out = {"base_pos": np.zeros(3), "base_quat": np.zeros(4), "joint_pos": np.zeros(nj), "joint_vel": np.zeros(nj),
           "joint_torque": np.zeros(nj), "foot_pos": np.zeros((nf, 3)), "foot_vel": np.zeros((nf, 3)),
           "foot_contact": np.zeros(nf, dtype=bool)}
    read_state(model, *(out[key] for key in READ_ORDER))
    return out


class DrakeSession(StepSession):
    """Closed-loop stepping of a built robot: the same model, servos and steps as ``rollout``.

    One session at a time per model: it drives the model's working context."""

    def __init__(self, backend: DrakeBackend, model):
        self.backend = backend
        self.home = model
        self.model = model
        self.steps = 0
        self.reset()

    def reset(self) -> dict:
        self.model = self.home
        self.backend.reset(self.model)
        self.steps = 0
        return self.observe()

    def step(self, targets: np.ndarray, n_substeps: int) -> dict:
        n = int(n_substeps)
        set_targets(self.model, np.asarray(targets, dtype=float)[self.model.robot.joint_present])
        self.backend.advance(self.model, self.steps, n)
        self.steps += n
        return self.observe()

    def apply_fault(self, robot) -> None:
        """The servos, limits and friction of ``robot`` from now on (``reset`` restores the session's robot)."""
        after = self.backend._fault_model(self.home, robot)
        self.backend.switch(self.model, after)
        self.model = after

    def observe(self) -> dict:
        m = self.model
        robot = m.robot
        obs = observe(m)
        n_j, n_l = robot.n_joints, robot.n_legs
        jp, lp = robot.joint_present, robot.present
        out = {"time": self.steps * self.backend.timestep, "base_pos": obs["base_pos"], "base_quat": obs["base_quat"]}
        for key in ("joint_pos", "joint_vel", "joint_torque"):
            out[key] = np.zeros(n_j)
            out[key][jp] = obs[key]
        for key, shape in (("foot_pos", (n_l, 3)), ("foot_vel", (n_l, 3)), ("foot_contact", (n_l,))):
            out[key] = np.zeros(shape, dtype=bool if key == "foot_contact" else float)
            out[key][lp] = obs[key]
        return out
