"""Gait metrics computed from a Rollout, the same way for every engine."""

from __future__ import annotations

import numpy as np

from gaitlab.core.fitness import forward_distance
from gaitlab.core.types import Rollout


def basic_metrics(rollout: Rollout, i: int = 0) -> dict[str, float | bool | list]:
    """Headline metrics of episode ``i``.

    Returns:
        distance_m: forward (x) displacement [m]; lateral_m: y displacement [m];
        speed_mps: distance / episode time [m/s]; height_mean_m: mean base height [m];
        min_up_z: lowest z of the body's up axis (1 upright, < 0 upside down);
        duty_factor: per leg, share of samples with the foot on the floor;
        flipped, unstable: failure flags.
    """
    ep = rollout.episode(i)
    t_end = float(ep.t[-1]) if ep.t.size else 0.0
    dist = float(forward_distance(ep)[0])
    return {
        "distance_m": dist,
        "lateral_m": float(ep.base_pos[0, -1, 1] - ep.base_start[0, 1]),
        "speed_mps": dist / t_end if t_end > 0 else 0.0,
        "height_mean_m": float(np.mean(ep.base_pos[0, :, 2])),
        "min_up_z": float(np.min(ep.up_z[0])),
        "duty_factor": [float(x) for x in ep.foot_contact[0].mean(axis=0)],
        "flipped": bool(ep.flipped[0]),
        "unstable": bool(ep.unstable[0]),
    }
