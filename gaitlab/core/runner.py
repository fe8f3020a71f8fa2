"""A run: an optimizer improving a gait on one backend, generation by generation, into a run folder."""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.core.budget import DEFAULT_MAX_BATCH_TIME, DEFAULT_MAX_MEMORY, BatchPlan, plan_batch
from gaitlab.core.config import build_config
from gaitlab.core.episode import EpisodeSpec, build_episode, make_backend  # noqa: F401  (make_backend re-exported)
from gaitlab.core.episodic import EpisodicLearner
from gaitlab.core.errors import ConfigError, short_repr
from gaitlab.core.evaluate import Evaluator
from gaitlab.core.executors import WorkerError, make_executor
from gaitlab.core.faults import PluginFault, bad_value, plugin_code
from gaitlab.core.fidelity import score_key
from gaitlab.core.gait import Gait
from gaitlab.core.multi import search_key
from gaitlab.core.plugins import call_lifecycle, get_plugin_manager
from gaitlab.core.runstore import RunStore
from gaitlab.core.score_cache import ScoreCache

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
            engines (``"mujoco,pybullet"``): every gait is then scored on each (:mod:`gaitlab.core.multi`).
        *_config: their options.
        robot: a registered robot's name (``gaitlab plugins``).
        scenario: a named damage scenario (see ``gaitlab scenarios``); ``defects`` are added to it.
        defects: defect specs ``{"name": ..., **options}`` (or ``"NAME:k=v,..."`` strings).
        generations: optimizer generations.
        seed: master seed.
        duration: episode length t_max [s]; control_dt: control period [s].
        name: a label for the run folder.
        executor: where episodes run: ``serial``, ``threads``, ``processes``, ``dask`` (see
            :mod:`gaitlab.core.executors`); ``auto`` picks the backend's default (MuJoCo: threads,
            PyBullet: processes) and the run folder records the one used.
        workers: threads or processes of the executor; 0 uses every core.
        executor_config: the executor's options (dask: ``address``).
        measures: behaviour measures computed for every evaluation (specs ``"NAME"`` or
            ``"NAME:k=v"``), added to those the optimizer needs; kept in ``evaluations.jsonl``.
        fidelity: the backend's fidelity profile the search runs at (:mod:`gaitlab.core.fidelity`):
            ``reference`` (its defaults) or ``fast``; ``backend_config`` goes on top of the profile. A run
            at another fidelity than ``reference`` re-scores its top gaits at ``reference`` when it ends
            (``status.json``, and a ``<backend>`` score next to ``<backend>@<fidelity>`` in the gait files).
        early_stop: stop episodes once the robot flipped (scores unchanged; flipped episodes then have no
            measures, see :class:`~gaitlab.core.evaluate.Evaluator`).
        score_cache: play a gait the run has already scored for the same episode length only once and
            give the optimizer the recorded result again (:mod:`gaitlab.core.score_cache`; results are
            identical, only physics time goes); False plays every row of every batch.
        max_memory: memory budget of one generation's batch [bytes] (``--max-memory 4GB``): a larger
            population is evaluated in chunks of episodes; an episode or a population that cannot fit is
            refused before anything is built (:mod:`gaitlab.core.budget`). It never changes a score.
        max_batch_time: time budget of one generation's batch [s] (``--max-batch-time 1h``), estimated from
            the backend's nominal speed; a longer batch is refused before anything is built.
        aggregate: how a gait's scores on several variants combine into the one the optimizer sees
            (``min``, ``mean``, ``max``, ``quantile:Q``); used with several engines or ``randomize``.
        randomize: named physics ranges (``{"friction": [0.6, 1.4], "latency": [0, 0.02], ...}``; see
            :data:`gaitlab.core.multi.RANDOMIZABLE`): every gait is scored on ``draws`` physics draws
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
        from gaitlab.core.multi import MAX_DRAWS, check_randomize, parse_aggregate, parse_backends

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
        if not self.duration > 0:
            raise ConfigError(f"duration must be > 0 s, got {self.duration}")
        if not self.control_dt > 0:
            raise ConfigError(f"control_dt must be > 0 s, got {self.control_dt}")
        if not 0 <= self.workers <= MAX_WORKERS:
            raise ConfigError(f"workers must be in [0, {MAX_WORKERS}] (0: every core), got {self.workers}")
        for name in ("backend_config", "controller_config", "optimizer_config", "fitness_config", "executor_config"):
            _check_finite(getattr(self, name), name)
        for d in self.defects:  # the specs themselves are checked against the robot when the run is built
            if isinstance(d, str):
                from gaitlab.core.defects import parse_defect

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
        from gaitlab.core.scenarios import get_scenario

        return [dict(d) for d in get_scenario(self.scenario).defects] + list(self.defects)


