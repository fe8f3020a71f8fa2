"""A run: an optimizer improving a gait on one backend, generation by generation, into a run folder."""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.core.config import build_config
from gaitlab.core.episode import EpisodeSpec, build_episode, make_backend  # noqa: F401  (make_backend re-exported)
from gaitlab.core.episodic import EpisodicLearner
from gaitlab.core.errors import ConfigError, short_repr
from gaitlab.core.evaluate import Evaluator
from gaitlab.core.executors import WorkerError, make_executor
from gaitlab.core.faults import plugin_code
from gaitlab.core.fidelity import score_key
from gaitlab.core.gait import Gait
from gaitlab.core.plugins import call_lifecycle, get_plugin_manager
from gaitlab.core.runstore import RunStore

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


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
        backend, controller, optimizer, fitness: registered component names.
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

    def __post_init__(self):
        if self.generations < 1:
            raise ConfigError(f"generations must be >= 1, got {self.generations}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if not self.duration > 0:
            raise ConfigError(f"duration must be > 0 s, got {self.duration}")
        if not self.control_dt > 0:
            raise ConfigError(f"control_dt must be > 0 s, got {self.control_dt}")
        if self.workers < 0:
            raise ConfigError(f"workers must be >= 0 (0: every core), got {self.workers}")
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
        return self.name or f"{self.backend}-{self.optimizer}-{self.controller}{damage}-s{self.seed}"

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

    def close(self) -> None:
        if self.executor is not None:
            self.executor.close()
        self.backend.close()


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
                       control_dt=float(cfg.control_dt), early_stop=bool(cfg.early_stop))


def run_backend_config(cfg: RunConfig, registry, fidelity: str | None = None) -> dict:
    """The backend options of ``cfg`` at ``fidelity`` (default: the run's): the fidelity profile's options
    with the run's own ``backend_config`` on top."""
    from gaitlab.core.fidelity import resolve_fidelity

    return resolve_fidelity(registry.get("backend", cfg.backend), cfg.fidelity if fidelity is None else fidelity,
                            cfg.backend_config)


def build_components(cfg: RunConfig, registry) -> Components:
    """The live pieces of a run: its executor and the episode built by :func:`gaitlab.core.episode.build_episode`."""
    import dataclasses as _dc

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


def start_run(cfg: RunConfig, out: str | Path | None = None, runs_dir: str | Path = "runs",
              progress: ProgressFn | None = None) -> RunResult:
    """Create a run folder (``out``, or a new ``<runs_dir>/<timestamp>_<label>``) and run ``cfg`` to the end.

    The folder is locked while the run goes on. A run that fails before it records its first generation
    removes its folder; one that fails later keeps it, marked ``failed`` (``gaitlab resume`` continues it).
    """
    pm, registry = get_plugin_manager()
    # Build everything before creating the folder, so a bad option leaves nothing behind.
    comps = build_components(cfg, registry)
    store = None
    try:
        optimizer = make_optimizer(cfg, registry, comps.controller)
        cfg = dataclasses.replace(cfg, executor=comps.executor.name)  # record the executor used
        store = (RunStore.create(out, cfg.to_dict()) if out is not None
                 else RunStore.create_unique(runs_dir, cfg.label, cfg.to_dict()))
        return _run_to_end(cfg, store, comps, optimizer, pm, progress)
    finally:
        comps.close()
        if store is not None:
            store.close()


def _run_to_end(cfg, store: RunStore, comps, optimizer, pm, progress, best_duration=None,
                new: bool = True) -> RunResult:
    """:func:`_loop`, with the run's end recorded in its folder (``status.json``); a ``new`` run that failed
    before recording a generation is removed (a Ctrl-C or a kill leaves it, resumable)."""
    try:
        result = _loop(cfg, store, comps, optimizer, pm, progress, best_duration)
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


def resume_run(path: str | Path, progress: ProgressFn | None = None) -> RunResult:
    """Continue a run from its last checkpoint; ends as if it had never stopped."""
    store = RunStore(path)
    cfg = RunConfig.from_dict(store.read_config())
    store.check_no_pickle()  # before any plugin code runs
    store.lock()  # one process per run folder
    try:
        return _resume_locked(store, cfg, progress)
    finally:
        store.close()


def _resume_locked(store: RunStore, cfg: RunConfig, progress: ProgressFn | None) -> RunResult:
    pm, registry = get_plugin_manager()
    comps = build_components(cfg, registry)
    try:
        optimizer = make_optimizer(cfg, registry, comps.controller)
        state = store.load_checkpoint()
        best_duration = cfg.duration
        if state is not None:
            try:
                optimizer.load_state_dict(state["optimizer"])
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                raise ConfigError(f"checkpoint of {str(store.path)!r} does not fit optimizer {cfg.optimizer!r}: "
                                  f"{type(exc).__name__}: {exc}") from None
            best_duration = state.get("best_duration", cfg.duration)
            stopped = optimizer.stop()  # a run that stopped early (e.g. converged) is finished too
            if optimizer.generation >= cfg.generations or stopped:
                best_params, best_score = optimizer.best
                reason = ", ".join(sorted(stopped)) if stopped else "generations"
                return RunResult(store.path, best_score, best_params, optimizer.generation, optimizer.evaluations,
                                 reason, already_complete=True)
        store.truncate_metrics(optimizer.generation)
        store.truncate_evaluations(optimizer.generation)
        store.clear_status()
        return _run_to_end(cfg, store, comps, optimizer, pm, progress, best_duration, new=False)
    finally:
        comps.close()


