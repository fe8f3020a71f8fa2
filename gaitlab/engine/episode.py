"""One description of an episode and the one function that builds its evaluator.

An :class:`EpisodeSpec` says everything that fixes how a gait is scored: the robot, the damage, the
controller, the backend and its options, the fitness, the behaviour measures, the episode length and the
control period. It is plain data (names, numbers, JSON-able options), so it is picklable, hashable by
digest and can be written down. :func:`build_episode` turns it into live components and an
:class:`~gaitlab.engine.evaluate.Evaluator`; runs (``gaitlab.runs.build.build_components``), the
executors' workers, ``gaitlab eval``, ``gaitlab plot gait`` and the adaptation benchmark all build their
evaluator here, so every path applies the same defects, checks and failure flags.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any

from gaitlab.api.errors import PluginError
from gaitlab.engine.budget import DEFAULT_MAX_MEMORY


@dataclass(frozen=True)
class EpisodeSpec:
    """What an episode is.

    Attributes:
        robot: a registered robot's name (the intact robot; ``defects`` damage it).
        defects: defect specs ``{"name": ..., **options}`` in order (a scenario's, then extra ones).
        controller, controller_config: the gait law and its options.
        backend, backend_config: the engine and its options (timestep, threads, ...).
        fitness, fitness_config: the score of an episode.
        measures: behaviour measure specs computed with every score.
        duration: default episode length t_max [s]; control_dt: control period [s].
        early_stop: stop episodes once the robot flipped (see :class:`~gaitlab.engine.evaluate.Evaluator`).
        max_memory: memory budget of a batch [bytes] (:mod:`gaitlab.engine.budget`): larger batches are
            evaluated in chunks; it does not change a score.
    """

    robot: str = "hexapod"
    defects: tuple = ()
    controller: str = "sincos"
    controller_config: dict = field(default_factory=dict)
    backend: str = "mujoco"
    backend_config: dict = field(default_factory=dict)
    fitness: str = "distance"
    fitness_config: dict = field(default_factory=dict)
    measures: tuple = ()
    duration: float = 10.0
    control_dt: float = 0.01
    early_stop: bool = False
    max_memory: float = DEFAULT_MAX_MEMORY

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def key(self) -> str:
        """A digest of the spec (workers cache their simulator under it)."""
        return hashlib.sha1(json.dumps(self.to_dict(), sort_keys=True, default=str).encode()).hexdigest()


@dataclass
class Episode:
    """The live pieces built from an EpisodeSpec; ``robot`` is the damaged robot as built."""

    spec: EpisodeSpec
    intact: Any
    robot: Any
    defects: Any
    controller: Any
    fitness: Any
    measures: list
    backend: Any
    model: Any
    evaluator: Any
    owns_backend: bool = True

    def close(self) -> None:
        if self.owns_backend:
            self.backend.close()


def make_backend(registry, name: str, config: dict | None = None):
    """A started backend ``name`` with ``config``; PluginError naming it if its engine cannot start."""
    from gaitlab.api.faults import plugin_code

    cls = registry.get("backend", name)
    with plugin_code(cls, "backend"):
        try:
            return cls(config)
        except ImportError as exc:
            raise PluginError(f"backend {name!r} cannot start: {exc}") from exc


def build_episode(spec: EpisodeSpec, registry=None, *, backend=None, executor=None, intact=None) -> Episode:
    """Build the robot, damage, controller, fitness, measures, backend, model and Evaluator of ``spec``.

    Args:
        spec: the episode.
        registry: the plugin registry (default: a fresh one).
        backend: an open backend to reuse (it stays open on ``Episode.close``); default: a new one.
        executor: an executor for the Evaluator (a remote one must already be bound to this spec).
        intact: the robot ``spec.robot`` names, already built (a run builds it once for all its episodes);
            default: built here. Defects damage a copy of it.
    """
    from gaitlab.api.faults import plugin_code
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.engine.measuring import build_measures
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.robots import build_robot

    registry = registry if registry is not None else get_registry()
    intact = build_robot(spec.robot, registry) if intact is None else intact
    defects = build_defects(list(spec.defects), intact, registry)
    robot = defects.robot
    controller_cls = registry.get("controller", spec.controller)
    with plugin_code(controller_cls, "controller"):  # a plugin's exception is reported as its fault
        controller = controller_cls(robot, spec.controller_config)
    fitness_cls = registry.get("fitness", spec.fitness)
    with plugin_code(fitness_cls, "fitness"):
        fitness = fitness_cls(spec.fitness_config)
    measures = build_measures(registry, spec.measures, robot)
    owns = backend is None
    backend = make_backend(registry, spec.backend, spec.backend_config) if owns else backend
    try:
        with plugin_code(backend):
            model = backend.build(robot)
        evaluator = Evaluator(backend, model, controller, fitness, spec.duration, spec.control_dt, defects=defects,
                              executor=executor, measures=measures, early_stop=spec.early_stop,
                              max_memory=spec.max_memory)
    except BaseException:
        if owns:
            backend.close()
        raise
    return Episode(spec, intact, robot, defects, controller, fitness, measures, backend, model, evaluator, owns)