def build_robot(name: str, registry=None):
    """The registered robot ``name`` (see :func:`gaitlab.core.robot.build_robot`)."""
    from gaitlab.core.robot import build_robot as build

    return build(name, registry)


@dataclass
class Components:
    """The live pieces of a run; ``robot`` is the damaged robot as built."""

    robot: Any
    backend: Any
    model: Any
    controller: Any
    fitness: Any
    evaluator: Evaluator
    defects: Any = None
    executor: Any = None
    #: The other variants' pieces in a multi-variant run (closed with these).
    others: list = field(default_factory=list)

    def close(self) -> None:
        if hasattr(self.evaluator, "close"):
            self.evaluator.close()
        if self.executor is not None:
            self.executor.close()
        self.backend.close()
        for other in self.others:
            other.close()


def measure_specs(cfg: RunConfig, registry) -> list:
    """The measures of a run: those its optimizer needs, then the run's own (a name only once)."""
    from gaitlab.core.measures import parse_measure

    needed = list(registry.get("optimizer", cfg.optimizer).required_measures(cfg.optimizer_config))
    names = {parse_measure(m)[0] for m in needed}
    return needed + [m for m in cfg.measures if parse_measure(m)[0] not in names]


def episode_spec(cfg: RunConfig, registry, backend_config: dict | None = None) -> EpisodeSpec:
    """The EpisodeSpec of a run: its robot, the scenario's and extra defects, controller, backend, fitness,
    the measures its optimizer needs and its own, duration and control period."""
    return EpisodeSpec(robot=cfg.robot, defects=tuple(cfg.defect_specs()), controller=cfg.controller,
                       controller_config=dict(cfg.controller_config), backend=cfg.backend,
                       backend_config=dict(cfg.backend_config if backend_config is None else backend_config),
                       fitness=cfg.fitness, fitness_config=dict(cfg.fitness_config),
                       measures=tuple(measure_specs(cfg, registry)), duration=float(cfg.duration),
                       control_dt=float(cfg.control_dt), early_stop=bool(cfg.early_stop),
                       max_memory=float(cfg.max_memory))


def run_backend_config(cfg: RunConfig, registry, fidelity: str | None = None) -> dict:
    """The backend options of ``cfg`` at ``fidelity`` (default: the run's): the fidelity profile's options
    with the run's own ``backend_config`` on top."""
    from gaitlab.core.fidelity import resolve_fidelity

    return resolve_fidelity(registry.get("backend", cfg.backend), cfg.fidelity if fidelity is None else fidelity,
                            cfg.backend_config)


