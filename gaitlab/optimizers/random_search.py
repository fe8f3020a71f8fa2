"""Random search: every generation draws ``pop_size`` fresh vectors from the space's init ranges.

The baseline every other optimizer should beat. Candidates come from
:meth:`gaitlab.api.types.ParamSpace.sample` (uniform over ``init_low..init_high``, discrete
``choices`` where the space has them), so the search never looks outside the init ranges and
ignores every score it is told; the base class still keeps the best-so-far and counts
generations and evaluations (``pop_size`` evaluations per generation, like ``ga``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer


@dataclass(frozen=True)
class RandomSearchConfig:
    """Options of the ``random`` optimizer.

    Attributes:
        pop_size: B, vectors drawn (and evaluated) per generation.
    """

    pop_size: int = 8

    def __post_init__(self):
        if self.pop_size < 1:
            raise ConfigError(f"pop_size must be at least 1, got {self.pop_size}")


class RandomSearch(Optimizer):
    """Uniform sampling of the init ranges, ``pop_size`` vectors per generation (see the module docstring).

    ``initial`` (a preset gait) is accepted for interface compatibility and not used.
    """

    name = "random"
    Config = RandomSearchConfig
    state_attrs = ()  # stateless apart from the RNG and the best-so-far the base class saves

    def _ask(self) -> np.ndarray:
        """(pop_size, P) vectors drawn from the init ranges."""
        return self.space.sample(self.rng, self.config.pop_size)

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        """Scores do not steer random search; the base class already recorded the best."""
