"""Defects: damage applied to a robot before its model is built, or to its joint targets at run time.

Like dm-control's composer entities, a defect has two phases:

* ``modify_robot(robot) -> robot``: before the engine model is built (remove or shorten a leg, lock or
  free a joint, weaken a motor, change friction);
* ``modify_targets(targets (B,T,J), t (T,), robot) -> targets``: at run time (latency, noise).

A :class:`DefectSet` composes several defects, checks them against the robot (leg and joint indices,
conflicts) and says which parts switch on mid-episode (``fault-at``). Engine-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Component
from gaitlab.api.robot import JOINT_KINDS
from gaitlab.api.robot import LeggedRobot as RobotSpec  # defects see the robot through its interface


@dataclass(frozen=True)
class Push:
    """A horizontal (or any) force on the body's centre of mass during an episode.

    Attributes:
        time: when it starts [s]; duration: how long it lasts [s];
        force: (3,) world-frame force [N] (the impulse is ``force * duration`` [N s]).
    """

    time: float
    duration: float
    force: tuple[float, float, float]

    def steps(self, timestep: float) -> tuple[int, int]:
        """[first, last) physics steps (of ``timestep`` [s]) during which the force acts."""
        first = int(round(self.time / timestep))
        return first, first + max(1, int(round(self.duration / timestep)))


class Defect(Component):
    """Base class of defect plugins; subclasses override one or both phases.

    Attributes:
        structural: True when ``modify_robot`` changes the model's structure (links, legs), so the
            defect cannot switch on in the middle of an episode.
        delayed: True when the defect switches on during the episode (``config.at`` [s]): its
            ``modify_robot`` gives the robot after the fault, not the robot that starts.
        wraps: True when the defect wraps another one (its extra options go to the inner defect).
        target_order: run-time defects edit the targets in ascending order (a lock last).
        causal: ``modify_targets`` is causal: row k of its output depends only on rows <= k of the targets
            (and times <= t_k), so it gives the same row whether it sees the whole episode or only its
            first k + 1 rows. Closed-loop controllers (:mod:`gaitlab.engine.closedloop`) need it of every
            defect that edits targets.
    """

    kind = "defect"
    structural: ClassVar[bool] = False
    delayed: ClassVar[bool] = False
    wraps: ClassVar[bool] = False
    target_order: ClassVar[int] = 0
    causal: ClassVar[bool] = False

    def __init__(self, config: Any = None):
        self._init_config(config)

    def check(self, robot: RobotSpec) -> None:
        """Raise ConfigError if this defect does not fit ``robot`` (bad leg index, removed leg...)."""

    def modify_robot(self, robot: RobotSpec) -> RobotSpec:
        """The damaged robot description (default: unchanged)."""
        return robot

    def modify_targets(self, targets: np.ndarray, t: np.ndarray, robot: RobotSpec) -> np.ndarray:
        """(B, T, J) joint targets [rad] at times t (T,) [s] -> damaged targets (default: unchanged)."""
        return targets

    def pushes(self, robot: RobotSpec) -> tuple[Push, ...]:
        """Forces on the body during the episode (a shove), played by backends that declare
        ``capabilities.pushes`` (default: none)."""
        return ()

    def claims(self, robot: RobotSpec) -> dict[tuple[str, int], Any]:
        """What this defect sets, for conflict checks: e.g. ``{("lock", j): angle}``."""
        return {}

    def describe(self) -> str:
        opts = ", ".join(f"{k}={v}" for k, v in vars(self.config).items())
        return f"{self.name}({opts})"

    def to_spec(self) -> dict[str, Any]:
        """``{"name": ..., **options}``, the form used in configs and gait files."""
        return {"name": self.name, **vars(self.config)}


# ----------------------------------------------------------------------------- index helpers
def leg_index(robot: RobotSpec, leg: int | str, where: str) -> int:
    """A leg given as index (0-based) or name (``"FR"``) -> index; ConfigError if it does not exist."""
    if isinstance(leg, str):
        if leg in robot.leg_names:
            return robot.leg_names.index(leg)
        raise ConfigError(f"{where}: no leg {leg!r}; legs are {', '.join(robot.leg_names)} (or 0..{robot.n_legs - 1})")
    if not 0 <= leg < robot.n_legs:
        raise ConfigError(f"{where}: leg {leg} does not exist; legs are 0..{robot.n_legs - 1} "
                          f"({', '.join(robot.leg_names)})")
    return leg


def joint_kind_index(kind: str, where: str) -> int:
    if kind not in JOINT_KINDS:
        raise ConfigError(f"{where}: joint {kind!r} is not one of {', '.join(JOINT_KINDS)}")
    return JOINT_KINDS.index(kind)


def present_leg(robot: RobotSpec, leg: int | str, where: str) -> int:
    i = leg_index(robot, leg, where)
    if not robot.legs[i].present:
        raise ConfigError(f"{where}: leg {robot.leg_names[i]} has been removed")
    return i


# ----------------------------------------------------------------------------- composition
@dataclass(frozen=True)
class Fault:
    """A change of the robot in the middle of an episode.

    Attributes:
        time: when it happens [s].
        robot: the robot from then on (same structure as before: only servos, locks and friction differ).
    """

    time: float
    robot: RobotSpec
