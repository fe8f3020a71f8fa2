"""Evaluation of a population: params -> open-loop targets -> engine rollout -> fitness scores."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError, PluginError
from gaitlab.api.faults import bad_value, plugin_code
from gaitlab.api.interfaces import Backend, Controller, Fitness, is_closed_loop
from gaitlab.api.types import Rollout, concat_rollouts
from gaitlab.engine.budget import DEFAULT_MAX_MEMORY, BatchPlan, plan_batch
from gaitlab.engine.checks import check_rollout, check_scores
from gaitlab.engine.measuring import compute_measures
from gaitlab.engine.metrics import failure_flags, failure_reasons


@dataclass
class EvalResult:
    """Scores of a batch and what produced them.

    Attributes:
        scores: (B,) fitness.
        rollout: the batch's Rollout (None when the call asked for none: ``with_rollout=False``).
        failures: (B,) ``"flipped"``, ``"unstable"`` or None.
        measures: (B, M) behaviour measures, the Evaluator's measures concatenated in order ((B, 0) when
            none were asked for; NaN rows for diverged episodes).
        variant_scores: a multi-variant evaluation's (B,) scores per variant key (several engines,
            randomised physics: :class:`gaitlab.engine.multi.MultiEvaluator`); None for one episode kind.
    """

    scores: np.ndarray
    rollout: Rollout | None
    failures: list
    measures: np.ndarray | None = None
    variant_scores: dict | None = None

    def __post_init__(self):
        if self.measures is None:
            self.measures = np.zeros((len(self.scores), 0))

    def info(self, duration: float) -> dict:
        """What an optimizer's ``tell`` gets besides scores and measures: per-episode flags (B,) and the
        episode length [s]."""
        failures = list(self.failures)
        return {"failures": failures, "duration": float(duration), **failure_flags(failures)}


#: Longest episode in control steps (10^4 s at 10 ms), so that a typo cannot ask for terabytes.
MAX_CONTROL_STEPS = 1_000_000


def control_times(duration: float, control_dt: float) -> np.ndarray:
    """(T,) start times k control_dt of the T = round(duration / control_dt) control steps [s]."""
    if duration <= 0:
        raise ConfigError(f"episode duration must be > 0 s, got {duration}")
    steps = duration / control_dt
    if not steps <= MAX_CONTROL_STEPS:  # also inf / NaN
        raise ConfigError(f"episode duration {duration} s is more than {MAX_CONTROL_STEPS} control steps of "
                          f"{control_dt} s")
    n = int(round(steps))
    if n < 1:
        raise ConfigError(f"episode duration {duration} s is shorter than one control step ({control_dt} s)")
    return control_dt * np.arange(n)


class Evaluator:
    """Scores parameter vectors of one controller on one built model.

    Args:
        backend: an engine backend; model: ``backend.build(robot)``.
        controller: the gait law; fitness: the score function.
        duration: default episode length t_max [s]; control_dt: control period [s].
        defects: optional :class:`gaitlab.engine.damage.DefectSet` whose run-time part edits the targets
            and whose ``fault`` (if any) switches the robot mid-episode. ``model`` must have been built
            from ``defects.robot``.
        measures: optional list of :class:`gaitlab.api.measures.Measure` computed from every batch's Rollout
            (``EvalResult.measures``).
        executor: optional :class:`gaitlab.engine.executors.Executor`. A remote one (``processes``,
            ``dask``, bound to the recipe of these same components) gets each batch cut into contiguous
            chunks, evaluates them in its workers and returns the rows in order (bit-identical scores);
            otherwise episodes run here on ``backend``.
        early_stop: stop episodes once their body is upside down (the backend must declare
            ``capabilities.early_stop`` and the fitness :attr:`~gaitlab.api.interfaces.Fitness.flip_decides`,
            so no score changes). Flipped episodes then have NaN measures (a stopped episode's tail is not
            played; MAP-Elites skips flipped episodes anyway), and one that flips and would have diverged
            later is reported ``flipped``, not ``unstable`` (the same score).
        max_memory: memory budget of a batch [bytes]; a larger batch is evaluated in chunks of episodes
            (:mod:`gaitlab.engine.budget`), and an episode that alone exceeds it is refused (BudgetError).
    """

    def __init__(self, backend: Backend, model, controller: Controller, fitness: Fitness,
                 duration: float = 10.0, control_dt: float = 0.01, defects=None, executor=None, measures=None,
                 early_stop: bool = False, max_memory: float = DEFAULT_MAX_MEMORY):
        self.executor = executor
        self.max_memory = float(max_memory)
        #: Called as ``progress(done, total)`` after each chunk of a batch evaluated in several chunks.
        self.progress: Callable[[int, int], None] | None = None
        self.measures = list(measures or [])
        self.backend = backend
        self.model = model
        self.controller = controller
        self.fitness = fitness
        self.duration = float(duration)
        self.control_dt = float(control_dt)
        self.defects = defects
        self.fault = defects.fault() if defects else None
        self.pushes = defects.pushes() if defects else ()
        if self.pushes and not type(backend).capabilities.pushes:
            raise ConfigError(f"backend {backend.name!r} cannot play pushes (defect 'push'): its capabilities "
                              "do not declare them")
        late = [p for p in self.pushes if p.time >= self.duration]
        if late:
            raise ConfigError(f"a push at t = {late[0].time:g} s starts after the {self.duration:g} s episode ends")
        self.early_stop = bool(early_stop)
        if self.early_stop:
            if not type(backend).capabilities.early_stop:
                raise ConfigError(f"backend {backend.name!r} cannot stop episodes early: its capabilities do not "
                                  "declare early_stop")
            with plugin_code(fitness):
                decided = fitness.flip_decides
            if not decided:
                raise ConfigError(f"fitness {fitness.name!r} does not declare that a flip decides its score "
                                  "(flip_decides), so early stop could change scores")
        #: The controller acts on observations (:mod:`gaitlab.engine.closedloop`): episodes run on the step interface.
        self.closed_loop = is_closed_loop(controller)
        if self.closed_loop:
            from gaitlab.engine.closedloop import check_closed_loop

            check_closed_loop(backend, defects, self.pushes)
        backend.substeps(control_dt)  # validates the control period against the timestep
        control_times(self.duration, self.control_dt)  # and the episode length, before a run starts
        self.plan(1)  # and that one episode fits the memory budget

    def targets(self, params: np.ndarray, duration: float | None = None) -> np.ndarray:
        """(B, T, J) joint targets for (B, P) params, checked at the controller boundary (a closed-loop
        controller's: those it sent in its episodes, played for the purpose)."""
        if self.closed_loop:
            played: list = []
            self._closed_loop_rollout(params, duration, played)
            return played[0]
        t = control_times(self.duration if duration is None else duration, self.control_dt)
        with plugin_code(self.controller):
            targets = self.controller.trajectory(params, t)
        if not isinstance(targets, np.ndarray):
            raise bad_value(self.controller, f"{type(targets).__name__} from trajectory, expected an ndarray")
        expected = (params.shape[0], t.size, self.controller.robot.n_joints)
        if targets.shape != expected:
            raise bad_value(self.controller, f"shape {targets.shape} from trajectory, expected {expected}")
        if not np.all(np.isfinite(targets)):
            raise bad_value(self.controller, "non-finite joint targets from trajectory")
        if self.defects:
            targets = np.asarray(self.defects.modify_targets(targets, t), dtype=float)
            if targets.shape != expected or not np.all(np.isfinite(targets)):
                raise PluginError(f"defects {self.defects.describe()} returned joint targets of shape "
                                  f"{targets.shape} (expected {expected}) or non-finite ones")
        return targets

    def plan(self, batch: int, duration: float | None = None, keep_rollout: bool = False) -> BatchPlan:
        """How a batch of ``batch`` episodes of ``duration`` [s] fits :attr:`max_memory` (chunks of episodes);
        BudgetError when not even one episode does. See :mod:`gaitlab.engine.budget`."""
        duration = self.duration if duration is None else duration
        steps = control_times(duration, self.control_dt).size
        robot = self.controller.robot
        backend_cls = type(self.backend)
        with plugin_code(self.backend):
            cost = backend_cls.rollout_cost(self.backend.config, robot, steps, self.backend.substeps(self.control_dt))
        remote = self.executor is not None and self.executor.remote
        return plan_batch(batch, self.controller.space.size, steps, robot.n_joints, robot.n_legs, cost,
                          max_memory=self.max_memory, lanes=self.executor.n_workers if remote else 1,
                          keep_rollout=keep_rollout, duration=duration,
                          timestep=self.backend.timestep if backend_cls.capabilities.timestep else None)

    def close(self) -> None:
        """Nothing to release: the backend and the executor are closed by whoever built them."""

    def __call__(self, params: np.ndarray, duration: float | None = None, *, with_rollout: bool = True) -> EvalResult:
        """Scores of (B, P) ``params``, in chunks of episodes when the batch does not fit :attr:`max_memory`
        at once (:meth:`plan`; the scores are the same). ``with_rollout=False``: the result holds no Rollout
        (a chunk's Rollouts are dropped once scored, and remote executors do not send them back)."""
        params = np.atleast_2d(np.asarray(params, dtype=float))
        plan = self.plan(params.shape[0], duration, keep_rollout=with_rollout)
        if plan.n_chunks == 1:
            return self._evaluate(params, duration, with_rollout)
        parts = []
        for s in plan.slices():
            parts.append(self._evaluate(params[s], duration, with_rollout))
            if self.progress is not None:
                self.progress(s.stop, plan.batch)
        return EvalResult(scores=np.concatenate([p.scores for p in parts]),
                          rollout=concat_rollouts([p.rollout for p in parts]) if with_rollout else None,
                          failures=[f for p in parts for f in p.failures],
                          measures=np.concatenate([p.measures for p in parts], axis=0))

    def _evaluate(self, params: np.ndarray, duration: float | None, with_rollout: bool) -> EvalResult:
        """One chunk: in the remote executor's workers, or here on the backend."""
        if self.executor is not None and self.executor.remote:
            return self.executor.evaluate(params, duration, with_rollout)
        if self.closed_loop:
            return self._score(self._closed_loop_rollout(params, duration), with_rollout)
        targets = self.targets(params, duration)
        extra = {}
        if self.pushes:
            extra["pushes"] = self.pushes
        if self.early_stop:
            extra["early_stop"] = True
        with plugin_code(self.backend):
            rollout = self.backend.rollout(self.model, targets, self.control_dt, fault=self.fault, **extra)
        # plugin boundary: shapes checked, diverged episodes flagged unstable for every engine
        rollout = check_rollout(rollout, self.backend, *targets.shape, self.controller.robot.n_legs)
        return self._score(rollout, with_rollout)

    def _closed_loop_rollout(self, params: np.ndarray, duration: float | None, played: list | None = None) -> Rollout:
        """The Rollout of a closed-loop controller's episodes, played on the step interface."""
        from gaitlab.engine.closedloop import closed_loop_rollout

        t = control_times(self.duration if duration is None else duration, self.control_dt)
        rollout = closed_loop_rollout(self.backend, self.model, self.controller, params, t, self.control_dt,
                                      defects=self.defects, fault=self.fault, early_stop=self.early_stop,
                                      played=played)
        robot = self.controller.robot
        return check_rollout(rollout, self.backend, params.shape[0], t.size, robot.n_joints, robot.n_legs)

    def _score(self, rollout: Rollout, with_rollout: bool) -> EvalResult:
        """Fitness, measures and failure flags of a checked Rollout."""
        with plugin_code(self.fitness):
            raw = self.fitness(rollout)
        scores = check_scores(raw, self.fitness, rollout)
        measures = compute_measures(self.measures, rollout)
        if self.early_stop:  # a stopped episode's tail was not played: no behaviour to measure
            measures[np.asarray(rollout.flipped, dtype=bool)] = np.nan
        return EvalResult(scores=scores, rollout=rollout if with_rollout else None, failures=failure_reasons(rollout),
                          measures=measures)

    @property
    def measure_columns(self) -> dict[str, tuple[int, int]]:
        """Measure name -> [start, stop) columns of ``EvalResult.measures``."""
        out, i = {}, 0
        for m in self.measures:
            out[m.name] = (i, i + m.size)
            i += m.size
        return out

    @property
    def measure_labels(self) -> tuple[str, ...]:
        """(M,) labels of the columns of ``EvalResult.measures``."""
        return tuple(label for m in self.measures for label in m.labels)
