"""Leg phase patterns of the classic hexapod gaits, derived from a robot's leg layout.

A gait is described by the phase phi_i [rad] of each leg's stepping cycle: a controller that moves leg i
as a function of ``omega t + phi_i`` makes a leg with a larger phi_i run ahead. Legs are ranked on each
side from rear (rank 0) to front by their mount's x coordinate, so the patterns also fit other leg counts
(a quadruped's "tripod" is a trot). Phases are returned relative to leg 0 (phi_0 = 0) and wrapped into
[0, 2 pi).

* ``tripod``: neighbours on a side and contralateral pairs in antiphase; two alternating tripods
  ({0, 2, 4} = FR, RR, ML vs {1, 3, 5} = MR, RL, FL on the hexapod), duty factor 1/2.
* ``ripple``: a metachronal wave from rear to front on each side, lag 1/n_side cycle per leg, the two
  sides half a cycle apart (two legs swing at a time, overlapping).
* ``wave``: one leg at a time, rear to front up the right side, then rear to front up the left side:
  lag 1/L cycle per step in the sequence (2 pi / 6 on the hexapod).
"""

from __future__ import annotations

import math

import numpy as np

GAITS = ("tripod", "ripple", "wave")


def _ranks(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L,) rank from the rear on its side, (L,) legs on that side, (L,) bool left side."""
    x = np.array([leg.mount[0] for leg in robot.legs], dtype=float)
    left = np.array([leg.side > 0 for leg in robot.legs], dtype=bool)
    rank = np.zeros(robot.n_legs, dtype=int)
    n_side = np.zeros(robot.n_legs, dtype=int)
    for side in (False, True):
        idx = np.flatnonzero(left == side)
        order = idx[np.argsort(x[idx], kind="stable")]
        rank[order] = np.arange(order.size)
        n_side[idx] = idx.size
    return rank, n_side, left


def swing_onsets(robot, gait: str) -> np.ndarray:
    """(L,) fraction of the cycle [0, 1) at which each leg starts its swing, in ``gait``."""
    rank, n_side, left = _ranks(robot)
    if gait == "tripod":
        s = 0.5 * (rank + left)
    elif gait == "ripple":
        s = rank / np.maximum(n_side, 1) + 0.5 * left
    elif gait == "wave":
        n_right = int(np.sum(~left))
        s = (rank + n_right * left) / robot.n_legs
    else:
        raise ValueError(f"unknown gait {gait!r}; gaits: {', '.join(GAITS)}")
    return np.mod(s, 1.0)


def gait_phases(robot, gait: str) -> np.ndarray:
    """(L,) leg phases phi_i [rad] in [0, 2 pi), relative to leg 0, of ``gait`` (see the module doc).

    A leg that starts its swing a fraction s later in the cycle runs behind by 2 pi s.
    """
    s = swing_onsets(robot, gait)
    phi = -2.0 * math.pi * (s - s[0])
    phi = np.mod(phi, 2.0 * math.pi)
    return np.where(np.isclose(phi, 2.0 * math.pi), 0.0, phi)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into (-pi, pi] [rad], any shape."""
    a = np.asarray(a, dtype=float)
    return math.pi - np.mod(math.pi - a, 2.0 * math.pi)


__all__ = ["GAITS", "gait_phases", "swing_onsets", "wrap_angle"]
