"""Fitness functions: a Rollout -> (B,) scores, higher is better."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.api.interfaces import Fitness
from gaitlab.api.types import Rollout
from gaitlab.engine.metrics import forward_distance, score_distance


@dataclass(frozen=True)
class DistanceConfig:
    """Options of the ``distance`` fitness.

    Attributes:
        flipped_score: score of an episode in which the body turned upside down (the study's -10).
        unstable_score: score of an episode whose simulation diverged.
        yaw: metres of forward distance one radian of RMS heading error costs [m/rad] (>= 0).
        tilt: metres one radian of RMS body tilt costs [m/rad] (>= 0).
        drift: metres one metre of lateral drift costs [m/m] (>= 0).
        contact: metres a foot-contact share of 1 (every foot always down) costs [m] (>= 0).

    The terms are defined in :mod:`gaitlab.fitnesses.terms`; with every weight 0 (the default) the
    score is the plain forward distance, computed exactly as before the terms existed.
    """

    flipped_score: float = -10.0
    unstable_score: float = -10.0
    yaw: float = 0.0
    tilt: float = 0.0
    drift: float = 0.0
    contact: float = 0.0

    def __post_init__(self):
        for name in ("yaw", "tilt", "drift", "contact"):
            w = getattr(self, name)
            if not (np.isfinite(w) and w >= 0):
                raise ValueError(f"{name} weight must be a finite number >= 0, got {w}")

    @property
    def weights(self) -> dict[str, float]:
        """The non-zero term weights, by term name."""
        return {n: float(getattr(self, n)) for n in ("yaw", "tilt", "drift", "contact") if getattr(self, n) != 0}


class DistanceFitness(Fitness):
    """Forward (+x) displacement of the base at the end of the episode [m]; flipped robots score -10.

    Optional penalty terms (``--fitness-opt yaw=0.5,tilt=0.2``, see :class:`DistanceConfig` and
    :mod:`gaitlab.fitnesses.terms`): ``score = distance - sum_k weight_k term_k`` for episodes that
    neither flipped nor diverged.
    """

    name = "distance"
    Config = DistanceConfig

    @property
    def flip_decides(self) -> bool:
        # flipped -> flipped_score unless the episode also diverged, later perhaps -> unstable_score
        return self.config.flipped_score == self.config.unstable_score

    def __call__(self, rollout: Rollout) -> np.ndarray:
        weights = self.config.weights
        if not weights:  # the study's fitness, bit-identical to before the terms
            return score_distance(rollout, self.config.flipped_score, self.config.unstable_score)
        from gaitlab.fitnesses.terms import TERM_FUNCTIONS

        score = forward_distance(rollout).astype(float)
        for name, w in weights.items():
            score = score - w * TERM_FUNCTIONS[name](rollout)
        score = np.where(rollout.flipped, self.config.flipped_score, score)
        return np.where(rollout.unstable | ~np.isfinite(score), self.config.unstable_score, score)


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
    the legs that touched (:func:`gaitlab.engine.metrics.mean_slip_distance`), so both terms are metres:
    a gait whose feet each slide 0.5 m while the body walks 1.5 m scores 1.0 with weight 1.
    Flipped robots score -10 as with ``distance``.
    """

    name = "slip"
    Config = SlipConfig

    @property
    def flip_decides(self) -> bool:
        return self.config.flipped_score == self.config.unstable_score

    def __call__(self, rollout: Rollout) -> np.ndarray:
        from gaitlab.engine.metrics import mean_slip_distance  # metrics imports this module

        score = forward_distance(rollout).astype(float) - self.config.weight * mean_slip_distance(rollout)
        score = np.where(rollout.flipped, self.config.flipped_score, score)
        return np.where(rollout.unstable | ~np.isfinite(score), self.config.unstable_score, score)
