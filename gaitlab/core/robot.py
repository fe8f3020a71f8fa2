"""The legged-robot interface that core, controllers, defects, measures and metrics rely on.

A robot is described once, engine-neutrally; each backend emits its own engine model from it. The
parametric :class:`gaitlab.robots.spec.RobotSpec` implements this interface; an imported model file can
implement it too. Robots are plugins (``gaitlab_register_robots``): a name and a factory returning the
description.

Shapes: L legs, J joints (``J = 3 L`` for the parametric robot: coxa, femur, tibia per leg).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

#: Joint kinds of a leg, body outwards: coxa (body/hip yaw), femur (knee pitch), tibia (foot pitch).
JOINT_KINDS = ("coxa", "femur", "tibia")


@runtime_checkable
class LeggedRobot(Protocol):
    """What gaitlab needs to know of a legged robot."""

    name: str

    @property
    def n_legs(self) -> int:
        """L."""

    @property
    def leg_names(self) -> tuple[str, ...]:
        """(L,) leg names, e.g. ``("FR", "MR", ...)``."""

    @property
    def n_joints(self) -> int:
        """J, actuated joints (of present and removed legs alike)."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """(J,) ``"<leg>.<kind>"``."""

    @property
    def present(self) -> np.ndarray:
        """(L,) bool: the leg exists (not removed)."""

    @property
    def joint_present(self) -> np.ndarray:
        """(J,) bool: the joint exists."""

    @property
    def joint_limits(self) -> np.ndarray:
        """(J, 2) lower and upper joint limits [rad] (a locked joint: its lock angle twice)."""

    @property
    def total_mass(self) -> float:
        """Mass of the robot [kg]."""

    def initial_joint_angles(self) -> np.ndarray:
        """(J,) the pose the robot starts in [rad]."""


class ModelEdit:
    """An edit of each engine's model that the robot description cannot express (e.g. a payload off the
    centre of mass): a defect attaches it to the robot it returns, and each backend applies it to the model
    it emits for that robot (MJCF before MuJoCo compiles it, URDF before PyBullet loads it).

    Subclasses are frozen dataclasses (hashable, compared by value) and implement the engines they support;
    ``gaitlab.testing.check_model_edits`` checks that both engines then agree (mass, centre of mass).
    """

    #: Mass the edit adds to the robot [kg] (counted in ``total_mass``).
    added_mass: float = 0.0

    def apply_mjcf(self, root) -> None:
        """Edit the dm-control ``mjcf`` model ``root`` in place (its torso body is ``torso``)."""
        raise NotImplementedError(f"{type(self).__name__} has no MuJoCo edit")

    def apply_urdf(self, text: str) -> str:
        """The edited URDF text (its base link is ``torso``)."""
        raise NotImplementedError(f"{type(self).__name__} has no URDF edit")


def build_robot(name: str, registry=None) -> LeggedRobot:
    """The robot registered as ``name`` (a factory call); ConfigError naming the robots there are."""
    from gaitlab.core.errors import ConfigError, PluginError
    from gaitlab.core.plugins import get_registry

    if not isinstance(name, str):
        raise ConfigError(f"robot: expected a registered robot's name, got a {type(name).__name__}")
    registry = registry if registry is not None else get_registry()
    names = registry.names("robot")
    if name not in names:
        raise ConfigError(f"unknown robot {name!r}; available: {', '.join(names) or 'none'}")
    factory = registry.get("robot", name)
    try:
        robot = factory()
    except Exception as exc:
        raise PluginError(f"robot {name!r} could not be built: {type(exc).__name__}: {exc}") from exc
    if not isinstance(robot, LeggedRobot):
        raise PluginError(f"robot {name!r}: its factory returned {type(robot).__name__}, not a legged robot "
                          "(see gaitlab.core.robot.LeggedRobot)")
    return robot
