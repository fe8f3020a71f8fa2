"""The study's genetic algorithm: truncation selection, crossover, mutation by redrawing genes.

Each generation evaluates the whole population (the kept parents too, so that scores stay
comparable when the episode length changes between generations). The defaults are the study's:
population 8, top half kept, uniform crossover, 5 % of genes redrawn from their init ranges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.core.errors import ConfigError
from gaitlab.core.optimizer import Optimizer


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
    """

    pop_size: int = 8
    keep: float = 0.5
    crossover: Literal["uniform", "single-point"] = "uniform"
    mutation_rate: float = 0.05
    init: Literal["tripod", "random"] = "tripod"

    def __post_init__(self):
        if self.pop_size < 4 or self.pop_size % 4:
            raise ConfigError(f"pop_size must be a positive multiple of 4, got {self.pop_size}")
        if not 0 < self.keep < 1:
            raise ConfigError(f"keep must be in (0, 1), got {self.keep}")
        if not 0 <= self.mutation_rate <= 1:
            raise ConfigError(f"mutation_rate must be in [0, 1], got {self.mutation_rate}")


class GeneticAlgorithm(Optimizer):
    """Truncation-selection GA over a ParamSpace (see the module docstring)."""

    name = "ga"
    Config = GAConfig
    state_attrs = ("population", "scores")

    def __init__(self, space, config=None, rng=None, initial=None):
        super().__init__(space, config, rng, initial)
        if self.config.init == "tripod" and self.initial is None:
            raise ConfigError("optimizer 'ga': init 'tripod' needs a preset gait of the controller")
        self.population: np.ndarray | None = None  # (N, P), last told
        self.scores: np.ndarray | None = None  # (N,)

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
        parents = self.population[order[: self.n_keep]]
        n_children = self.config.pop_size - len(parents)
        children = np.empty((n_children, self.space.size))
        for k in range(n_children):
            a, b = self.rng.choice(len(parents), size=2, replace=len(parents) < 2)
            children[k] = self._crossover(parents[a], parents[b])
        return np.concatenate([parents, self._mutate(children)])

    def _tell(self, params: np.ndarray, scores: np.ndarray) -> None:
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
        """Redraw each gene with probability ``mutation_rate`` from its init range: (N, P) -> (N, P)."""
        out = children.copy()
        for row in out:
            mask = self.rng.random(row.size) < self.config.mutation_rate
            if at_least_one and not mask.any():
                mask[self.rng.integers(row.size)] = True
            idx = np.flatnonzero(mask)
            if idx.size:
                row[idx] = self.space.sample_gene(self.rng, idx)
        return out