def check_budget(cfg: RunConfig, registry) -> BatchPlan:
    """The plan of one generation's batch of ``cfg`` within its memory and time budgets, from numbers alone:
    nothing is built but the robot description and the controller (for its parameter count); no engine
    is imported. BudgetError (a ConfigError: one line, exit 2) names the estimate and the option to change.
    A run on several variants (engines, physics draws) checks each, with an equal share of the memory
    budget (they run side by side); the plan with the largest memory is returned.
    """
    from gaitlab.core.evaluate import control_times
    from gaitlab.core.multi import is_multi, run_variants
    from gaitlab.core.robot import build_robot as build

    if is_multi(cfg):
        variants = run_variants(cfg)
        plans = [check_budget(variant_config(cfg, v, len(variants)), registry) for v in variants]
        return max(plans, key=lambda p: p.memory)

    backend_cls = registry.get("backend", cfg.backend)
    robot = build(cfg.robot, registry)
    controller_cls = registry.get("controller", cfg.controller)
    with plugin_code(controller_cls, "controller"):
        n_params = controller_cls(robot, cfg.controller_config).space.size
    optimizer_cls = registry.get("optimizer", cfg.optimizer)
    with plugin_code(optimizer_cls, "optimizer"):
        batch = optimizer_cls.batch_size(cfg.optimizer_config, n_params)
        longest = optimizer_cls.longest_episode(cfg.optimizer_config, cfg.duration)
    if batch is not None and (not isinstance(batch, int) or isinstance(batch, bool) or batch < 1):
        raise bad_value(optimizer_cls, f"{short_repr(batch)} from batch_size, expected a positive int", "optimizer")
    if not (isinstance(longest, (int, float)) and np.isfinite(longest) and longest > 0):
        raise bad_value(optimizer_cls, f"{short_repr(longest)} from longest_episode, expected a positive number",
                        "optimizer")
    duration = max(float(longest), cfg.duration)
    steps = control_times(duration, cfg.control_dt).size
    executor = make_executor(registry, cfg.executor, cfg.workers, cfg.executor_config, backend_cls)
    try:
        remote = executor.remote
        lanes = executor.n_workers if remote else 1
        be_cfg = (executor.worker_backend_config if remote else executor.backend_config)(backend_cls,
                                                                                        run_backend_config(cfg, registry))
    finally:
        executor.close()
    with plugin_code(backend_cls, "backend"):  # capabilities.timestep: its Config has a timestep option
        timestep = (build_config(backend_cls.Config, be_cfg, f"backend {cfg.backend!r}").timestep
                    if backend_cls.capabilities.timestep else None)
        substeps = max(1, round(cfg.control_dt / timestep)) if timestep else 1
        cost = backend_cls.rollout_cost(be_cfg, robot, steps, substeps)
    return plan_batch(batch or 1, n_params, steps, robot.n_joints, robot.n_legs, cost, max_memory=cfg.max_memory,
                      max_seconds=cfg.max_batch_time, lanes=lanes, duration=duration, timestep=timestep)


def variant_config(cfg: RunConfig, variant, n_variants: int = 1) -> RunConfig:
    """The one-engine RunConfig of one variant of a multi-variant run: its backend, the drawn backend
    options on top of the run's, the drawn defects after the run's, and a 1 / ``n_variants`` share of the
    memory budget."""
    return dataclasses.replace(cfg, backend=variant.backend, backend_config={**cfg.backend_config, **variant.backend_config},
                               defects=tuple(cfg.defects) + tuple(variant.defects), randomize={}, draws=1,
                               max_memory=cfg.max_memory / max(1, n_variants))


def build_components(cfg: RunConfig, registry) -> Components:
    """The live pieces of a run: its executor and the episode built by :func:`gaitlab.core.episode.build_episode`.

    A run on several engines or physics draws gets one episode, backend and executor per variant
    (:func:`gaitlab.core.multi.run_variants`), combined by a :class:`~gaitlab.core.multi.MultiEvaluator`;
    the Components then hold the first variant's backend, model and controller, and the defects of the
    scenario (without any physics draw), which is what the run's gaits are recorded for."""
    import dataclasses as _dc

    from gaitlab.core.multi import is_multi

    if is_multi(cfg):
        return _build_multi(cfg, registry)

    if cfg.scenario is not None:  # a scenario written for other legs: say so before building anything
        from gaitlab.core.scenarios import check_scenario

        check_scenario(cfg.scenario, build_robot(cfg.robot, registry), registry)
    backend_cls = registry.get("backend", cfg.backend)
    be_cfg = run_backend_config(cfg, registry)
    executor = make_executor(registry, cfg.executor, cfg.workers, cfg.executor_config, backend_cls)
    spec = episode_spec(cfg, registry, executor.backend_config(backend_cls, be_cfg))
    try:
        if executor.remote:  # workers rebuild the same episode from its (picklable, engine-free) spec
            executor.bind(_dc.replace(spec, backend_config=executor.worker_backend_config(backend_cls, be_cfg)))
        ep = build_episode(spec, registry, executor=executor)
        if executor.remote:
            try:
                executor.start()  # e.g. reach the Dask scheduler now, before a run folder is made
            except BaseException:
                ep.close()
                raise
    except BaseException:
        executor.close()
        raise
    return Components(ep.robot, ep.backend, ep.model, ep.controller, ep.fitness, ep.evaluator, ep.defects, executor)


