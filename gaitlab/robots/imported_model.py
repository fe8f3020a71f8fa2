"""An imported legged robot, engine-neutrally: its joints, legs and base as
:func:`gaitlab.robots.imported.import_robot` found them in a model file, and their description in words.

Units: metres, kilograms, radians, newton-metres, seconds.
"""


from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81
#: Joint error at which a derived servo saturates [rad] (the hexapod: 1.5 N m / 8 N m/rad = 0.19 rad).
SATURATION_ERROR = 0.2
#: kv / kp of derived servos [s] (the hexapod: 0.05 / 8).
DAMPING_RATIO = 0.00625
#: Gap between the lowest point of the robot and the floor when it is placed [m].
SPAWN_CLEARANCE = 0.002


@dataclass(frozen=True)
class ImportedJoint:
    """An actuated hinge of an imported robot.

    Attributes:
        name: gaitlab's name ``"<leg>.<file name>"``; file_name: its name in the model file.
        limits: (low, high) [rad] (+-pi for a joint without limits).
        kp [N m/rad], kv [N m s/rad], torque_limit [N m]: the position servo.
        initial: the angle the robot starts in [rad].
        servo_source: where the servo comes from (``file position actuator``, ``file motor``, ``URDF
            effort``, ``derived``, ``option``).
        armature: the file's armature of the joint (reflected rotor inertia) [kg m^2]; MuJoCo adds it to
            the joint's diagonal of the mass matrix, PyBullet approximates it
            (:func:`gaitlab.backends.pybullet_import.add_armature`).
        damping: the file's passive joint damping [N m s/rad] (MuJoCo applies it; PyBullet's servo adds it
            to ``kv`` where its loader dropped it).
    """

    name: str
    file_name: str
    limits: tuple[float, float]
    kp: float
    kv: float
    torque_limit: float
    servo_source: str
    initial: float = 0.0
    armature: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True)
class ImportedLeg:
    """A leg of an imported robot.

    Attributes:
        name: e.g. ``"FR"``; joints: its joints' file names, base outwards; foot: the foot body's name.
        mount: (3,) hip position (first hinge anchor) in the base frame at the initial pose [m].
        foot_point: (3,) the foot's contact point in the foot body's frame [m].
        foot_radius: radius of the touch volume around ``foot_point`` [m].
        present: False when the leg has been removed.
        mass: of the leg's subtree of bodies [kg].
    """

    name: str
    joints: tuple[str, ...]
    foot: str
    mount: tuple[float, float, float]
    foot_point: tuple[float, float, float]
    foot_radius: float
    present: bool = True
    mass: float = 0.0

    @property
    def side(self) -> int:
        """+1 for a left leg (mount y > 0), -1 for a right leg."""
        return 1 if self.mount[1] > 0 else -1


@dataclass(frozen=True)
class ImportedRobot:
    """A legged robot read from a model file (implements :class:`gaitlab.api.robot.LeggedRobot`).

    Attributes:
        name: the model's name; path: the absolute path of the file; format: ``mjcf`` or ``urdf``.
        base: name of the floating base body (link); base_has_freejoint: the file gives it a free joint.
        legs: (L,) the legs, around the body; joints: (J,) the actuated hinges, leg-major.
        mass: total mass [kg]; spawn_height: base height at which the robot is placed [m].
        base_com: (3,) the base's centre of mass in its frame [m] (base_pos of a Rollout is the frame's origin).
        armature: the largest armature (rotor inertia) of a leg joint [kg m^2] (each joint's: ``joints[k].armature``).
        rigid: file joints made rigid (off the leg chains, or not hinges), with the reason.
        notes: what the import could not map, for ``inspect``.
    """

    name: str
    path: str
    format: str
    base: str
    base_has_freejoint: bool
    legs: tuple[ImportedLeg, ...]
    joints: tuple[ImportedJoint, ...]
    mass: float
    spawn_height: float
    base_com: tuple[float, float, float]
    armature: float = 0.0
    rigid: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = ()
    model_edits: tuple = ()
    metadata: dict = field(default_factory=dict, compare=False, hash=False)

    # ------------------------------------------------------------------ LeggedRobot
    @property
    def n_legs(self) -> int:
        return len(self.legs)

    @property
    def leg_names(self) -> tuple[str, ...]:
        return tuple(leg.name for leg in self.legs)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def file_joint_names(self) -> tuple[str, ...]:
        """(J,) the joints' names in the model file (what the engines call them)."""
        return tuple(j.file_name for j in self.joints)

    @property
    def leg_joints(self) -> tuple[tuple[int, ...], ...]:
        """(L,) per leg the indices of its joints in the joint vector."""
        out, k = [], 0
        for leg in self.legs:
            out.append(tuple(range(k, k + len(leg.joints))))
            k += len(leg.joints)
        return tuple(out)

    @property
    def present(self) -> np.ndarray:
        return np.array([leg.present for leg in self.legs], dtype=bool)

    @property
    def joint_present(self) -> np.ndarray:
        return np.repeat(self.present, [len(leg.joints) for leg in self.legs])

    @property
    def joint_limits(self) -> np.ndarray:
        """(J, 2) [rad]."""
        return np.array([j.limits for j in self.joints], dtype=float)

    nominal_joint_limits = joint_limits

    @property
    def total_mass(self) -> float:
        return self.mass

    def initial_joint_angles(self) -> np.ndarray:
        """(J,) the standing pose [rad]: option ``pose``, else zero moved into each joint's range."""
        return np.array([j.initial for j in self.joints], dtype=float)

    @property
    def neutral_pose(self) -> np.ndarray:
        """(J,) the angles the ``sine`` controller oscillates about [rad]: the initial pose."""
        return self.initial_joint_angles()

    body_size = None
    parametric = False

    def joint_servos(self) -> tuple[dict, ...]:
        return tuple({"kp": j.kp, "kv": j.kv, "torque_limit": j.torque_limit, "servo": j.servo_source,
                      "initial": j.initial} for j in self.joints)


def describe(robot: ImportedRobot) -> str:
    """What the import found, as text (``gaitlab robot inspect``)."""
    lines = [f"{robot.name}: {robot.format.upper()} {robot.path}",
             f"base {robot.base!r} ({'free joint in the file' if robot.base_has_freejoint else 'free joint added'}), "
             f"mass {robot.mass:.3f} kg, placed at {robot.spawn_height:.3f} m",
             f"{robot.n_legs} legs, {robot.n_joints} actuated joints:"]
    for leg, idx in zip(robot.legs, robot.leg_joints):
        lines.append(f"  {leg.name}: hip at ({leg.mount[0]:+.3f}, {leg.mount[1]:+.3f}, {leg.mount[2]:+.3f}) m, "
                     f"foot {leg.foot!r}, {leg.mass:.3f} kg, {len(idx)} joints")
        for k in idx:
            j = robot.joints[k]
            lines.append(f"    {j.file_name}: range [{j.limits[0]:+.3f}, {j.limits[1]:+.3f}] rad, kp {j.kp:.4g} "
                         f"N m/rad, kv {j.kv:.4g} N m s/rad, torque limit {j.torque_limit:.4g} N m ({j.servo_source})")
    for note in robot.notes:
        lines.append(f"not mapped: {note}")
    return "\n".join(lines)


__all__ = ["ImportedJoint", "ImportedLeg", "ImportedRobot", "describe"]
