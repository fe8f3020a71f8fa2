"""A fitness that prefers straight walking: forward distance minus drift and heading penalties."""

from dataclasses import dataclass

import numpy as np

from gaitlab.core.fitness import score_distance
from gaitlab.core.interfaces import Fitness


@dataclass(frozen=True)
class StraightConfig:
    """Attributes: drift_weight [1]: per metre of lateral drift; heading_weight [m/rad]: per radian of yaw."""

    drift_weight: float = 1.0
    heading_weight: float = 0.5


class StraightFitness(Fitness):
    """(B,) forward distance [m] - drift_weight |y drift| - heading_weight |final yaw|; failures as ``distance``."""

    name = "straight"
    Config = StraightConfig

    def __call__(self, rollout):
        score = score_distance(rollout)
        ok = ~(rollout.flipped | rollout.unstable)
        drift = np.abs(rollout.base_pos[:, -1, 1] - rollout.base_start[:, 1])
        w, x, y, z = (rollout.base_quat[:, -1, k] for k in range(4))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c = self.config
        return np.where(ok, score - c.drift_weight * drift - c.heading_weight * np.abs(yaw), score)