def _build_multi(cfg: RunConfig, registry) -> Components:
    from gaitlab.core.defects import build_defects
    from gaitlab.core.multi import MultiEvaluator, run_variants

    optimizer_cls = registry.get("optimizer", cfg.optimizer)
    if isinstance(optimizer_cls, type) and issubclass(optimizer_cls, EpisodicLearner):
        raise ConfigError(f"optimizer {cfg.optimizer!r} learns on one engine's step interface: it cannot score on "
                          "several backends or randomised physics")
    variants = run_variants(cfg)
    parts: list[Components] = []
    try:
        for v in variants:
            parts.append(build_components(variant_config(cfg, v, len(variants)), registry))
        defects = build_defects(cfg.defect_specs(), build_robot(cfg.robot, registry), registry)
        evaluator = MultiEvaluator(variants, [p.evaluator for p in parts], cfg.aggregate)
    except BaseException:
        for p in parts:
            p.close()
        raise
    first = parts[0]
    return Components(defects.robot, first.backend, first.model, first.controller, first.fitness, evaluator, defects,
                      first.executor, others=parts[1:])


def make_optimizer(cfg: RunConfig, registry, controller):
    """The run's optimizer, seeded from the master seed, starting from the controller's tripod preset."""
    cls = registry.get("optimizer", cfg.optimizer)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
    with plugin_code(controller):
        presets = controller.presets()
    initial = presets.get("tripod")
    with plugin_code(cls, "optimizer"):
        if isinstance(cls, type) and issubclass(cls, EpisodicLearner):
            return cls(controller.space, cfg.optimizer_config, rng=rng, controller=controller)
        return cls(controller.space, cfg.optimizer_config, rng=rng, initial=initial)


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


def _watch_batches(comps: Components, optimizer, batch_progress: BatchProgressFn | None) -> None:
    if batch_progress is not None:
        comps.evaluator.progress = lambda done, total: batch_progress(optimizer.generation, done, total)


def start_run(cfg: RunConfig, out: str | Path | None = None, runs_dir: str | Path = "runs",
              progress: ProgressFn | None = None, batch_progress: BatchProgressFn | None = None) -> RunResult:
    """Create a run folder (``out``, or a new ``<runs_dir>/<timestamp>_<label>``) and run ``cfg`` to the end.

    The batch is checked against the memory and time budgets first (:func:`check_budget`), before anything
    is built. The folder is locked while the run goes on. A run that fails before it records its first
    generation removes its folder; one that fails later keeps it, marked ``failed`` (``gaitlab resume``
    continues it). ``progress(record)`` follows generations, ``batch_progress`` the chunks of a batch
    too large to evaluate at once.
    """
    pm, registry = get_plugin_manager()
    check_budget(cfg, registry)
    # Build everything before creating the folder, so a bad option leaves nothing behind.
    comps = build_components(cfg, registry)
    store = None
    try:
        optimizer = make_optimizer(cfg, registry, comps.controller)
        _watch_batches(comps, optimizer, batch_progress)
        used = {c.executor.name for c in [comps, *comps.others]}
        if len(used) == 1:  # record the executor used (several engines may each use their own: 'auto' stays)
            cfg = dataclasses.replace(cfg, executor=used.pop())
        store = (RunStore.create(out, cfg.to_dict()) if out is not None
                 else RunStore.create_unique(runs_dir, cfg.label, cfg.to_dict()))
        return _run_to_end(cfg, store, comps, optimizer, pm, progress)
    finally:
        comps.close()
        if store is not None:
            store.close()


