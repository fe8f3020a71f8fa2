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


def leg_joint_indices(robot) -> list[np.ndarray]:
    """(L,) per leg the (J_l,) indices of its joints in the joint vector: the robot's ``leg_joints`` where it
    has them (an imported robot, any number of joints per leg), else J / L consecutive joints per leg."""
    legs = getattr(robot, "leg_joints", None)
    if legs is not None:
        return [np.asarray(x, dtype=int) for x in legs]
    per = robot.n_joints // robot.n_legs
    return [np.arange(i * per, (i + 1) * per) for i in range(robot.n_legs)]


def mirror_legs(robot, tol: float = 1e-9) -> list[int | None]:
    """(L,) for each leg of ``robot`` the index of the leg mounted at its mirror image across the body's
    x-z plane (mount (x, -y); a leg on the mid-line is its own image), None where there is none. Positions
    match within ``tol`` [m]."""
    legs = list(getattr(robot, "legs", ()))
    out: list[int | None] = []
    for leg in legs:
        mx, my = leg.mount[0], -leg.mount[1]
        match = [j for j, o in enumerate(legs) if abs(o.mount[0] - mx) < tol and abs(o.mount[1] - my) < tol]
        out.append(match[0] if match else None)
    return out


def three_joint_legs(robot) -> bool:
    """Every leg of ``robot`` is a coxa-femur-tibia chain of the parametric description (J = 3 L), what the
    gait presets and the leg-structured controllers (``sincos``, ``cpg``, ``poses``) are written for."""
    return robot.n_joints == 3 * robot.n_legs and all(hasattr(leg, "tibia") for leg in getattr(robot, "legs", ()))


def require_three_joint_legs(robot, controller: str) -> None:
    """ConfigError unless :func:`three_joint_legs` (one line naming the controller and the robot)."""
    from gaitlab.core.errors import ConfigError

    if not three_joint_legs(robot):
        raise ConfigError(f"controller {controller!r} drives parametric legs of three joints (coxa, femur, tibia); "
                          f"robot {robot.name!r} has {robot.n_joints} joints on {robot.n_legs} legs: use "
                          "controller 'sine'")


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


#: File name endings that ``--robot`` reads as a model file to import (robot ``imported``, option ``path``).
MODEL_SUFFIXES = (".xml", ".mjcf", ".urdf")


def parse_robot(text: str) -> tuple[str, dict]:
    """``"NAME"``, ``"NAME:key=value,..."`` or a model file ``"path/to/model.xml"`` (``.urdf``, ``.mjcf``;
    options after ``:`` too, as in ``ant.xml:kp=50``) -> (registered name, options)."""
    from gaitlab.core.config import parse_kv
    from gaitlab.core.errors import ConfigError

    if not isinstance(text, str):
        raise ConfigError(f"robot: expected a registered robot's name, got a {type(text).__name__}")
    head, sep, rest = text.partition(":")
    for suffix in MODEL_SUFFIXES:  # a path may hold ':' itself: split at the ':' after the suffix
        at = text.lower().find(suffix + ":")
        if text.lower().endswith(suffix) or at >= 0:
            end = len(text) if text.lower().endswith(suffix) else at + len(suffix)
            head, sep, rest = text[:end], text[end:end + 1], text[end + 1:]
            options = parse_kv(rest, f"robot {head!r}") if sep else {}
            if "path" in options:
                raise ConfigError(f"robot {head!r}: 'path' is the file itself, not an option")
            return "imported", {"path": head, **options}
    name = head.strip()
    if not name:
        raise ConfigError(f"robot {text!r}: expected NAME, NAME:key=value,... or a model file (.xml, .urdf)")
    return name, (parse_kv(rest, f"robot {name!r}") if sep else {})


def _check_options(name: str, factory, options: dict) -> None:
    """ConfigError for an option the factory does not take (its keyword parameters are the options)."""
    import inspect

    from gaitlab.core.errors import ConfigError

    if not options:
        return
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin or a C callable: let the call decide
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    known = [n for n, p in params.items() if n != "name" and p.kind in
             (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    for key in options:
        if key not in known:
            raise ConfigError(f"robot {name!r}: unknown option {key!r}; options: {', '.join(known) or 'none'}")


def build_robot(name: str, registry=None) -> LeggedRobot:
    """The robot ``name`` names (see :func:`parse_robot`) built by its registered factory, called with the
    options as keyword arguments; ConfigError naming the robots there are, or a bad option."""
    from gaitlab.core.errors import ConfigError, PluginError
    from gaitlab.core.plugins import get_registry

    key, options = parse_robot(name)
    registry = registry if registry is not None else get_registry()
    names = registry.names("robot")
    if key not in names:
        raise ConfigError(f"unknown robot {key!r}; available: {', '.join(names) or 'none'} "
                          "(or a model file: .xml, .urdf)")
    factory = registry.get("robot", key)
    _check_options(key, factory, options)
    try:
        robot = factory(**options)
    except ConfigError:
        raise
    except TypeError as exc:
        if options and "keyword argument" in str(exc):  # an option a **kwargs factory passed on did not fit
            raise ConfigError(f"robot {key!r}: unknown option ({exc})") from exc
        raise PluginError(f"robot {key!r} could not be built: {type(exc).__name__}: {exc}") from exc
    except Exception as exc:
        raise PluginError(f"robot {key!r} could not be built: {type(exc).__name__}: {exc}") from exc
    if not isinstance(robot, LeggedRobot):
        raise PluginError(f"robot {key!r}: its factory returned {type(robot).__name__}, not a legged robot "
                          "(see gaitlab.core.robot.LeggedRobot)")
    return robot
