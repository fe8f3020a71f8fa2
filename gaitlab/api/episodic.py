"""The episodic-learner interface: optimizers that drive their own closed-loop episodes.

An ask/tell :class:`gaitlab.api.optimizer.Optimizer` proposes parameter vectors and the runner scores
them open loop. An :class:`EpisodicLearner` instead learns on the backend's step interface (a
Gymnasium-style environment it builds itself with :meth:`make_env`), and after each generation the
runner scores its current greedy gait (:meth:`gait`, a parameter vector of its controller) with the
same open-loop evaluation as any run, and reports the score with :meth:`record`.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.interfaces import Component


class EpisodicLearner(Component, abc.ABC):
    """Learns a gait from its own episodes on the step interface.

    Args:
        space: the controller's ParamSpace; config: mapping or Config; rng: its generator;
        controller: the controller whose parameter vectors :meth:`gait` returns.
    """

    kind = "optimizer"
    #: The controller this learner's gaits belong to ("" for any).
    controller_name: ClassVar[str] = ""
    #: Learners do not search a behaviour-performance map (see :attr:`gaitlab.api.optimizer.Optimizer.searches_map`).
    searches_map: ClassVar[bool] = False

    @classmethod
    def training_damages(cls, config: Any) -> tuple[tuple[dict, ...], ...]:
        """The damages this learner's prior was made under (see :meth:`gaitlab.api.optimizer.Optimizer.training_damages`).
        Default: none."""
        return ()

    def leave_out(self, damage: tuple[dict, ...]) -> None:
        """The run's damage, which this learner's prior must not be informed by (see
        :meth:`gaitlab.api.optimizer.Optimizer.leave_out`). Default: nothing."""

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None, controller=None):
        self._init_config(config)
        self.space = space
        self.controller = controller
        self.rng = rng if rng is not None else np.random.default_rng()
        self.generation = 0
        self.evaluations = 0
        self.best_params: np.ndarray | None = None
        self.best_score = -np.inf
        #: (E,) returns of the learning episodes of the last generation.
        self.last_returns = np.zeros(0)

    @classmethod
    def required_measures(cls, config: Any = None) -> tuple[str, ...]:
        return ()

    @classmethod
    def batch_size(cls, config: Any, n_params: int) -> int:
        """One open-loop evaluation (the greedy gait) per generation."""
        return 1

    @classmethod
    def longest_episode(cls, config: Any, base: float) -> float:
        return base

    @abc.abstractmethod
    def make_env(self, session, controller, control_dt: float, n_substeps: int, duration: float, defects=None):
        """The environment :meth:`learn` trains in, on a backend step ``session`` of the run's model."""

    @abc.abstractmethod
    def learn(self, env) -> np.ndarray:
        """Train one generation of episodes in ``env``; returns their (E,) returns. Counts evaluations."""

    @abc.abstractmethod
    def gait(self) -> np.ndarray:
        """(P,) the current greedy gait as a parameter vector of the controller."""

    def record(self, params: np.ndarray, score: float) -> None:
        """Note the open-loop score [fitness units] of the greedy gait ``params`` (P,); counts a generation."""
        if score > self.best_score:
            self.best_score = float(score)
            self.best_params = np.asarray(params, dtype=float).copy()
        self.generation += 1

    @property
    def best(self) -> tuple[np.ndarray | None, float]:
        return self.best_params, self.best_score

    def stop(self) -> dict:
        return {}

    def episode_duration(self, base: float) -> float:
        return base

    def artifacts(self) -> dict[str, dict]:
        return {}

    def generation_metrics(self) -> dict:
        return {}

    @abc.abstractmethod
    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""
