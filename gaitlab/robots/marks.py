"""Colours that show a robot's damage in rendered videos (the conventions of :mod:`gaitlab.robots.diagram`).

Every engine's renderer paints its geoms with :func:`damage_colors`, so a damaged part looks the same on
MuJoCo and PyBullet: a locked joint's link red, a freed (passive) joint's link magenta, a weakened servo's
link orange, a shortened link yellow, a slippery foot blue, a removed leg a red stump at its mount.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.robots.spec import RobotSpec

TORSO = (0.20, 0.32, 0.62, 1.0)
LINK = (0.72, 0.72, 0.72, 1.0)
FOOT = (0.25, 0.25, 0.25, 1.0)
LOCKED = (0.85, 0.10, 0.10, 1.0)
FREED = (0.85, 0.20, 0.80, 1.0)
WEAK = (0.95, 0.55, 0.10, 1.0)
SHORTENED = (0.95, 0.85, 0.15, 1.0)
SLIPPERY = (0.15, 0.55, 0.95, 1.0)
STUMP = (0.85, 0.10, 0.10, 1.0)
#: Radius of the sphere drawn at the mount of a removed leg [m].
STUMP_RADIUS = 0.014


@dataclass(frozen=True)
class DamageColors:
    """RGBA colours of a robot's parts.

    Attributes:
        torso: (4,); links: (L, 3, 4) coxa, femur, tibia of each leg; feet: (L, 4).
        stumps: (K, 3) mount points of the removed legs in the torso frame [m].
    """

    torso: np.ndarray
    links: np.ndarray
    feet: np.ndarray
    stumps: np.ndarray


def damage_colors(robot, intact=None) -> DamageColors:
    """Colours of ``robot`` (a RobotSpec) against ``intact`` (the undamaged one; None: ``robot`` itself, so
    only locks, freed joints and removed legs show). A robot of another kind gets the plain colours."""
    if not isinstance(robot, RobotSpec):
        n = robot.n_legs
        return DamageColors(np.array(TORSO), np.tile(LINK, (n, 3, 1)), np.tile(FOOT, (n, 1)), np.zeros((0, 3)))
    ref = intact if isinstance(intact, RobotSpec) and intact.n_legs == robot.n_legs else robot
    n = robot.n_legs
    links = np.tile(np.array(LINK), (n, 3, 1))
    feet = np.tile(np.array(FOOT), (n, 1))
    stumps = []
    for i, (leg, ref_leg) in enumerate(zip(robot.legs, ref.legs)):
        if not leg.present:
            stumps.append(leg.mount)
            continue
        for j in range(3):
            servo, ref_servo = leg.servos[j], ref_leg.servos[j]
            if leg.locked[j] is not None:
                links[i, j] = LOCKED
            elif servo.passive:
                links[i, j] = FREED
            elif servo.torque_limit < ref_servo.torque_limit or servo.kp < ref_servo.kp:
                links[i, j] = WEAK
            elif leg.links[j].length < ref_leg.links[j].length:
                links[i, j] = SHORTENED
        if leg.foot_friction < ref_leg.foot_friction or robot.floor_friction < ref.floor_friction:
            feet[i] = SLIPPERY
    return DamageColors(np.array(TORSO), links, feet, np.array(stumps, dtype=float).reshape(-1, 3))


__all__ = ["DamageColors", "damage_colors"]
