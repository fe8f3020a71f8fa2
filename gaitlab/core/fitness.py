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

    @property
    def flip_decides(self) -> bool:
        # flipped -> flipped_score unless the episode also diverged, later perhaps -> unstable_score
        return self.config.flipped_score == self.config.unstable_score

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


@dataclass(frozen=True)
class SlipConfig:
    """Options of the ``slip`` fitness.

    Attributes:
        weight: metres of forward distance one metre of foot sliding costs (>= 0).
        flipped_score: score of an episode in which the body turned upside down.
        unstable_score: score of an episode whose simulation diverged.
    """

    weight: float = 1.0
    flipped_score: float = -10.0
    unstable_score: float = -10.0

    def __post_init__(self):
        if not self.weight >= 0:
            raise ValueError(f"weight must be >= 0, got {self.weight}")


class SlipFitness(Fitness):
    """Forward distance minus ``weight`` x foot slip [m], to evolve gaits that grip instead of sliding.

    Foot slip is the horizontal path a foot centre travels while it touches the floor, averaged over
    the legs that touched (:func:`gaitlab.core.metrics.mean_slip_distance`), so both terms are metres:
    a gait whose feet each slide 0.5 m while the body walks 1.5 m scores 1.0 with weight 1.
    Flipped robots score -10 as with ``distance``.
    """

    name = "slip"
    Config = SlipConfig

    @property
    def flip_decides(self) -> bool:
        return self.config.flipped_score == self.config.unstable_score

    def __call__(self, rollout: Rollout) -> np.ndarray:
        from gaitlab.core.metrics import mean_slip_distance  # metrics imports this module

        score = forward_distance(rollout).astype(float) - self.config.weight * mean_slip_distance(rollout)
        score = np.where(rollout.flipped, self.config.flipped_score, score)
        return np.where(rollout.unstable | ~np.isfinite(score), self.config.unstable_score, score)
