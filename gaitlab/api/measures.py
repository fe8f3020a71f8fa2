"""Behaviour measures: the contract (see :mod:`gaitlab.measures` for the built-ins).

A measure is a plugin kind (``gaitlab_register_measures``) like a fitness. Each measure declares its
size M (which may depend on the robot, e.g. one value per leg) and the range of every value, so that a
quality-diversity archive can be laid over it.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from gaitlab.api.interfaces import Component
from gaitlab.api.types import Rollout


class Measure(Component, abc.ABC):
    """A behaviour measure of a robot's episodes.

    Args:
        robot: the robot description (``n_legs``, ``leg_names`` ... as the built robot has them).
        config: mapping or ``Config`` instance.
    """

    kind = "measure"

    def __init__(self, robot, config: Any = None):
        self._init_config(config)
        self.robot = robot

    @property
    @abc.abstractmethod
    def labels(self) -> tuple[str, ...]:
        """(M,) names of the values, e.g. ``("duty.FR", ...)``."""

    @property
    def size(self) -> int:
        """M, the number of values per episode."""
        return len(self.labels)

    @property
    @abc.abstractmethod
    def bounds(self) -> np.ndarray:
        """(M, 2) lower and upper bound of each value (an archive's ranges)."""

    @abc.abstractmethod
    def __call__(self, rollout: Rollout) -> np.ndarray:
        """(B, M) values of the B episodes of ``rollout``."""
