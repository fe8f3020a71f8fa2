"""The study's genetic algorithm: truncation selection, crossover, mutation by redrawing genes.

Each generation evaluates the whole population (the kept parents too, so that scores stay
comparable when the episode length changes between generations). The defaults are the study's:
population 8, top half kept, uniform crossover, 5 % of genes redrawn from their init ranges, and
t_max alternated every other generation by a random -1..+2 s (the study's trick against gaits that
only hold together until t_max). Beyond the study, off by default: tournament selection with an
elite count, and Gaussian mutation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer


@dataclass(frozen=True)
class GAConfig:
    """Options of the ``ga`` optimizer.

    Attributes:
        pop_size: individuals per generation (a multiple of 4, as in the study).
        keep: fraction of the population kept as parents (truncation selection).
        crossover: ``uniform`` (each gene from either parent) or ``single-point`` (one cut per joint
            chromosome).
        mutation_rate: probability that a child's gene is redrawn from its init range.
        init: ``tripod`` (the preset gait and mutants of it) or ``random`` (drawn from the init ranges).
        tmax_jitter: every other generation (1, 3, 5, ...) the episode lasts t_max + U(-1, 2) s; those
            scores drive selection but not the best so far (which compares t_max episodes only; the
            survivors are re-scored at t_max in the next generation).
        score_limit: stop once the best score reaches it (None: run the generation budget).
        selection: ``truncation`` (the top ``keep`` survive and breed) or ``tournament`` (parents won
            in tournaments of ``tournament_size``; the ``elite`` best survive unchanged).
        mutation: ``redraw`` (from the init range) or ``gaussian`` (``mutation_sigma`` times the bound
            width, clipped to the bounds).
    """

    pop_size: int = 8
    keep: float = 0.5
    crossover: Literal["uniform", "single-point"] = "uniform"
    mutation_rate: float = 0.05
    init: Literal["tripod", "random"] = "tripod"
    tmax_jitter: bool = True
    score_limit: float | None = None
    selection: Literal["truncation", "tournament"] = "truncation"
    tournament_size: int = 2
    elite: int = 0
    mutation: Literal["redraw", "gaussian"] = "redraw"
    mutation_sigma: float = 0.1

    def __post_init__(self):
        if self.pop_size < 4 or self.pop_size % 4:
            raise ConfigError(f"pop_size must be a positive multiple of 4, got {self.pop_size}")
        if not 0 < self.keep < 1:
            raise ConfigError(f"keep must be in (0, 1), got {self.keep}")
        if round(self.keep * self.pop_size) >= self.pop_size:
            raise ConfigError(f"keep {self.keep} keeps the whole population of {self.pop_size}: no children to breed")
        if not 0 <= self.mutation_rate <= 1:
            raise ConfigError(f"mutation_rate must be in [0, 1], got {self.mutation_rate}")
        if not 2 <= self.tournament_size <= self.pop_size:
            raise ConfigError(f"tournament_size must be in [2, pop_size], got {self.tournament_size}")
        if not 0 <= self.elite < self.pop_size:
            raise ConfigError(f"elite must be in [0, pop_size), got {self.elite}")
        if not 0 < self.mutation_sigma <= 1:
            raise ConfigError(f"mutation_sigma must be in (0, 1], got {self.mutation_sigma}")


class GeneticAlgorithm(Optimizer):
    """Truncation-selection GA over a ParamSpace (see the module docstring)."""

    name = "ga"
    Config = GAConfig
    state_attrs = ("population", "scores")

    def __init__(self, space, config=None, rng=None, initial=None):
        super().__init__(space, config, rng, initial)
        if self.config.init == "tripod" and self.initial is None:
            raise ConfigError("optimizer 'ga': init 'tripod' needs a preset gait of the controller (none for this "
                              "robot and controller): use --init random")
        self.population: np.ndarray | None = None  # (N, P), last told
        self.scores: np.ndarray | None = None  # (N,)

    def _check_own(self, own: dict) -> None:
        pop, scores = own.get("population"), own.get("scores")
        if pop is None and scores is None:
            return
        n, p = self.config.pop_size, self.space.size
        if not (isinstance(pop, np.ndarray) and pop.shape == (n, p) and pop.dtype.kind == "f"
                and np.all(np.isfinite(pop))):
            raise ValueError(f"'population' is not ({n}, {p}) finite numbers")
        if not (isinstance(scores, np.ndarray) and scores.shape == (n,) and scores.dtype.kind == "f"
                and not np.any(np.isnan(scores))):
            raise ValueError(f"'scores' is not ({n},) numbers")

    @property
    def n_keep(self) -> int:
        return max(1, int(round(self.config.keep * self.config.pop_size)))

    def _initial_population(self) -> np.ndarray:
        n = self.config.pop_size
        if self.config.init == "random":
            return self.space.sample(self.rng, n)
        seeds = self.initial[:n]
        pop = [seeds]
        while sum(len(p) for p in pop) < n:
            parent = seeds[self.rng.integers(len(seeds))]
            pop.append(self._mutate(parent[None], at_least_one=True))
        return np.concatenate(pop)[:n]

    def _ask(self) -> np.ndarray:
        if self.population is None:
            return self._initial_population()
        order = np.argsort(-self.scores, kind="stable")
        if self.config.selection == "tournament":
            return self._ask_tournament(order)
        parents = self.population[order[: self.n_keep]]
        n_children = self.config.pop_size - len(parents)
        children = np.empty((n_children, self.space.size))
        for k in range(n_children):
            a, b = self.rng.choice(len(parents), size=2, replace=len(parents) < 2)
            children[k] = self._crossover(parents[a], parents[b])
        return np.concatenate([parents, self._mutate(children)])

    def _ask_tournament(self, order: np.ndarray) -> np.ndarray:
        elites = self.population[order[: self.config.elite]]
        n_children = self.config.pop_size - len(elites)
        children = np.empty((n_children, self.space.size))
        for k in range(n_children):
            a, b = self._tournament(), self._tournament()
            children[k] = self._crossover(self.population[a], self.population[b])
        return np.concatenate([elites, self._mutate(children)])

    def _tournament(self) -> int:
        """Index of the best of ``tournament_size`` individuals drawn without replacement."""
        entrants = self.rng.choice(len(self.population), size=self.config.tournament_size, replace=False)
        return int(entrants[np.argmax(self.scores[entrants])])

    @classmethod
    def longest_episode(cls, config, base: float) -> float:
        from gaitlab.api.config import build_config

        return base + 2.0 if build_config(cls.Config, config, "optimizer 'ga'").tmax_jitter else base

    def episode_duration(self, base: float) -> float:
        """t_max of this generation: ``base``, or ``base + U(-1, 2)`` s on odd generations (tmax_jitter)."""
        if self.config.tmax_jitter and self.generation % 2 == 1:
            self._comparable = False  # the best so far is kept on base-length episodes only
            return max(0.5, base + float(self.rng.uniform(-1.0, 2.0)))
        return base

    def stop(self) -> dict:
        limit = self.config.score_limit
        if limit is not None and self.best_score >= limit:
            return {"score_limit": True}
        return {}

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        self.population = params.copy()
        self.scores = scores.copy()

    # ---------------------------------------------------------------------------- operators
    def _crossover(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """One child (P,) of parents a, b (P,)."""
        if self.config.crossover == "uniform":
            return np.where(self.rng.random(a.shape) < 0.5, a, b)
        c = self.space.chromosome
        n_chrom = a.size // c
        cut = self.rng.integers(0, c + 1, size=n_chrom)  # genes [0, cut) from a, the rest from b
        from_a = np.arange(c)[None, :] < cut[:, None]
        return np.where(from_a.reshape(-1), a, b)

    def _mutate(self, children: np.ndarray, at_least_one: bool = False) -> np.ndarray:
        """Mutate each gene with probability ``mutation_rate``: (N, P) -> (N, P).

        ``redraw``: a new value from the gene's init range; ``gaussian``: plus N(0, (sigma width)^2),
        clipped to the bounds.
        """
        out = children.copy()
        width = self.space.high - self.space.low
        for row in out:
            mask = self.rng.random(row.size) < self.config.mutation_rate
            if at_least_one and not mask.any():
                mask[self.rng.integers(row.size)] = True
            idx = np.flatnonzero(mask)
            if not idx.size:
                continue
            if self.config.mutation == "gaussian":
                row[idx] = np.clip(row[idx] + self.rng.normal(0.0, self.config.mutation_sigma * width[idx]),
                                   self.space.low[idx], self.space.high[idx])
            else:
                row[idx] = self.space.sample_gene(self.rng, idx)
        return out
