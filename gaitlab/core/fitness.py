"""Fitness functions: a Rollout -> (B,) scores, higher is better."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.core.interfaces import Fitness
from gaitlab.core.types import Rollout


@dataclass(frozen=True)
class DistanceConfig:
    """Options of the ``distance`` fitness.

    Attributes:
        flipped_score: score of an episode in which the body turned upside down (the study's -10).
        unstable_score: score of an episode whose simulation diverged.
    """

    flipped_score: float = -10.0
    unstable_score: float = -10.0


class DistanceFitness(Fitness):
    """Forward (+x) displacement of the base at the end of the episode [m]; flipped robots score -10."""

    name = "distance"
    Config = DistanceConfig

    def __call__(self, rollout: Rollout) -> np.ndarray:
        return score_distance(rollout, self.config.flipped_score, self.config.unstable_score)


def forward_distance(rollout: Rollout) -> np.ndarray:
    """(B,) x displacement of the base from its start to the last sample [m]."""
    return rollout.base_pos[:, -1, 0] - rollout.base_start[:, 0]


def score_distance(rollout: Rollout, flipped_score: float = -10.0, unstable_score: float = -10.0) -> np.ndarray:
    """(B,) forward distance, replaced by ``flipped_score`` / ``unstable_score`` for failed episodes."""
    score = forward_distance(rollout).astype(float)
    score = np.where(rollout.flipped, flipped_score, score)
    score = np.where(rollout.unstable | ~np.isfinite(score), unstable_score, score)
    return score


def failure_reasons(rollout: Rollout) -> list[str | None]:
    """Per episode ``"unstable"``, ``"flipped"`` or None."""
    out: list[str | None] = []
    for unstable, flipped in zip(rollout.unstable, rollout.flipped):
        out.append("unstable" if unstable else "flipped" if flipped else None)
    return out