def _episodic_generation(cfg: RunConfig, comps: Components, optimizer):
    """One generation of an episodic learner: learn on the step interface, then score its greedy gait."""
    env = comps.__dict__.get("_env")
    if env is None:
        if comps.evaluator.fault is not None:
            raise ConfigError(f"optimizer {cfg.optimizer!r} does not support mid-episode faults (fault-at)")
        env = optimizer.make_env(comps.backend.session(comps.model), comps.controller, cfg.control_dt,
                                 comps.backend.substeps(cfg.control_dt), cfg.duration, defects=comps.defects)
        comps.__dict__["_env"] = env
    optimizer.learn(env)
    params = optimizer.gait()[None]
    result = comps.evaluator(params, cfg.duration)
    optimizer.record(params[0], float(result.scores[0]))
    return params, result, cfg.duration


def _loop(cfg: RunConfig, store: RunStore, comps: Components, optimizer, pm, progress,
          best_duration: float | None = None) -> RunResult:
    ctx = RunContext(store.path, cfg, store)
    best_duration = cfg.duration if best_duration is None else best_duration
    for err in call_lifecycle(pm, "gaitlab_run_started", run=ctx):
        log.warning("%s", err)
    t_start = time.perf_counter()
    stop_reason = "generations"
    while optimizer.generation < cfg.generations:
        t0 = time.perf_counter()
        episodic = isinstance(optimizer, EpisodicLearner)
        if episodic:  # learns on the step interface, then scores its gait
            params, result, duration = _episodic_generation(cfg, comps, optimizer)
        else:
            params = optimizer.ask()
            duration = float(optimizer.episode_duration(cfg.duration))
            try:
                result = comps.evaluator(params, duration)
            except WorkerError as exc:
                raise WorkerError(f"{exc}; the run stopped after {optimizer.generation} finished generation(s) with "
                                  f"its checkpoint intact: continue it with 'gaitlab resume {store.path}'") from exc
            before = optimizer.best_score
            info = result.info(duration)
            info["measure_columns"] = comps.evaluator.measure_columns
            optimizer.tell(params, result.scores, result.measures, info)
            if optimizer.best_score > before:
                best_duration = duration  # the episode length the best score was measured on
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
        record.update(optimizer.generation_metrics())
        if episodic:
            record["mean_score"] = float(np.mean(optimizer.last_returns))  # the learning episodes' returns
        store.append_evaluations(record["generation"], params, scores, result.measures, result.failures, duration,
                                 comps.evaluator.measure_labels)
        for name, arrays in optimizer.artifacts().items():  # with what the arrays are about
            store.save_artifact(name, {**arrays, "run": cfg.to_dict(), "defect_specs": comps.defects.specs()})
        store.append_metrics(record)
        best_params, best_score = optimizer.best
        if best_params is not None:
            store.save_best(Gait(
                controller=cfg.controller, params=best_params, controller_config=cfg.controller_config,
                robot=cfg.robot, defects=comps.defects.specs(), duration=best_duration, control_dt=cfg.control_dt,
                scores={score_key(cfg.backend, cfg.fidelity): best_score},
                source={"run": str(store.path), "optimizer": cfg.optimizer, "seed": cfg.seed,
                        "generation": record["generation"]},
            ))
        store.update_top_gaits(params, scores, cfg, comps.defects.specs(), record["generation"], duration)
        store.save_checkpoint({"optimizer": optimizer.state_dict(), "generation": optimizer.generation,
                               "best_duration": best_duration})
        for err in call_lifecycle(pm, "gaitlab_generation_done", run=ctx, record=record):
            log.warning("%s", err)
        if progress is not None:
            progress(record)
        reasons = optimizer.stop()
        if reasons:
            stop_reason = ", ".join(sorted(reasons))
            break
    best_params, best_score = optimizer.best
    summary = {"best_score": best_score, "generations": optimizer.generation, "evaluations": optimizer.evaluations,
               "stop_reason": stop_reason, "wall_s": round(time.perf_counter() - t_start, 3)}
    for err in call_lifecycle(pm, "gaitlab_run_finished", run=ctx, summary=summary):
        log.warning("%s", err)
    return RunResult(store.path, best_score, best_params, optimizer.generation, optimizer.evaluations, stop_reason)
