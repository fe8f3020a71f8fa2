"""Evaluation of a population: params -> open-loop targets -> engine rollout -> fitness scores."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.core.errors import ConfigError, PluginError
from gaitlab.core.fitness import failure_reasons
from gaitlab.core.interfaces import Backend, Controller, Fitness
from gaitlab.core.types import Rollout


@dataclass
class EvalResult:
    """Scores of a batch and what produced them.

    Attributes:
        scores: (B,) fitness.
        rollout: the batch's Rollout.
        failures: (B,) ``"flipped"``, ``"unstable"`` or None.
    """

    scores: np.ndarray
    rollout: Rollout
    failures: list


def control_times(duration: float, control_dt: float) -> np.ndarray:
    """(T,) start times k control_dt of the T = round(duration / control_dt) control steps [s]."""
    if duration <= 0:
        raise ConfigError(f"episode duration must be > 0 s, got {duration}")
    n = int(round(duration / control_dt))
    if n < 1:
        raise ConfigError(f"episode duration {duration} s is shorter than one control step ({control_dt} s)")
    return control_dt * np.arange(n)


class Evaluator:
    """Scores parameter vectors of one controller on one built model.

    Args:
        backend: an engine backend; model: ``backend.build(robot)``.
        controller: the gait law; fitness: the score function.
        duration: default episode length t_max [s]; control_dt: control period [s].
        defects: optional :class:`gaitlab.core.defects.DefectSet` whose run-time part edits the targets
            and whose ``fault`` (if any) switches the robot mid-episode. ``model`` must have been built
            from ``defects.robot``.
    """

    def __init__(self, backend: Backend, model, controller: Controller, fitness: Fitness,
                 duration: float = 10.0, control_dt: float = 0.01, defects=None):
        self.backend = backend
        self.model = model
        self.controller = controller
        self.fitness = fitness
        self.duration = float(duration)
        self.control_dt = float(control_dt)
        self.defects = defects
        self.fault = defects.fault() if defects else None
        backend.substeps(control_dt)  # validates the control period against the timestep

    def targets(self, params: np.ndarray, duration: float | None = None) -> np.ndarray:
        """(B, T, J) joint targets for (B, P) params, checked at the controller boundary."""
        t = control_times(self.duration if duration is None else duration, self.control_dt)
        targets = self.controller.trajectory(params, t)
        expected = (params.shape[0], t.size, self.controller.robot.n_joints)
        if targets.shape != expected:
            raise PluginError(f"controller {self.controller.name!r} returned shape {targets.shape}, expected {expected}")
        if self.defects:
            targets = self.defects.modify_targets(targets, t)
        if not np.all(np.isfinite(targets)):
            raise PluginError(f"controller {self.controller.name!r} returned non-finite joint targets")
        return targets

    def __call__(self, params: np.ndarray, duration: float | None = None) -> EvalResult:
        params = np.atleast_2d(np.asarray(params, dtype=float))
        rollout = self.backend.rollout(self.model, self.targets(params, duration), self.control_dt, fault=self.fault)
        scores = np.asarray(self.fitness(rollout), dtype=float)
        if scores.shape != (params.shape[0],):
            raise PluginError(f"fitness {self.fitness.name!r} returned shape {scores.shape}, expected ({params.shape[0]},)")
        return EvalResult(scores=scores, rollout=rollout, failures=failure_reasons(rollout))
