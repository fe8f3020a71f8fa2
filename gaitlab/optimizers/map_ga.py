"""A genetic algorithm seeded from a behaviour-performance map: screen diverse elites, then evolve.

After heavy damage the map's best intact gaits mostly fail (IT&E's GP, whose prior is the intact
performance, keeps proposing their neighbours), but somewhere in a map of thousands of gaits that use
the legs in different ways there are gaits that still walk on what is left. ``map-ga`` spends its first
``screen`` evaluations on elites spread over the map's behaviour space -- farthest-point sampling over
the descriptors of the elites that walked at least the map's median on the intact robot, from a
seeded start -- and then runs the study's GA (:class:`~gaitlab.optimizers.ga.GeneticAlgorithm`) from the
``pop_size`` best screened gaits. Screening generations are not jittered (their scores are compared
with each other); the GA's own t_max jitter then applies as usual.

The run's controller must be the map's (``gaitlab bench adapt`` and ``gaitlab adapt`` set it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.optimizers.ga import GAConfig, GeneticAlgorithm
from gaitlab.optimizers.maps import load_map


@dataclass(frozen=True)
class MapGAConfig(GAConfig):
    """Options of ``map-ga``: the GA's (see :class:`~gaitlab.optimizers.ga.GAConfig`; ``init`` is ignored)
    plus

    Attributes:
        map: path of the map (``.npz`` or a map-elites run folder) or the name of a shipped map; empty: the
            default map shipped with gaitlab.
        screen: elites evaluated before the GA starts (a multiple of ``pop_size``, at least ``pop_size``).
        rescore: re-score the kept parents every generation, as the study's GA does (needed when t_max is
            jittered). ``false`` (with ``tmax_jitter=false``): a (mu + lambda) GA on a deterministic engine,
            every evaluation a new child; the ``pop_size`` best gaits seen so far breed.
    """

    init: str = "map"
    map: str = ""
    screen: int = 64
    rescore: bool = True

    def __post_init__(self):
        super().__post_init__()
        if self.screen < self.pop_size or self.screen % self.pop_size:
            raise ConfigError(f"screen must be a positive multiple of pop_size ({self.pop_size}), got {self.screen}")
        if not self.rescore and self.tmax_jitter:
            raise ConfigError("rescore=false keeps the parents' scores, which a jittered t_max makes incomparable: "
                              "give tmax_jitter=false too")


def spread_elites(measures: np.ndarray, objectives: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n,) row indices of elites spread over behaviour space (farthest-point sampling).

    Args:
        measures: (N, M) the elites' descriptors. objectives: (N,) their intact scores.
        n: how many to pick (at most N). rng: picks the first one among the candidates.

    The candidates are the elites scoring at least the median (all of them when fewer than ``n`` do);
    each next pick is the candidate farthest (Euclidean, descriptor units) from every pick so far.
    """
    cand = np.flatnonzero(objectives >= np.median(objectives))
    if cand.size < n:
        cand = np.arange(objectives.size)
    n = min(n, cand.size)
    picks = [int(cand[rng.integers(cand.size)])]
    dist = np.linalg.norm(measures[cand] - measures[picks[0]], axis=1)
    for _ in range(n - 1):
        k = int(np.argmax(dist))
        picks.append(int(cand[k]))
        dist = np.minimum(dist, np.linalg.norm(measures[cand] - measures[cand[k]], axis=1))
    return np.asarray(picks, dtype=int)


class MapSeededGA(GeneticAlgorithm):
    """``screen`` spread elites of a map, then the GA from the best ``pop_size`` of them."""

    name = "map-ga"
    searches_map = True
    Config = MapGAConfig
    state_attrs = ("population", "scores", "screened", "screened_scores", "map_digest")

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None, initial=None):
        super().__init__(space, config, rng, initial)
        self.map = load_map(self.config.map or None)
        if self.map.size < self.config.pop_size:
            raise ConfigError(f"optimizer 'map-ga': the map {self.map.source!r} holds {self.map.size} elites, "
                              f"fewer than pop_size {self.config.pop_size}")
        if self.map.solutions.shape[1] != space.size:
            raise ConfigError(f"optimizer 'map-ga': the map {self.map.source!r} holds gaits of "
                              f"{self.map.solutions.shape[1]} parameters ({self.map.controller} "
                              f"{self.map.controller_config}), the run's controller has {space.size}: run with "
                              "the map's controller and options")
        self.map_digest = self.map.digest()
        n = min(self.config.screen, self.map.size)
        n -= n % self.config.pop_size
        self.screen_rows = spread_elites(self.map.measures, self.map.objectives, n, self.rng)  # (S,)
        self.screened = np.empty((0, space.size))  # (k, P) screened so far
        self.screened_scores = np.empty(0)  # (k,)

    @property
    def screening(self) -> bool:
        return len(self.screened_scores) < len(self.screen_rows)

    def _ask(self) -> np.ndarray:
        if self.screening:
            k = len(self.screened_scores)
            rows = self.screen_rows[k: k + self.config.pop_size]
            return np.clip(self.map.solutions[rows], self.space.low, self.space.high)
        if self.config.rescore:
            return super()._ask()
        order = np.argsort(-self.scores, kind="stable")
        parents = self.population[order[: self.n_keep]]
        children = np.empty((self.config.pop_size, self.space.size))
        for k in range(self.config.pop_size):
            a, b = self.rng.choice(len(parents), size=2, replace=len(parents) < 2)
            children[k] = self._crossover(parents[a], parents[b])
        return self._mutate(children)

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        if not self.screening and not self.config.rescore:  # (mu + lambda): the best pop_size seen survive
            pool, pool_scores = np.concatenate([self.population, params]), np.concatenate([self.scores, scores])
            top = np.argsort(-pool_scores, kind="stable")[: self.config.pop_size]
            self.population, self.scores = pool[top], pool_scores[top]
            return
        if not self.screening:
            return super()._tell(params, scores, measures, info)
        self.screened = np.concatenate([self.screened, params])
        self.screened_scores = np.concatenate([self.screened_scores, scores])
        if not self.screening:  # the GA starts from the best screened gaits
            top = np.argsort(-self.screened_scores, kind="stable")[: self.config.pop_size]
            self.population, self.scores = self.screened[top].copy(), self.screened_scores[top].copy()

    def episode_duration(self, base: float) -> float:
        if self.screening:
            return base
        return super().episode_duration(base)

    def load_state_dict(self, state: dict) -> None:
        if state.get("own", {}).get("map_digest") != self.map_digest:
            raise ValueError("the checkpoint was made with another map")
        super().load_state_dict(state)
