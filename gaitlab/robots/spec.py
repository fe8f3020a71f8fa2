"""The engine-neutral robot description, shared by every backend.

A :class:`RobotSpec` is a frozen record of a multi-legged robot: a box body and L legs, each a chain
of three hinge joints (coxa, femur, tibia) ending in a spherical foot. The MJCF and URDF emitters in
:mod:`gaitlab.robots` build both engines' models from the same numbers, so "the same robot" holds by
construction and is tested (same mass, same forward kinematics, same standing height).

Frames and joint conventions (right-handed, z up, +x is forward):

* Each leg has a mount point on the body and a yaw ``yaw`` (rad) giving its outward direction. The
  leg frame is the body frame rotated by ``yaw`` about z, so its x axis points away from the body.
* coxa: hinge about the vertical. Positive swings the foot **forward** on both sides (the axis is
  +z for right legs, -z for left legs), so one gait law fits mirrored legs.
* femur: hinge about the leg frame's y axis at the end of the coxa. Positive turns the femur
  **down** (pushes the foot down, raising the body).
* tibia: hinge at the end of the femur. Positive swings the foot **outward**.
* At all-zero joint angles the femur is horizontal and the tibia points straight down: the robot
  stands with its feet ``coxa + femur`` from the mounts and the body ``tibia + foot radius`` above
  the floor.

Joints are ordered leg-major: ``[leg0.coxa, leg0.femur, leg0.tibia, leg1.coxa, ...]`` (J = 3 L).
Legs keep their slot when removed (``present=False``), so gaits keep their length across damage.

Units: metres, kilograms, radians, newton-metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.robot import JOINT_KINDS  # noqa: E402  (re-exported)

#: Half-width of the range a locked joint is confined to [rad].
LOCK_TOLERANCE = 1e-3


@dataclass(frozen=True)
class LinkSpec:
    """A leg segment, modelled as a solid cylinder along its length (inertia) and a capsule (collision).

    Attributes:
        length: joint-to-joint length [m].
        radius: cylinder / capsule radius [m].
        mass: [kg].
    """

    length: float
    radius: float
    mass: float

    def __post_init__(self) -> None:
        if not (self.length > 0 and self.radius > 0 and self.mass > 0):
            raise ConfigError(f"link needs positive length, radius and mass, got {self}")

    def inertia(self) -> tuple[float, float, float]:
        """Principal moments about the centre of mass [kg m^2]: (axial, transverse, transverse)."""
        m, r, h = self.mass, self.radius, self.length
        axial = 0.5 * m * r * r
        transverse = m * (3 * r * r + h * h) / 12.0
        return axial, transverse, transverse


@dataclass(frozen=True)
class ServoSpec:
    """A position-controlled servo: tau = clip(kp (q* - q) - kv dq/dt, -torque_limit, torque_limit).

    Attributes:
        kp: proportional gain [N m / rad].
        kv: damping gain [N m s / rad].
        torque_limit: [N m].
    """

    kp: float = 8.0
    kv: float = 0.05
    torque_limit: float = 1.5

    def __post_init__(self) -> None:
        if not (self.kp >= 0 and self.kv >= 0 and self.torque_limit >= 0):
            raise ConfigError(f"servo needs kp, kv and torque_limit >= 0, got {self}")

    @property
    def passive(self) -> bool:
        """The servo exerts no torque (a freed joint)."""
        return self.torque_limit == 0 or (self.kp == 0 and self.kv == 0)


@dataclass(frozen=True)
class LegSpec:
    """One leg: mount, three links, a foot and three servos.

    Attributes:
        name: e.g. ``"FR"`` (front right).
        mount: (3,) mount point in the body frame [m].
        yaw: outward direction of the leg about z [rad].
        coxa, femur, tibia: the segments.
        foot_radius, foot_mass: the spherical foot [m], [kg].
        foot_friction: sliding friction coefficient of the foot (multiplied with the floor's).
        limits: per joint (coxa, femur, tibia) the (low, high) angle range [rad].
        servos: per joint the servo.
        present: False when the leg has been removed (its joints are then absent from the models).
        locked: per joint None, or the angle [rad] at which the joint is mechanically locked (a
            seized servo): both engines then limit the joint to ``angle +- LOCK_TOLERANCE`` with a
            stiff limit constraint.
    """

    name: str
    mount: tuple[float, float, float]
    yaw: float
    coxa: LinkSpec = LinkSpec(0.045, 0.012, 0.05)
    femur: LinkSpec = LinkSpec(0.08, 0.010, 0.08)
    tibia: LinkSpec = LinkSpec(0.12, 0.008, 0.05)
    foot_radius: float = 0.012
    foot_mass: float = 0.01
    foot_friction: float = 1.0
    limits: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-1.0, 1.0),
        (-1.5, 1.5),
        (-1.5, 1.5),
    )
    servos: tuple[ServoSpec, ServoSpec, ServoSpec] = (ServoSpec(), ServoSpec(), ServoSpec())
    present: bool = True
    locked: tuple[float | None, float | None, float | None] = (None, None, None)

    def __post_init__(self) -> None:
        if len(self.mount) != 3:
            raise ConfigError(f"leg {self.name}: mount must have 3 coordinates")
        if abs(self.mount[1]) < 1e-9:
            raise ConfigError(f"leg {self.name}: mount must be off the body's midline (y != 0)")
        for kind, (lo, hi) in zip(JOINT_KINDS, self.limits):
            if not lo < hi:
                raise ConfigError(f"leg {self.name}: {kind} limits need low < high, got ({lo}, {hi})")
        if self.foot_radius <= 0 or self.foot_mass <= 0 or self.foot_friction < 0:
            raise ConfigError(f"leg {self.name}: foot needs positive radius and mass, friction >= 0")
        for kind, angle, (lo, hi) in zip(JOINT_KINDS, self.locked, self.limits):
            if angle is not None and not lo <= angle <= hi:
                raise ConfigError(f"leg {self.name}: {kind} locked at {angle} rad, outside its range [{lo}, {hi}]")

    def effective_limits(self, j: int) -> tuple[float, float]:
        """(low, high) range of joint ``j`` [rad] as the engines enforce it (narrowed when locked)."""
        if self.locked[j] is not None:
            return (self.locked[j] - LOCK_TOLERANCE, self.locked[j] + LOCK_TOLERANCE)
        return self.limits[j]

    @property
    def side(self) -> int:
        """+1 for a left leg (mount y > 0), -1 for a right leg."""
        return 1 if self.mount[1] > 0 else -1

    @property
    def links(self) -> tuple[LinkSpec, LinkSpec, LinkSpec]:
        return (self.coxa, self.femur, self.tibia)

    def joint_axes(self) -> np.ndarray:
        """(3, 3) hinge axes of coxa, femur, tibia in their (leg-aligned) joint frames."""
        return np.array([[0.0, 0.0, -float(self.side)], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])

    @property
    def mass(self) -> float:
        return self.coxa.mass + self.femur.mass + self.tibia.mass + self.foot_mass


@dataclass(frozen=True)
class BodySpec:
    """The torso: a box.

    Attributes:
        size: (3,) full extents along x, y, z [m].
        mass: [kg].
    """

    size: tuple[float, float, float] = (0.24, 0.14, 0.05)
    mass: float = 1.2

    def inertia(self) -> tuple[float, float, float]:
        """Principal moments of the box about its centre [kg m^2]."""
        a, b, c = self.size
        m = self.mass
        return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


@dataclass(frozen=True)
class RobotSpec:
    """A legged robot: body, legs and floor.

    Attributes:
        name: model name.
        body: the torso.
        legs: the L legs, in a fixed order (a removed leg keeps its slot).
        floor_friction: sliding friction coefficient of the floor; the contact coefficient of a foot is
            ``foot_friction * floor_friction`` on every engine.
        spawn_clearance: gap between the lowest foot and the floor when the robot is placed [m].
        model_edits: :class:`gaitlab.api.robot.ModelEdit` s the backends apply to the models they emit
            (a payload); defects add them.
    """

    name: str = "hexapod"
    body: BodySpec = BodySpec()
    legs: tuple[LegSpec, ...] = ()
    floor_friction: float = 1.0
    spawn_clearance: float = 0.002
    model_edits: tuple = ()
    metadata: dict = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not self.legs:
            raise ConfigError("a robot needs at least one leg")
        names = [leg.name for leg in self.legs]
        if len(set(names)) != len(names):
            raise ConfigError(f"leg names must be unique, got {names}")
        if self.floor_friction < 0:
            raise ConfigError("floor_friction must be >= 0")

    # ------------------------------------------------------------------ sizes and names
    @property
    def n_legs(self) -> int:
        """L, the number of leg slots (removed legs included)."""
        return len(self.legs)

    @property
    def n_joints(self) -> int:
        """J = 3 L, the number of joint slots (removed legs included)."""
        return 3 * len(self.legs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """(J,) names ``"<leg>.<kind>"``."""
        return tuple(f"{leg.name}.{k}" for leg in self.legs for k in JOINT_KINDS)

    @property
    def leg_names(self) -> tuple[str, ...]:
        return tuple(leg.name for leg in self.legs)

    @property
    def present(self) -> np.ndarray:
        """(L,) bool, legs still attached."""
        return np.array([leg.present for leg in self.legs], dtype=bool)

    @property
    def joint_present(self) -> np.ndarray:
        """(J,) bool, joints of attached legs."""
        return np.repeat(self.present, 3)

    @property
    def joint_limits(self) -> np.ndarray:
        """(J, 2) angle range [rad] per joint (a locked joint's narrowed range)."""
        return np.array([leg.effective_limits(j) for leg in self.legs for j in range(3)], dtype=float)

    @property
    def nominal_joint_limits(self) -> np.ndarray:
        """(J, 2) design angle range [rad] per joint, ignoring locks (what controllers are sized for)."""
        return np.array([lim for leg in self.legs for lim in leg.limits], dtype=float)

    def initial_joint_angles(self) -> np.ndarray:
        """(J,) joint angles [rad] at the start of an episode: zero, or the lock angle of a locked joint."""
        return np.array([0.0 if leg.locked[j] is None else leg.locked[j] for leg in self.legs for j in range(3)])

    def spawn_height(self) -> float:
        """Body-centre height [m] at which the robot is placed: its lowest foot (at the initial joint
        angles) ``spawn_clearance`` above the floor."""
        feet = self.foot_positions(self.initial_joint_angles())
        radii = np.array([leg.foot_radius for leg in self.legs])
        lowest = np.nanmin(feet[:, 2] - radii)
        return float(-lowest + self.spawn_clearance)

    @property
    def leg_joints(self) -> tuple[tuple[int, ...], ...]:
        """(L,) per leg its three joint indices (coxa, femur, tibia)."""
        return tuple((3 * i, 3 * i + 1, 3 * i + 2) for i in range(self.n_legs))

    @property
    def file_joint_names(self) -> tuple[str, ...]:
        return self.joint_names

    @property
    def neutral_pose(self) -> None:
        return None

    @property
    def body_size(self) -> tuple[float, float, float]:
        return self.body.size

    parametric = True
    path = None

    def joint_servos(self) -> tuple[dict, ...]:
        q = self.initial_joint_angles()
        servos = [s for leg in self.legs for s in leg.servos]
        return tuple({"kp": s.kp, "kv": s.kv, "torque_limit": s.torque_limit, "servo": "parametric",
                      "initial": float(q[k])} for k, s in enumerate(servos))

    @property
    def total_mass(self) -> float:
        """Body plus attached legs plus what model edits add (a payload) [kg]."""
        return (self.body.mass + sum(leg.mass for leg in self.legs if leg.present)
                + sum(e.added_mass for e in self.model_edits))

    @property
    def standing_height(self) -> float:
        """Nominal body-centre height at all-zero joint angles with feet on the floor [m]."""
        return max(leg.tibia.length + leg.foot_radius - leg.mount[2] for leg in self.legs if leg.present)

    def with_leg(self, index: int, **changes) -> RobotSpec:
        """A copy with leg ``index`` changed (dataclasses.replace on the leg)."""
        legs = list(self.legs)
        legs[index] = replace(legs[index], **changes)
        return replace(self, legs=tuple(legs))

    # ------------------------------------------------------------------ kinematics
    def foot_positions(self, q: np.ndarray, base_pos=(0.0, 0.0, 0.0), base_quat=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
        """Forward kinematics: foot-centre positions for joint angles ``q``.

        Args:
            q: (J,) joint angles [rad].
            base_pos: (3,) body position [m]; base_quat: (4,) body orientation (w, x, y, z).

        Returns:
            (L, 3) foot positions in the world frame [m] (NaN for removed legs).
        """
        q = np.asarray(q, dtype=float).reshape(self.n_legs, 3)
        r_base = quat_to_matrix(np.asarray(base_quat, dtype=float))
        p_base = np.asarray(base_pos, dtype=float)
        out = np.full((self.n_legs, 3), np.nan)
        for i, leg in enumerate(self.legs):
            if not leg.present:
                continue
            axes = leg.joint_axes()
            rot = r_base @ rot_z(leg.yaw)
            pos = p_base + r_base @ np.asarray(leg.mount, dtype=float)
            offsets = (leg.coxa.length, leg.femur.length)
            for j in range(3):
                rot = rot @ axis_angle(axes[j], q[i, j])
                if j < 2:
                    pos = pos + rot @ np.array([offsets[j], 0.0, 0.0])
            pos = pos + rot @ np.array([0.0, 0.0, -leg.tibia.length])
            out[i] = pos
        return out


# ---------------------------------------------------------------------- small rotation helpers
def rot_z(angle: float) -> np.ndarray:
    """(3, 3) rotation about z by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation about the unit ``axis`` (3,) by ``angle`` [rad] (Rodrigues)."""
    x, y, z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of the unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# ---------------------------------------------------------------------- presets
def hexapod(name: str = "hexapod", *, coxa: float | None = None, femur: float | None = None,
            tibia: float | None = None, mass: float | None = None, kp: float | None = None,
            torque_limit: float | None = None, foot_friction: float | None = None, **overrides) -> RobotSpec:
    """The default 18-DOF research hexapod (about 0.24 m x 0.14 m body, 2.34 kg).

    ``coxa`` ... ``foot_friction``: sizes, see :func:`resized`; ``overrides``: RobotSpec fields.

    Legs are numbered around the body as in the study, so legs 1, 3, 5 and 2, 4, 6 form the two
    tripods: index 0 FR (front right), 1 MR, 2 RR, 3 RL (rear left), 4 ML, 5 FL.
    """
    hx, hy = 0.10, 0.06
    mounts = [
        ("FR", (hx, -hy, 0.0), -math.pi / 4),
        ("MR", (0.0, -0.07, 0.0), -math.pi / 2),
        ("RR", (-hx, -hy, 0.0), -3 * math.pi / 4),
        ("RL", (-hx, hy, 0.0), 3 * math.pi / 4),
        ("ML", (0.0, 0.07, 0.0), math.pi / 2),
        ("FL", (hx, hy, 0.0), math.pi / 4),
    ]
    legs = tuple(LegSpec(name=n, mount=m, yaw=y) for n, m, y in mounts)
    return resized(RobotSpec(name=name, legs=legs, **overrides), coxa=coxa, femur=femur, tibia=tibia, mass=mass,
                   kp=kp, torque_limit=torque_limit, foot_friction=foot_friction)


def quadruped(name: str = "quadruped", *, coxa: float | None = None, femur: float | None = None,
              tibia: float | None = None, mass: float | None = None, kp: float | None = None,
              torque_limit: float | None = None, foot_friction: float | None = None) -> RobotSpec:
    """A 12-DOF quadruped from the hexapod's parts: the same body and legs, the middle pair left out
    (1.96 kg). Legs around the body: 0 FR, 1 RR, 2 RL, 3 FL; the alternating groups {FR, RL} and
    {RR, FL} are the diagonal pairs of a trot. ``coxa`` ... ``foot_friction``: see :func:`resized`.
    """
    hx, hy = 0.10, 0.06
    mounts = [
        ("FR", (hx, -hy, 0.0), -math.pi / 4),
        ("RR", (-hx, -hy, 0.0), -3 * math.pi / 4),
        ("RL", (-hx, hy, 0.0), 3 * math.pi / 4),
        ("FL", (hx, hy, 0.0), math.pi / 4),
    ]
    legs = tuple(LegSpec(name=n, mount=m, yaw=y) for n, m, y in mounts)
    return resized(RobotSpec(name=name, legs=legs), coxa=coxa, femur=femur, tibia=tibia, mass=mass, kp=kp,
                   torque_limit=torque_limit, foot_friction=foot_friction)


def octopod(name: str = "octopod", *, coxa: float | None = None, femur: float | None = None,
            tibia: float | None = None, mass: float | None = None, kp: float | None = None,
            torque_limit: float | None = None, foot_friction: float | None = None) -> RobotSpec:
    """A 24-DOF octopod: a body 0.34 m long (1.7 kg) with four of the hexapod's legs per side (3.22 kg).

    Legs around the body: 0 R1 (front right) .. 3 R4 (rear right), 4 L4 (rear left) .. 7 L1 (front
    left); mounts 0.10 m apart, fanned out from 45 deg (front) to 135 deg (rear) in steps of 30 deg.
    The alternating groups (even and odd indices) are {R1, R3, L4, L2} and {R2, R4, L3, L1}.
    ``coxa`` ... ``foot_friction``: see :func:`resized`.
    """
    xs = (0.15, 0.05, -0.05, -0.15)
    ys = (0.06, 0.07, 0.07, 0.06)
    yaws = tuple(math.radians(a) for a in (45.0, 75.0, 105.0, 135.0))
    right = [(f"R{k + 1}", (xs[k], -ys[k], 0.0), -yaws[k]) for k in range(4)]
    left = [(f"L{k + 1}", (xs[k], ys[k], 0.0), yaws[k]) for k in reversed(range(4))]
    legs = tuple(LegSpec(name=n, mount=m, yaw=y) for n, m, y in right + left)
    body = BodySpec(size=(0.34, 0.14, 0.05), mass=1.7)
    return resized(RobotSpec(name=name, body=body, legs=legs), coxa=coxa, femur=femur, tibia=tibia, mass=mass, kp=kp,
                   torque_limit=torque_limit, foot_friction=foot_friction)


def resized(robot: RobotSpec, *, coxa: float | None = None, femur: float | None = None,
            tibia: float | None = None, mass: float | None = None, kp: float | None = None,
            torque_limit: float | None = None, foot_friction: float | None = None) -> RobotSpec:
    """``robot`` with the sizes given (the options of ``--robot NAME:key=value,...``); None keeps a value.

    Args:
        coxa, femur, tibia: segment lengths of every leg [m] (the mass of a segment is kept).
        mass: total mass [kg]; every part's mass (and inertia) is scaled by ``mass / total_mass``.
        kp: servo gain of every joint [N m / rad]; torque_limit: servo torque limit [N m].
        foot_friction: sliding friction coefficient of every foot.
    """
    def num(value, what: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ConfigError(f"robot {robot.name!r}: option {what!r} must be a positive number, got {value!r}")
        return float(value)

    scale = num(mass, "mass") / robot.total_mass if mass is not None else 1.0
    legs = []
    for leg in robot.legs:
        changes: dict = {}
        for kind, length in (("coxa", coxa), ("femur", femur), ("tibia", tibia)):
            link = getattr(leg, kind)
            changes[kind] = replace(link, length=num(length, kind) if length is not None else link.length,
                                    mass=link.mass * scale)
        changes["foot_mass"] = leg.foot_mass * scale
        if foot_friction is not None:
            changes["foot_friction"] = num(foot_friction, "foot_friction")
        if kp is not None or torque_limit is not None:
            changes["servos"] = tuple(replace(s, kp=num(kp, "kp") if kp is not None else s.kp,
                                              torque_limit=(num(torque_limit, "torque_limit")
                                                            if torque_limit is not None else s.torque_limit))
                                      for s in leg.servos)
        legs.append(replace(leg, **changes))
    if all(v is None for v in (coxa, femur, tibia, mass, kp, torque_limit, foot_friction)):
        return robot  # the very same description (bit-identical models)
    return replace(robot, body=replace(robot.body, mass=robot.body.mass * scale), legs=tuple(legs))
