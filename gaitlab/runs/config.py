"""RunConfig: everything that fixes a run, validated when it is made (plain data, saved as config.json)."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.errors import ConfigError, short_repr
from gaitlab.engine.budget import DEFAULT_MAX_BATCH_TIME, DEFAULT_MAX_MEMORY
from gaitlab.runs.store import RunStore

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


#: Most generations a run may ask for (a typo such as 10**40 would otherwise run for ever).
MAX_GENERATIONS = 10_000_000
#: Most worker processes or threads a run may ask for.
MAX_WORKERS = 4096


def _check_finite(value: Any, where: str) -> None:
    """ConfigError if a number anywhere in an option value is NaN or infinite (it would mean nothing)."""
    if isinstance(value, float) and not np.isfinite(value):
        raise ConfigError(f"{where}: {value} is not a finite number")
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for v in value:
            _check_finite(v, where)


@dataclass(frozen=True)
class RunConfig:
    """Everything that fixes a run (with the seed, the same config gives the same scores).

    Attributes:
        backend, controller, optimizer, fitness: registered component names; ``backend`` may list several
            engines (``"mujoco,pybullet"``): every gait is then scored on each (:mod:`gaitlab.engine.multi`).
        *_config: their options.
        robot: a registered robot's name (``gaitlab plugins``).
        scenario: a named damage scenario (see ``gaitlab scenarios``); ``defects`` are added to it.
        defects: defect specs ``{"name": ..., **options}`` (or ``"NAME:k=v,..."`` strings).
        generations: optimizer generations.
        seed: master seed.
        duration: episode length t_max [s]; control_dt: control period [s].
        name: a label for the run folder.
        executor: where episodes run: ``serial``, ``threads``, ``processes``, ``dask`` (see
            :mod:`gaitlab.engine.executors`); ``auto`` picks the backend's default (MuJoCo: threads,
            PyBullet: processes) and the run folder records the one used.
        workers: threads or processes of the executor; 0 uses every core.
        executor_config: the executor's options (dask: ``address``).
        measures: behaviour measures computed for every evaluation (specs ``"NAME"`` or
            ``"NAME:k=v"``), added to those the optimizer needs; kept in ``evaluations.jsonl``.
        fidelity: the backend's fidelity profile the search runs at (:mod:`gaitlab.engine.fidelity`):
            ``reference`` (its defaults) or ``fast``; ``backend_config`` goes on top of the profile. A run
            at another fidelity than ``reference`` re-scores its top gaits at ``reference`` when it ends
            (``status.json``, and a ``<backend>`` score next to ``<backend>@<fidelity>`` in the gait files).
        early_stop: stop episodes once the robot flipped (scores unchanged; flipped episodes then have no
            measures, see :class:`~gaitlab.engine.evaluate.Evaluator`).
        score_cache: play a gait the run has already scored for the same episode length only once and
            give the optimizer the recorded result again (:mod:`gaitlab.engine.score_cache`; results are
            identical, only physics time goes); False plays every row of every batch.
        max_memory: memory budget of one generation's batch [bytes] (``--max-memory 4GB``): a larger
            population is evaluated in chunks of episodes; an episode or a population that cannot fit is
            refused before anything is built (:mod:`gaitlab.engine.budget`). It never changes a score.
        max_batch_time: time budget of one generation's batch [s] (``--max-batch-time 1h``), estimated from
            the backend's nominal speed; a longer batch is refused before anything is built.
        aggregate: how a gait's scores on several variants combine into the one the optimizer sees
            (``min``, ``mean``, ``max``, ``quantile:Q``); used with several engines or ``randomize``.
        randomize: named physics ranges (``{"friction": [0.6, 1.4], "latency": [0, 0.02], ...}``; see
            :data:`gaitlab.engine.multi.RANDOMIZABLE`): every gait is scored on ``draws`` physics draws
            from them, the same draws on every engine, fixed by the seed.
        draws: physics draws K per engine (with ``randomize``).
    """

    backend: str = "mujoco"
    backend_config: dict = field(default_factory=dict)
    controller: str = "sincos"
    controller_config: dict = field(default_factory=dict)
    optimizer: str = "ga"
    optimizer_config: dict = field(default_factory=dict)
    fitness: str = "distance"
    fitness_config: dict = field(default_factory=dict)
    robot: str = "hexapod"
    scenario: str = "intact"
    defects: tuple[Any, ...] = ()
    generations: int = 30
    seed: int = 0
    duration: float = 10.0
    control_dt: float = 0.01
    name: str = ""
    executor: str = "auto"
    workers: int = 0
    executor_config: dict = field(default_factory=dict)
    measures: tuple[Any, ...] = ()
    fidelity: str = "reference"
    early_stop: bool = False
    score_cache: bool = True
    max_memory: float = DEFAULT_MAX_MEMORY
    max_batch_time: float = DEFAULT_MAX_BATCH_TIME
    aggregate: str = "min"
    randomize: dict = field(default_factory=dict)
    draws: int = 1

    def __post_init__(self):
        from gaitlab.engine.multi import MAX_DRAWS, check_randomize, parse_aggregate, parse_backends

        parse_backends(self.backend)
        parse_aggregate(self.aggregate)
        check_randomize(self.randomize)
        if isinstance(self.draws, bool) or not isinstance(self.draws, int) or not 1 <= self.draws <= MAX_DRAWS:
            raise ConfigError(f"draws must be an integer in [1, {MAX_DRAWS}], got {self.draws!r}")
        if self.draws > 1 and not self.randomize:
            raise ConfigError(f"draws={self.draws} needs randomize ranges to draw physics from")
        if not 1 <= self.generations <= MAX_GENERATIONS:
            raise ConfigError(f"generations must be in [1, {MAX_GENERATIONS}], got {self.generations}")
        if not (self.max_memory > 0 and np.isfinite(self.max_memory)):
            raise ConfigError(f"max_memory must be a positive number of bytes, got {self.max_memory}")
        if not (self.max_batch_time > 0 and np.isfinite(self.max_batch_time)):
            raise ConfigError(f"max_batch_time must be a positive number of seconds, got {self.max_batch_time}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if not (self.duration > 0 and np.isfinite(self.duration)):
            raise ConfigError(f"duration must be a finite number > 0 s, got {self.duration}")
        if not (self.control_dt > 0 and np.isfinite(self.control_dt)):
            raise ConfigError(f"control_dt must be a finite number > 0 s, got {self.control_dt}")
        if not 0 <= self.workers <= MAX_WORKERS:
            raise ConfigError(f"workers must be in [0, {MAX_WORKERS}] (0: every core), got {self.workers}")
        for name in ("backend_config", "controller_config", "optimizer_config", "fitness_config", "executor_config"):
            _check_finite(getattr(self, name), name)
        for d in self.defects:  # the specs themselves are checked against the robot when the run is built
            if isinstance(d, str):
                from gaitlab.engine.damage import parse_defect

                parse_defect(d)
            elif not (isinstance(d, dict) and isinstance(d.get("name"), str)):
                raise ConfigError(f"defects: expected 'NAME:k=v,...' strings or objects with a 'name', "
                                  f"got {short_repr(d)}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> RunConfig:
        if not isinstance(data, dict):  # build_config would read None as "all defaults"
            raise ConfigError(f"run config: expected an object of fields, got {type(data).__name__}")
        return build_config(cls, data, "run config")

    @property
    def label(self) -> str:
        damage = "" if self.scenario == "intact" and not self.defects else f"-{self.scenario}"
        if self.defects:
            damage += "+" + "+".join(d["name"] if isinstance(d, dict) else str(d).split(":")[0] for d in self.defects)
        engines = self.backend.replace(",", "+") + ("-randomized" if self.randomize else "")
        return self.name or f"{engines}-{self.optimizer}-{self.controller}{damage}-s{self.seed}"

    def defect_specs(self) -> list:
        """The scenario's defects followed by the extra ones."""
        from gaitlab.engine.scenarios import get_scenario

        return [dict(d) for d in get_scenario(self.scenario).defects] + list(self.defects)


@dataclass
class RunContext:
    """Handed to lifecycle hooks and progress callbacks."""

    path: Path
    config: RunConfig
    store: RunStore


@dataclass
class RunResult:
    path: Path
    best_score: float
    best_params: np.ndarray | None
    generations: int
    evaluations: int
    stop_reason: str
    already_complete: bool = False  # resume_run found a finished run and ran nothing
    reference_score: float | None = None  # a run at another fidelity: its best gait re-scored at reference


ProgressFn = Callable[[dict[str, Any]], None]
#: ``batch_progress(generation, done, total)``: episodes done of a batch evaluated in several chunks.
BatchProgressFn = Callable[[int, int, int], None]