def _run_to_end(cfg, store: RunStore, comps, optimizer, pm, progress, best_duration=None,
                new: bool = True, best_variants: dict | None = None) -> RunResult:
    """:func:`_loop`, with the run's end recorded in its folder (``status.json``); a ``new`` run that failed
    before recording a generation is removed (a Ctrl-C or a kill leaves it, resumable)."""
    try:
        result = _loop(cfg, store, comps, optimizer, pm, progress, best_duration, best_variants)
        rescore = rescore_at_reference(cfg, store, comps) if cfg.fidelity != "reference" else None
    except Exception as exc:
        if new and not store.read_metrics():
            store.remove()
        else:
            store.write_status("failed", error=f"{type(exc).__name__}: {exc}")
        raise
    extra = {} if rescore is None else {"reference_rescore": rescore}
    store.write_status("complete", stop_reason=result.stop_reason, generations=result.generations, **extra)
    if rescore is not None and rescore["best"] is not None:
        result = dataclasses.replace(result, reference_score=rescore["best"]["reference"])
    return result


def rescore_at_reference(cfg: RunConfig, store: RunStore, comps: Components) -> dict:
    """Score the run's top gaits and best gait again at the ``reference`` fidelity (no early stop), and
    record the reference score as ``scores[<backend>]`` next to the search's ``scores[<backend>@<fidelity>]``
    in ``top_gaits.json`` and ``best_gait.json``.

    Returns:
        what ``status.json`` keeps: the fidelity, ``best`` (search and reference score of the best gait,
        or None) and ``top`` (one ``[search, reference]`` pair per top gait, in the search's order).
    """
    from gaitlab.core.gait import load_gait, write_json_atomic
    from gaitlab.core.runstore import BEST_GAIT, TOP_GAITS, TOP_K

    _, registry = get_plugin_manager()
    key = score_key(cfg.backend, cfg.fidelity)
    backend_cls = registry.get("backend", cfg.backend)
    be_cfg = comps.executor.backend_config(backend_cls, run_backend_config(cfg, registry, "reference"))
    spec = dataclasses.replace(episode_spec(cfg, registry, be_cfg), early_stop=False, measures=())
    top = store.read_top_gaits()
    best_file = store.path / BEST_GAIT
    best = load_gait(best_file) if best_file.is_file() else None
    ep = build_episode(spec, registry)
    try:
        def score(gaits: list) -> list[float]:  # (params, duration) pairs, grouped by episode length
            out = [0.0] * len(gaits)
            for dur in sorted({d for _, d in gaits}):
                idx = [i for i, (_, d) in enumerate(gaits) if d == dur]
                res = ep.evaluator(np.array([gaits[i][0] for i in idx]), dur)
                for i, s in zip(idx, res.scores):
                    out[i] = float(s)
            return out

        todo = [(np.asarray(g["params"], float), float(g["duration"])) for g in top]
        if best is not None:
            todo.append((np.asarray(best.params, float), float(best.duration)))
        scores = score(todo) if todo else []
    finally:
        ep.close()
    for g, s in zip(top, scores):
        g["scores"][cfg.backend] = s
    if top:
        write_json_atomic(store.path / TOP_GAITS, {"schema": "gaitlab.top_gaits/1", "k": TOP_K, "gaits": top})
    out = {"fidelity": cfg.fidelity, "best": None, "top": [[g["scores"].get(key), g["scores"][cfg.backend]] for g in top]}
    if best is not None:
        best.scores[cfg.backend] = scores[-1]
        store.save_best(best)
        out["best"] = {"search": best.scores.get(key), "reference": scores[-1]}
    return out


