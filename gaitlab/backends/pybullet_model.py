"""A robot loaded in a PyBullet physics client: its body, joints, feet and servos (shared by the
parametric and the imported robots' loaders)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.robots.spec import RobotSpec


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
    #: an imported robot's base: its centre of mass (3,) and inertial frame (x, y, z, w) in the base link
    #: frame (PyBullet reports the inertial frame; a Rollout gives the link frame). None: they coincide.
    base_inertial: tuple | None = None
    foot_points: np.ndarray | None = None  # (L', 3) an imported robot's foot points in the foot link frames [m]
    #: where this model departs from the robot's description by an approximation, in words (validation reports)
    approximations: tuple[str, ...] = ()
    #: physics sub-steps per step of the backend (the client's step is ``timestep / divide``; ``stable_servos``)
    divide: int = 1

    def servo_list(self) -> list[tuple[float, float, float]]:
        """(kp, kv, tau_max) of each present joint, as floats, for the servo loop."""
        return list(zip(self.kp.tolist(), self.kv.tolist(), self.tau_max.tolist()))
