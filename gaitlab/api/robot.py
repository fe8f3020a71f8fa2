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

    @property
    def legs(self) -> tuple:
        """(L,) the legs, each with at least ``name``, ``mount`` (3,) [m] in the body frame, ``present`` and
        ``mass`` [kg]."""

    @property
    def leg_joints(self) -> tuple[tuple[int, ...], ...]:
        """(L,) per leg the indices of its joints in the joint vector."""

    @property
    def file_joint_names(self) -> tuple[str, ...]:
        """(J,) the joints' names in the engine models (an imported robot: in its model file)."""

    @property
    def neutral_pose(self) -> np.ndarray | None:
        """(J,) the angles an oscillating controller moves about [rad], or None for all zero."""

    @property
    def body_size(self) -> tuple[float, float, float] | None:
        """(3,) the torso box's full size [m], or None where the torso is not a box (an imported model)."""

    @property
    def parametric(self) -> bool:
        """Every leg is the parametric coxa-femur-tibia chain (what presets and leg-structured controllers
        are written for)."""

    @property
    def path(self) -> str | None:
        """The model file the robot was imported from, or None for a parametric robot."""

    def joint_servos(self) -> tuple[dict, ...]:
        """(J,) per joint its servo: ``kp`` [N m/rad], ``kv`` [N m s/rad], ``torque_limit`` [N m], ``servo``
        (where the numbers came from) and ``initial`` angle [rad]."""


def leg_joint_indices(robot) -> list[np.ndarray]:
    """(L,) per leg the (J_l,) indices of its joints in the joint vector: the robot's ``leg_joints`` where it
    has them (an imported robot, any number of joints per leg), else J / L consecutive joints per leg."""
    return [np.asarray(x, dtype=int) for x in robot.leg_joints]


def mirror_legs(robot, tol: float = 1e-9) -> list[int | None]:
    """(L,) for each leg of ``robot`` the index of the leg mounted at its mirror image across the body's
    x-z plane (mount (x, -y); a leg on the mid-line is its own image), None where there is none. Positions
    match within ``tol`` [m]."""
    legs = list(robot.legs)
    out: list[int | None] = []
    for leg in legs:
        mx, my = leg.mount[0], -leg.mount[1]
        match = [j for j, o in enumerate(legs) if abs(o.mount[0] - mx) < tol and abs(o.mount[1] - my) < tol]
        out.append(match[0] if match else None)
    return out


def mirror_columns(names: tuple[str, ...], robot) -> np.ndarray:
    """(P,) column indices: ``params[:, idx]`` is the mirror image of ``params`` for genes named
    ``<leg>.<joint>.<gene>`` (each leg driven by its mirror leg's genes); genes of no leg (a shared frequency)
    stay where they are. ValueError for a leg without a mirror image."""
    legs = [leg.name for leg in robot.legs]
    images = mirror_legs(robot)
    if None in images:
        raise ValueError(f"leg {legs[images.index(None)]} has no mirror image")
    mirror = {legs[i]: legs[j] for i, j in enumerate(images)}
    where = {n: k for k, n in enumerate(names)}
    idx = []
    for n in names:
        head, _, rest = n.partition(".")
        idx.append(where[f"{mirror[head]}.{rest}"] if head in mirror else where[n])
    return np.asarray(idx)


def mirror_damage(specs, robot) -> tuple[dict, ...]:
    """The mirror image of a damage (defect specs): every ``leg`` named replaced by its mirror leg's name.
    ValueError for a leg without a mirror image."""
    legs = [leg.name for leg in robot.legs]
    images = mirror_legs(robot)
    mirror = {legs[i]: legs[j] for i, j in enumerate(images) if j is not None}
    out = []
    for spec in specs:
        spec = dict(spec)
        if "leg" in spec:
            if spec["leg"] not in mirror:
                raise ValueError(f"leg {spec['leg']!r} has no mirror image")
            spec["leg"] = mirror[spec["leg"]]
        out.append(spec)
    return tuple(out)


def three_joint_legs(robot) -> bool:
    """Every leg of ``robot`` is a coxa-femur-tibia chain of the parametric description (J = 3 L), what the
    gait presets and the leg-structured controllers (``sincos``, ``cpg``, ``poses``) are written for."""
    return robot.parametric and robot.n_joints == 3 * robot.n_legs


def require_three_joint_legs(robot, controller: str) -> None:
    """ConfigError unless :func:`three_joint_legs` (one line naming the controller and the robot)."""
    from gaitlab.api.errors import ConfigError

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