def resume_run(path: str | Path, progress: ProgressFn | None = None, batch_progress: BatchProgressFn | None = None,
               generations: int | None = None, **overrides: Any) -> RunResult:
    """Continue a run from its last checkpoint; ends as if it had never stopped.

    ``generations``: a new total (a run extended from 20 to 40 generations ends as a 40-generation run
    would); written to config.json. ``overrides``: RunConfig fields that do not change a score
    (``max_memory``, ``max_batch_time``) set for this process only (config.json keeps the run's own)."""
    store = RunStore(path)
    cfg = RunConfig.from_dict(store.read_config())
    unknown = set(overrides) - RESUME_OVERRIDES
    if unknown:
        raise ConfigError(f"resume cannot change {', '.join(sorted(unknown))}; only generations, "
                          f"{', '.join(sorted(RESUME_OVERRIDES))}")
    store.check_no_pickle()  # before any plugin code runs
    store.lock()  # one process per run folder
    try:
        if generations is not None and generations != cfg.generations:
            cfg = dataclasses.replace(cfg, generations=generations)  # validated by RunConfig
            store.rewrite_config(cfg.to_dict())
        cfg = dataclasses.replace(cfg, **{k: v for k, v in overrides.items() if v is not None})
        return _resume_locked(store, cfg, progress, batch_progress)
    finally:
        store.close()


#: RunConfig fields ``resume`` may change (budgets: they never change a score).
RESUME_OVERRIDES = frozenset({"max_memory", "max_batch_time"})


def _resume_locked(store: RunStore, cfg: RunConfig, progress: ProgressFn | None,
                   batch_progress: BatchProgressFn | None = None) -> RunResult:
    pm, registry = get_plugin_manager()
    state = store.load_checkpoint()  # a damaged checkpoint or record is refused before anything is built
    done = state.get("generation") if state is not None else 0
    if isinstance(done, int) and not isinstance(done, bool) and done >= 0:
        store.check_records(done, search_key(cfg))  # the search's scores
    check_budget(cfg, registry)
    comps = build_components(cfg, registry)
    try:
        optimizer = make_optimizer(cfg, registry, comps.controller)
        _watch_batches(comps, optimizer, batch_progress)
        best_duration = cfg.duration
        if state is not None:
            try:
                with plugin_code(optimizer):
                    optimizer.load_state_dict(state["optimizer"])
            except PluginFault as exc:  # what the state held did not fit the optimizer's code: the file's fault
                raise ConfigError(f"checkpoint of {str(store.path)!r} does not fit optimizer {cfg.optimizer!r}: "
                                  f"{exc.detail}") from exc
            best_duration = state.get("best_duration", cfg.duration)
            best_variants = state.get("best_variant_scores") or {}
            if not (isinstance(best_variants, dict) and all(isinstance(k, str) and isinstance(v, (int, float))
                                                            and not isinstance(v, bool)
                                                            for k, v in best_variants.items())):
                raise ConfigError(f"checkpoint of {str(store.path)!r} is damaged: best_variant_scores "
                                  f"{short_repr(best_variants)} is not a dict of scores by variant")
            if isinstance(best_duration, bool) or not isinstance(best_duration, (int, float)) \
                    or not (np.isfinite(best_duration) and best_duration > 0):
                raise ConfigError(f"checkpoint of {str(store.path)!r} is damaged: best_duration "
                                  f"{short_repr(best_duration)} is not a positive number of seconds")
            stopped = _stop_reasons(optimizer)  # a run that stopped early (e.g. converged) is finished too
            if optimizer.generation >= cfg.generations or stopped:
                best_params, best_score = optimizer.best
                reason = ", ".join(sorted(stopped)) if stopped else "generations"
                return RunResult(store.path, best_score, best_params, optimizer.generation, optimizer.evaluations,
                                 reason, already_complete=True)
        store.truncate_metrics(optimizer.generation)
        store.truncate_evaluations(optimizer.generation)
        store.clear_status()
        return _run_to_end(cfg, store, comps, optimizer, pm, progress, best_duration, new=False,
                           best_variants=best_variants if state is not None else None)
    finally:
        comps.close()


# ------------------------------------------------------------------ calls into the optimizer, checked
# Everything the run loop calls on an optimizer runs inside plugin_code (an exception is the plugin's fault,
# named with its package) and what it returns is checked (a wrong kind of value is its fault too).
def _stop_reasons(optimizer) -> dict:
    with plugin_code(optimizer):
        reasons = optimizer.stop()
    if not isinstance(reasons, Mapping) or not all(isinstance(k, str) for k in reasons):
        raise bad_value(optimizer, f"{short_repr(reasons)} from stop, expected a dict of reasons by name")
    return dict(reasons)


