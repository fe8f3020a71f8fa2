"""Penalty terms of the ``distance`` fitness: heading error, body tilt, lateral drift, foot-contact share.

The study's gaits rocked, curved or slid; its discussion proposed taking yaw and tilt into account and
rewarding less ground contact. Each term is a (B,) array computed from a Rollout alone (the same on
every engine); the ``distance`` fitness subtracts ``weight x term`` from the forward distance [m], so a
weight is metres of forward distance one unit of the term costs:

* ``yaw`` [rad]: RMS over the episode's samples of the body's yaw (heading) about world z, wrapped
  into [-pi, pi); the robot starts facing +x (yaw 0). A gait that curves or yaws from side to side
  scores high.
* ``tilt`` [rad]: RMS over the samples of the angle between the body's up axis and world z (roll and
  pitch together, ``arccos(up_z)``). Rocking scores high.
* ``drift`` [m]: |lateral (y) displacement of the base| from its start to the last sample.
* ``contact`` [0, 1]: share of (sample, leg) pairs with the foot on the floor, over all L legs (a
  removed leg never touches, which lowers every gait of that robot alike).

No engine imports here (gaitlab.core).
"""

from __future__ import annotations

import numpy as np

from gaitlab.api.types import Rollout

#: term name -> (unit, one-line meaning), the order the fitness subtracts them in
TERMS: dict[str, tuple[str, str]] = {
    "yaw": ("rad", "RMS heading (yaw) error about world z"),
    "tilt": ("rad", "RMS body tilt (angle of the up axis from vertical)"),
    "drift": ("m", "|lateral (y) displacement| at the end"),
    "contact": ("share", "share of samples x legs with the foot on the floor"),
}


def yaw_angles(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) -> (...) yaw about world z [rad] in [-pi, pi] (0 = facing +x)."""
    q = np.asarray(quat, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_error(rollout: Rollout) -> np.ndarray:
    """(B,) RMS yaw over the samples [rad]."""
    yaw = (yaw_angles(rollout.base_quat) + np.pi) % (2.0 * np.pi) - np.pi
    return np.sqrt(np.mean(yaw ** 2, axis=1))


def final_heading_error(rollout: Rollout) -> np.ndarray:
    """(B,) |yaw| at the last sample [rad] (how far the body turned away from +x)."""
    return np.abs((yaw_angles(rollout.base_quat[:, -1]) + np.pi) % (2.0 * np.pi) - np.pi)


def tilt_angles(rollout: Rollout) -> np.ndarray:
    """(B, T) angle between the body's up axis and world z [rad], in [0, pi]."""
    return np.arccos(np.clip(rollout.up_z, -1.0, 1.0))


def tilt_rms(rollout: Rollout) -> np.ndarray:
    """(B,) RMS body tilt over the samples [rad]."""
    return np.sqrt(np.mean(tilt_angles(rollout) ** 2, axis=1))


def lateral_drift(rollout: Rollout) -> np.ndarray:
    """(B,) |y displacement of the base| from its start to the last sample [m]."""
    return np.abs(rollout.base_pos[:, -1, 1] - rollout.base_start[:, 1])


def contact_share(rollout: Rollout) -> np.ndarray:
    """(B,) share of (sample, leg) pairs with the foot touching the floor, in [0, 1]."""
    return np.mean(rollout.foot_contact, axis=(1, 2)).astype(float)


TERM_FUNCTIONS = {"yaw": yaw_error, "tilt": tilt_rms, "drift": lateral_drift, "contact": contact_share}


def term_values(rollout: Rollout) -> dict[str, np.ndarray]:
    """Every term's (B,) values, by name (see :data:`TERMS` for units)."""
    return {name: fn(rollout) for name, fn in TERM_FUNCTIONS.items()}
