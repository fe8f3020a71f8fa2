"""The built-in damage catalogue. Every defect means the same on MuJoCo and PyBullet: structural ones
edit the RobotSpec both models are built from, run-time ones edit the joint targets both engines play.

Legs are given by index (0-based, ``0`` = FR, the study's leg 1) or by name (``"FR"``); joints by kind
(``coxa``, ``femur``, ``tibia``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.defects import Defect, Push, joint_kind_index, present_leg
from gaitlab.api.errors import ConfigError
from gaitlab.api.robot import ModelEdit
from gaitlab.robots.spec import JOINT_KINDS, LinkSpec, RobotSpec


def _scaled(link: LinkSpec, fraction: float) -> LinkSpec:
    """A link cut to ``fraction`` of its length; mass scales with the length kept."""
    return replace(link, length=link.length * fraction, mass=link.mass * fraction)


def _parametric(defect, robot) -> None:
    """ConfigError unless ``robot`` is a parametric RobotSpec (what this defect edits)."""
    if not isinstance(robot, RobotSpec):
        raise ConfigError(f"defect {defect.name!r} edits the parametric robot description and cannot apply to "
                          f"robot {robot.name!r} ({type(robot).__name__}); on imported robots "
                          "use 'latency' or 'noise'")


# ------------------------------------------------------------------------------ structural
@dataclass(frozen=True)
class ShortenLegConfig:
    """Attributes:
        leg: index or name. fraction: share of the segment length kept, in (0, 1).
        segments: ``tibia`` or ``tibia+femur`` (both cut to the fraction).
    """

    leg: int | str = 0
    fraction: float = 0.5
    segments: Literal["tibia", "tibia+femur"] = "tibia"

    def __post_init__(self):
        if not 0 < self.fraction < 1:
            raise ConfigError(f"fraction must be in (0, 1) (share of the length kept), got {self.fraction}")


class ShortenLeg(Defect):
    """Partial removal of a leg: its tibia (or tibia and femur) cut short; the stump keeps the foot sphere."""

    name = "shorten-leg"
    Config = ShortenLegConfig
    structural = True

    def check(self, robot):
        _parametric(self, robot)
        present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")

    def modify_robot(self, robot):
        i = present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")
        leg = robot.legs[i]
        changes: dict[str, Any] = {"tibia": _scaled(leg.tibia, self.config.fraction)}
        if self.config.segments == "tibia+femur":
            changes["femur"] = _scaled(leg.femur, self.config.fraction)
        return robot.with_leg(i, **changes)

    def claims(self, robot):
        return {("shorten", present_leg(robot, self.config.leg, self.name)): (self.config.fraction, self.config.segments)}


@dataclass(frozen=True)
class LegConfig:
    """Attributes: leg: index or name."""

    leg: int | str = 0


class RemoveLeg(Defect):
    """A whole leg gone (coxa, femur, tibia, foot); the body is unchanged."""

    name = "remove-leg"
    Config = LegConfig
    structural = True

    def check(self, robot):
        _parametric(self, robot)
        i = present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")
        if robot.present.sum() <= 1 and robot.legs[i].present:
            raise ConfigError(f"defect {self.name!r}: cannot remove the last leg")

    def modify_robot(self, robot):
        i = present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")
        return robot.with_leg(i, present=False)


# ------------------------------------------------------------------------------ servos
@dataclass(frozen=True)
class LockJointConfig:
    """Attributes:
        leg: index or name. joint: coxa, femur or tibia.
        angle: lock angle [rad]: the joint is mechanically confined there. ``None``: the servo freezes
            at its commanded angle of the moment the fault happens (t = 0, or ``fault-at``'s time).
    """

    leg: int | str = 0
    joint: Literal["coxa", "femur", "tibia"] = "tibia"
    angle: float | None = 0.0


class LockJoint(Defect):
    """A seized servo: the joint holds one angle."""

    name = "lock-joint"
    target_order = 1  # after every other run-time defect
    Config = LockJointConfig
    causal = True  # row k from rows <= k (closed-loop controllers need it)

    def _joint(self, robot) -> tuple[int, int]:
        where = f"defect {self.name!r}"
        i = present_leg(robot, self.config.leg, f"{where}: option 'leg'")
        return i, joint_kind_index(self.config.joint, f"{where}: option 'joint'")

    def check(self, robot):
        _parametric(self, robot)
        i, j = self._joint(robot)
        lo, hi = robot.legs[i].limits[j]
        if self.config.angle is not None and not lo <= self.config.angle <= hi:
            raise ConfigError(f"defect {self.name!r}: option 'angle' {self.config.angle} rad is outside the "
                              f"{self.config.joint} range [{lo}, {hi}]")

    def modify_robot(self, robot):
        if self.config.angle is None:
            return robot
        i, j = self._joint(robot)
        locked = list(robot.legs[i].locked)
        locked[j] = self.config.angle
        return robot.with_leg(i, locked=tuple(locked))

    def modify_targets(self, targets, t, robot):
        i, j = self._joint(robot)
        k = 3 * i + j
        out = targets.copy()
        out[:, :, k] = self.config.angle if self.config.angle is not None else targets[:, :1, k]
        return out

    def claims(self, robot):
        i, j = self._joint(robot)
        return {("lock", 3 * i + j): self.config.angle}


@dataclass(frozen=True)
class JointConfig:
    """Attributes: leg: index or name. joint: coxa, femur or tibia."""

    leg: int | str = 0
    joint: Literal["coxa", "femur", "tibia"] = "tibia"


class FreeJoint(Defect):
    """A servo that no longer drives: the joint swings freely (no torque, within its limits)."""

    name = "free-joint"
    Config = JointConfig

    def _joint(self, robot):
        where = f"defect {self.name!r}"
        return present_leg(robot, self.config.leg, f"{where}: option 'leg'"), joint_kind_index(self.config.joint, where)

    def check(self, robot):
        _parametric(self, robot)
        self._joint(robot)

    def modify_robot(self, robot):
        i, j = self._joint(robot)
        servos = list(robot.legs[i].servos)
        servos[j] = replace(servos[j], kp=0.0, kv=0.0, torque_limit=0.0)
        return robot.with_leg(i, servos=tuple(servos))

    def claims(self, robot):
        i, j = self._joint(robot)
        return {("free", 3 * i + j): True}


@dataclass(frozen=True)
class WeakMotorConfig:
    """Attributes:
        leg: index or name. joint: coxa, femur, tibia or ``all`` (the leg's three servos).
        factor: torque-limit multiplier in [0, 1).
    """

    leg: int | str = 0
    joint: Literal["coxa", "femur", "tibia", "all"] = "all"
    factor: float = 0.3

    def __post_init__(self):
        if not 0 <= self.factor < 1:
            raise ConfigError(f"factor must be in [0, 1) (a weaker motor), got {self.factor}")


class WeakMotor(Defect):
    """A servo whose torque limit is scaled down."""

    name = "weak-motor"
    Config = WeakMotorConfig

    def _joints(self, robot):
        where = f"defect {self.name!r}"
        i = present_leg(robot, self.config.leg, f"{where}: option 'leg'")
        js = range(3) if self.config.joint == "all" else [joint_kind_index(self.config.joint, where)]
        return i, list(js)

    def check(self, robot):
        _parametric(self, robot)
        self._joints(robot)

    def modify_robot(self, robot):
        i, js = self._joints(robot)
        servos = list(robot.legs[i].servos)
        for j in js:
            servos[j] = replace(servos[j], torque_limit=servos[j].torque_limit * self.config.factor)
        return robot.with_leg(i, servos=tuple(servos))

    def claims(self, robot):
        i, js = self._joints(robot)
        return {("weak", 3 * i + j): self.config.factor for j in js}


# ------------------------------------------------------------------------------ environment
@dataclass(frozen=True)
class FrictionConfig:
    """Attributes:
        factor: friction multiplier (>= 0; < 1 is slippery).
        leg: None scales the floor (every contact); a leg index or name scales only that foot.
    """

    factor: float = 0.3
    leg: int | str | None = None

    def __post_init__(self):
        if not 0 <= self.factor <= 10:
            raise ConfigError(f"factor must be in [0, 10], got {self.factor}")


class Friction(Defect):
    """A slippery (or sticky) floor, or one foot's pad worn smooth."""

    name = "friction"
    Config = FrictionConfig

    def check(self, robot):
        _parametric(self, robot)
        if self.config.leg is not None:
            present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")

    def modify_robot(self, robot):
        if self.config.leg is None:
            return replace(robot, floor_friction=robot.floor_friction * self.config.factor)
        i = present_leg(robot, self.config.leg, f"defect {self.name!r}: option 'leg'")
        return robot.with_leg(i, foot_friction=robot.legs[i].foot_friction * self.config.factor)

    def claims(self, robot):
        key = -1 if self.config.leg is None else present_leg(robot, self.config.leg, self.name)
        return {("friction", key): self.config.factor}


@dataclass(frozen=True)
class PhysicsConfig:
    """Attributes (multipliers, all > 0; 1 changes nothing):
        friction: floor friction. gain: every servo's kp and kv. torque: every servo's torque limit.
        mass: the body's mass [kg] (its inertia scales with it; legs and feet keep theirs).
    """

    friction: float = 1.0
    gain: float = 1.0
    torque: float = 1.0
    mass: float = 1.0

    def __post_init__(self):
        for name in ("friction", "gain", "torque", "mass"):
            v = getattr(self, name)
            if not 0 < v <= 10:
                raise ConfigError(f"{name} must be a multiplier in (0, 10], got {v}")


class Physics(Defect):
    """Physics parameters scaled together: floor friction, servo gains and torque limits, body mass.

    Not damage but a draw of randomised physics (``--randomize``, :mod:`gaitlab.engine.multi`): one
    instance per drawn episode, applied on top of the scenario's defects on every engine alike.
    """

    name = "physics"
    Config = PhysicsConfig

    def check(self, robot):
        _parametric(self, robot)

    def modify_robot(self, robot):
        c = self.config
        legs = []
        for leg in robot.legs:
            servos = tuple(replace(s, kp=s.kp * c.gain, kv=s.kv * c.gain, torque_limit=s.torque_limit * c.torque)
                           for s in leg.servos)
            legs.append(replace(leg, servos=servos))
        return replace(robot, legs=tuple(legs), floor_friction=robot.floor_friction * c.friction,
                       body=replace(robot.body, mass=robot.body.mass * c.mass))


# ------------------------------------------------------------------------------ signals
@dataclass(frozen=True)
class LatencyConfig:
    """Attributes: delay: command latency [s] (rounded to whole control steps), >= 0."""

    delay: float = 0.05

    def __post_init__(self):
        if not 0 <= self.delay <= 5:
            raise ConfigError(f"delay must be in [0, 5] s, got {self.delay}")


class Latency(Defect):
    """Every servo command arrives ``delay`` late (the first command is held until then)."""

    name = "latency"
    Config = LatencyConfig
    causal = True  # row k from rows <= k (closed-loop controllers need it)

    def modify_targets(self, targets, t, robot):
        if t.size < 2:
            return targets
        dt = float(t[1] - t[0])
        k = int(round(self.config.delay / dt))
        if k == 0:
            return targets
        k = min(k, targets.shape[1])
        return np.concatenate([np.repeat(targets[:, :1], k, axis=1), targets[:, : targets.shape[1] - k]], axis=1)


@dataclass(frozen=True)
class NoiseConfig:
    """Attributes: std: standard deviation of the Gaussian target noise [rad]; seed: fixes the noise."""

    std: float = 0.05
    seed: int = 0

    def __post_init__(self):
        if not 0 <= self.std <= 1:
            raise ConfigError(f"std must be in [0, 1] rad, got {self.std}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")


class Noise(Defect):
    """Gaussian noise on every servo command (one fixed realisation per seed, so scores stay repeatable)."""

    name = "noise"
    Config = NoiseConfig
    causal = True  # row k from rows <= k (closed-loop controllers need it)

    def modify_targets(self, targets, t, robot):
        rng = np.random.default_rng(self.config.seed)
        noise = rng.normal(0.0, self.config.std, size=targets.shape[1:])  # same for every episode
        lim = robot.joint_limits
        return np.clip(targets + noise[None], lim[:, 0], lim[:, 1])


# ------------------------------------------------------------------------------ payload
@dataclass(frozen=True)
class PayloadEdit(ModelEdit):
    """A point-like mass (a sphere of radius ``radius``) rigidly fixed to the torso at ``offset`` [m]."""

    mass: float
    offset: tuple[float, float, float]
    radius: float = 0.02

    @property
    def added_mass(self) -> float:
        return self.mass

    def _inertia(self) -> float:
        return 0.4 * self.mass * self.radius ** 2  # solid sphere [kg m^2]

    def apply_mjcf(self, root) -> None:
        torso = root.find("body", "torso")
        i = self._inertia()
        body = torso.add("body", name="payload", pos=list(self.offset))
        body.add("inertial", pos=[0, 0, 0], mass=self.mass, diaginertia=[i, i, i])
        body.add("geom", type="sphere", size=[self.radius], contype=0, conaffinity=0, mass=0,
                 rgba=[0.9, 0.5, 0.1, 1])

    def apply_urdf(self, text: str) -> str:
        i = self._inertia()
        xyz = " ".join(f"{float(v):.10g}" for v in self.offset)
        link = (f'  <link name="payload">\n    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{self.mass:.10g}"/>'
                f'<inertia ixx="{i:.10g}" ixy="0" ixz="0" iyy="{i:.10g}" iyz="0" izz="{i:.10g}"/></inertial>\n'
                f'    <visual><geometry><sphere radius="{self.radius:.10g}"/></geometry></visual>\n  </link>\n'
                f'  <joint name="payload_mount" type="fixed"><parent link="torso"/><child link="payload"/>'
                f'<origin xyz="{xyz}" rpy="0 0 0"/></joint>\n')
        head, sep, tail = text.rpartition("</robot>")
        return head + link + sep + tail


@dataclass(frozen=True)
class PayloadConfig:
    """Attributes: mass: the load [kg] (> 0); x, y, z: its position in the torso frame [m] (x forward,
    y left, z up; the body is 0.24 x 0.14 x 0.05 m)."""

    mass: float = 0.5
    x: float = 0.0
    y: float = 0.0
    z: float = 0.03

    def __post_init__(self):
        if not 0 < self.mass <= 20:
            raise ConfigError(f"mass must be in (0, 20] kg, got {self.mass}")
        if not all(abs(v) <= 1.0 for v in (self.x, self.y, self.z)):
            raise ConfigError("the payload offset must be within 1 m of the torso centre")


class Payload(Defect):
    """A load strapped to the body, off its centre of mass: an edit of each engine's model (a mass fixed to
    the torso), not of the robot description, so both engines get the same mass at the same place."""

    name = "payload"
    Config = PayloadConfig
    structural = True  # the engines' models gain a body: it cannot appear mid-episode

    def check(self, robot):
        _parametric(self, robot)

    def modify_robot(self, robot):
        c = self.config
        if any(isinstance(e, PayloadEdit) for e in robot.model_edits):
            raise ConfigError("defect 'payload': the robot already carries a payload (one per robot)")
        edit = PayloadEdit(float(c.mass), (float(c.x), float(c.y), float(c.z)))
        return replace(robot, model_edits=tuple(robot.model_edits) + (edit,))


# ------------------------------------------------------------------------------ push
@dataclass(frozen=True)
class PushConfig:
    """Attributes: at: when the shove starts [s] (> 0); impulse: its size [N s]; direction: its heading in
    the horizontal plane [deg] (0 = forward +x, 90 = left +y); duration: how long the force acts [s]."""

    at: float = 2.0
    impulse: float = 1.0
    direction: float = 90.0
    duration: float = 0.05

    def __post_init__(self):
        if not self.at > 0:
            raise ConfigError(f"at must be > 0 s, got {self.at}")
        if not 0 < self.impulse <= 50:
            raise ConfigError(f"impulse must be in (0, 50] N s, got {self.impulse}")
        if not 0 < self.duration <= 1:
            raise ConfigError(f"duration must be in (0, 1] s, got {self.duration}")


class PushDefect(Defect):
    """A horizontal shove of the body at time ``at``: ``impulse / duration`` newtons on the torso's centre of
    mass for ``duration`` seconds, in the world frame (a run-time force, played by backends that declare
    ``capabilities.pushes``)."""

    name = "push"
    Config = PushConfig

    def check(self, robot):
        _parametric(self, robot)

    def pushes(self, robot):
        c = self.config
        a = math.radians(c.direction)
        f = c.impulse / c.duration
        return (Push(float(c.at), float(c.duration), (f * math.cos(a), f * math.sin(a), 0.0)),)


# ------------------------------------------------------------------------------ timing
@dataclass(frozen=True)
class FaultAtConfig:
    """Attributes: at: when the fault happens [s] (> 0). defect: the defect that switches on."""

    at: float = 5.0
    defect: str = "lock-joint"

    def __post_init__(self):
        if not self.at > 0:
            raise ConfigError(f"at must be > 0 s, got {self.at}")


class FaultAt(Defect):
    """Any non-structural defect switched on at time ``at`` during the episode (mid-walk damage).

    Options other than ``at`` and ``defect`` go to the inner defect:
    ``fault-at:at=3,defect=weak-motor,leg=0,factor=0.2``.
    """

    name = "fault-at"
    Config = FaultAtConfig
    wraps = True
    delayed = True

    def __init__(self, config: Any = None, registry=None):
        config = dict(config or {})
        own = {k: config.pop(k) for k in ("at", "defect") if k in config}
        self.config = build_config(FaultAtConfig, own, f"defect {self.name!r}")
        if registry is None:
            from gaitlab.engine.registry import get_registry

            registry = get_registry()
        cls = registry.get("defect", self.config.defect)
        if cls.wraps:
            raise ConfigError(f"defect {self.name!r}: cannot wrap {self.config.defect!r}")
        if cls.structural:
            raise ConfigError(f"defect {self.name!r}: {self.config.defect!r} changes the robot's structure and "
                              "cannot switch on mid-episode")
        self.inner: Defect = cls(config)

    def check(self, robot):
        self.inner.check(robot)
        if self.inner.pushes(robot):
            raise ConfigError(f"defect {self.name!r}: {self.config.defect!r} is already timed (use its own 'at')")

    def modify_targets(self, targets, t, robot):
        k = int(np.searchsorted(t, self.config.at - 1e-9))
        if k >= t.size:
            return targets
        out = targets.copy()
        after = self.inner.modify_robot(robot)
        out[:, k:] = self.inner.modify_targets(targets[:, k:], t[k:], after)
        return out

    @property
    def target_order(self) -> int:
        return self.inner.target_order

    @property
    def causal(self) -> bool:
        """Causal when the inner defect is (or does not edit targets at all)."""
        return type(self.inner).modify_targets is Defect.modify_targets or self.inner.causal

    def claims(self, robot):
        return self.inner.claims(robot)

    def describe(self) -> str:
        return f"{self.inner.describe()} at t={self.config.at} s"

    def to_spec(self):
        return {"name": self.name, "at": self.config.at, "defect": self.config.defect, **vars(self.inner.config)}


__all__ = ["FaultAt", "Payload", "PayloadEdit", "PushDefect", "FreeJoint", "Friction", "JOINT_KINDS", "Latency", "LockJoint", "Noise", "RemoveLeg",
           "RobotSpec", "ShortenLeg", "WeakMotor"]