def _episode_duration(optimizer, base: float) -> float:
    with plugin_code(optimizer):
        d = optimizer.episode_duration(base)
    if isinstance(d, bool) or not isinstance(d, (int, float, np.integer, np.floating)) or not (np.isfinite(d) and d > 0):
        raise bad_value(optimizer, f"{short_repr(d)} from episode_duration, expected a positive number of seconds")
    return float(d)


def _generation_metrics(optimizer) -> dict:
    import json

    with plugin_code(optimizer):
        extra = optimizer.generation_metrics()
    try:
        ok = isinstance(extra, Mapping) and all(isinstance(k, str) for k in extra)
        json.dumps(dict(extra) if ok else None, allow_nan=True)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise bad_value(optimizer, f"{short_repr(extra)} from generation_metrics, expected a dict of JSON values")
    return dict(extra)


def _artifacts(optimizer) -> dict:
    with plugin_code(optimizer):
        out = optimizer.artifacts()
    if not isinstance(out, Mapping) or not all(isinstance(k, str) and isinstance(v, Mapping) for k, v in out.items()):
        raise bad_value(optimizer, f"{short_repr(out)} from artifacts, expected a dict of name -> dict of arrays")
    return dict(out)


def _state_dict(optimizer) -> dict:
    from gaitlab.core import plaindata

    with plugin_code(optimizer):
        state = optimizer.state_dict()
    try:
        plaindata.encode(state)
    except TypeError as exc:
        raise bad_value(optimizer, f"a state that is not plain data from state_dict ({exc})") from None
    return state


def _episodic_generation(cfg: RunConfig, comps: Components, optimizer):
    """One generation of an episodic learner: learn on the step interface, then score its greedy gait."""
    env = comps.__dict__.get("_env")
    if env is None:
        if comps.evaluator.fault is not None:
            raise ConfigError(f"optimizer {cfg.optimizer!r} does not support mid-episode faults (fault-at)")
        session = comps.backend.session(comps.model)
        with plugin_code(optimizer):
            env = optimizer.make_env(session, comps.controller, cfg.control_dt, comps.backend.substeps(cfg.control_dt),
                                     cfg.duration, defects=comps.defects)
        comps.__dict__["_env"] = env
    with plugin_code(optimizer):
        optimizer.learn(env)
        gait = optimizer.gait()
    if not isinstance(gait, np.ndarray) or gait.shape != (comps.controller.space.size,) or gait.dtype.kind not in "fi" \
            or not np.all(np.isfinite(gait)):
        raise bad_value(optimizer, f"{short_repr(gait)} from gait, expected {comps.controller.space.size} finite numbers")
    params = np.asarray(gait, dtype=float)[None]
    result = comps.evaluator(params, cfg.duration, with_rollout=False)
    with plugin_code(optimizer):
        optimizer.record(params[0], float(result.scores[0]))
    return params, result, cfg.duration


def _best_row(params: np.ndarray, best_params) -> int | None:
    """Index of the row of (B, P) ``params`` equal to ``best_params`` (None when it is not one of them)."""
    if best_params is None:
        return None
    hits = np.flatnonzero(np.all(params == np.asarray(best_params, dtype=float)[None], axis=1))
    return int(hits[0]) if hits.size else None


def _loop(cfg: RunConfig, store: RunStore, comps: Components, optimizer, pm, progress,
          best_duration: float | None = None, best_variants: dict | None = None) -> RunResult:
    ctx = RunContext(store.path, cfg, store)
    best_duration = cfg.duration if best_duration is None else best_duration
    key = search_key(cfg)
    best_variants = dict(best_variants or {})  # the best gait's score on each variant (multi-variant runs)
    for err in call_lifecycle(pm, "gaitlab_run_started", run=ctx):
        log.warning("%s", err)
    t_start = time.perf_counter()
    stop_reason = "generations"
    cache = ScoreCache() if cfg.score_cache else None  # gaits scored in this session of the run
    while optimizer.generation < cfg.generations:
        t0 = time.perf_counter()
        episodic = isinstance(optimizer, EpisodicLearner)
        if episodic:  # learns on the step interface, then scores its gait
            params, result, duration = _episodic_generation(cfg, comps, optimizer)
        else:
            params = optimizer.ask()
            duration = _episode_duration(optimizer, cfg.duration)
            try:
                result = cache(comps.evaluator, params, duration) if cache is not None else \
                    comps.evaluator(params, duration, with_rollout=False)
            except WorkerError as exc:
                raise WorkerError(f"{exc}; the run stopped after {optimizer.generation} finished generation(s) with "
                                  f"its checkpoint intact: continue it with 'gaitlab resume {store.path}'") from exc
            before = optimizer.best_score
            info = result.info(duration)
            info["measure_columns"] = comps.evaluator.measure_columns
            optimizer.tell(params, result.scores, result.measures, info)
            if optimizer.best_score > before:
                best_duration = duration  # the episode length the best score was measured on
                row = _best_row(params, optimizer.best[0]) if result.variant_scores else None
                best_variants = ({} if row is None else  # a best that is not one of these rows: no stale scores
                                 {k: float(v[row]) for k, v in result.variant_scores.items()})
        scores = result.scores
        record = {
            "generation": optimizer.generation - 1,
            "best_score": float(np.max(scores)),
            "mean_score": float(np.mean(scores)),
            "min_score": float(np.min(scores)),
            "best_so_far": float(optimizer.best_score),
            "evaluations": int(optimizer.evaluations),
            "flipped": int(sum(f == "flipped" for f in result.failures)),
            "unstable": int(sum(f == "unstable" for f in result.failures)),
            "duration_s": duration,
            "wall_s": round(time.perf_counter() - t0, 4),
        }
        if result.variant_scores:  # each engine's / draw's own numbers
            record["variants"] = {k: {"best": float(np.max(v)), "mean": float(np.mean(v)), "min": float(np.min(v))}
                                  for k, v in result.variant_scores.items()}
        record.update(_generation_metrics(optimizer))
        if episodic:
            record["mean_score"] = float(np.mean(optimizer.last_returns))  # the learning episodes' returns
        store.append_evaluations(record["generation"], params, scores, result.measures, result.failures, duration,
                                 comps.evaluator.measure_labels, variant_scores=result.variant_scores)
        for name, arrays in _artifacts(optimizer).items():  # with what the arrays are about
            store.save_artifact(name, {**arrays, "run": cfg.to_dict(), "defect_specs": comps.defects.specs()})
        store.append_metrics(record)
        best_params, best_score = optimizer.best
        if best_params is not None:
            store.save_best(Gait(
                controller=cfg.controller, params=best_params, controller_config=cfg.controller_config,
                robot=cfg.robot, defects=comps.defects.specs(), duration=best_duration, control_dt=cfg.control_dt,
                scores={key: best_score, **best_variants},
                source={"run": str(store.path), "optimizer": cfg.optimizer, "seed": cfg.seed,
                        "generation": record["generation"]},
            ))
        store.update_top_gaits(params, scores, cfg, comps.defects.specs(), record["generation"], duration,
                               variant_scores=result.variant_scores)
        checkpoint = {"optimizer": _state_dict(optimizer), "generation": optimizer.generation,
                      "best_duration": best_duration}
        if best_variants:
            checkpoint["best_variant_scores"] = best_variants
        store.save_checkpoint(checkpoint)
        for err in call_lifecycle(pm, "gaitlab_generation_done", run=ctx, record=record):
            log.warning("%s", err)
        if progress is not None:
            progress(record)
        reasons = _stop_reasons(optimizer)
        if reasons:
            stop_reason = ", ".join(sorted(reasons))
            break
    best_params, best_score = optimizer.best
    summary = {"best_score": best_score, "generations": optimizer.generation, "evaluations": optimizer.evaluations,
               "stop_reason": stop_reason, "wall_s": round(time.perf_counter() - t_start, 3)}
    for err in call_lifecycle(pm, "gaitlab_run_finished", run=ctx, summary=summary):
        log.warning("%s", err)
    return RunResult(store.path, best_score, best_params, optimizer.generation, optimizer.evaluations, stop_reason)
