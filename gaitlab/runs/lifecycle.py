"""Start, resume and finish a run: the run folder, the lifecycle hooks, re-scoring at reference fidelity."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError, short_repr
from gaitlab.api.faults import PluginFault, plugin_code
from gaitlab.engine.episode import build_episode
from gaitlab.engine.fidelity import score_key
from gaitlab.engine.multi import search_key
from gaitlab.engine.registry import get_plugin_manager
from gaitlab.runs.build import (
    Components,
    build_components,
    check_budget,
    episode_spec,
    make_optimizer,
    plan_run,
    run_backend_config,
)
from gaitlab.runs.config import BatchProgressFn, ProgressFn, RunConfig, RunResult
from gaitlab.runs.guarded import _stop_reasons
from gaitlab.runs.loop import _loop
from gaitlab.runs.resolved import AdviceFn, check_resolved, resolved_options, resume_advice
from gaitlab.runs.store import RunStore

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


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
    comps = _build_checked(cfg, registry)  # everything before the folder, so a bad option leaves nothing behind
    store = None
    try:
        optimizer = make_optimizer(cfg, registry, comps.controller)
        _watch_batches(comps, optimizer, batch_progress)
        used = {c.executor.name for c in [comps, *comps.others]}
        if len(used) == 1:  # record the executor used (several engines may each use their own: 'auto' stays)
            cfg = dataclasses.replace(cfg, executor=used.pop())
        resolved = resolved_options(cfg, registry)
        store = (RunStore.create(out, cfg.to_dict(), resolved) if out is not None
                 else RunStore.create_unique(runs_dir, cfg.label, cfg.to_dict(), resolved))
        return _run_to_end(cfg, store, comps, optimizer, pm, progress)
    finally:
        comps.close()
        if store is not None:
            store.close()


def _build_checked(cfg: RunConfig, registry) -> Components:
    """The run's parts, built once (:func:`plan_run`: robot, variants, executors), checked against the budgets
    (:func:`check_budget`) before any simulator is built, then the simulators (:func:`build_components`)."""
    plan = plan_run(cfg, registry)
    try:
        check_budget(cfg, registry, plan)
    except BaseException:
        plan.close()
        raise
    return build_components(cfg, registry, plan)  # owns the plan's executors from here on


def _run_to_end(cfg, store: RunStore, comps, optimizer, pm, progress, best_duration=None,
                new: bool = True, best_variants: dict | None = None) -> RunResult:
    """:func:`_loop`, with the run's end recorded in its folder (``status.json``); a ``new`` run that failed
    before recording a generation is removed (a Ctrl-C or a kill leaves it, resumable)."""
    try:
        result = _loop(cfg, store, comps, optimizer, pm, progress, best_duration, best_variants)
        rescore = rescore_at_reference(cfg, store, comps) if cfg.fidelity != "reference" else None
    except Exception as exc:
        try:
            if new and not store.read_metrics():
                store.remove()
            else:
                store.write_status("failed", error=f"{type(exc).__name__}: {exc}")
        except OSError as also:  # a full disk: the first error is the one to tell
            log.warning("the run's status was not recorded: %s", also)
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
    from gaitlab.formats.gait import load_gait
    from gaitlab.runs.store import BEST_GAIT

    _, registry = get_plugin_manager()
    key = score_key(cfg.backend, cfg.fidelity)
    backend_cls = registry.get("backend", cfg.backend)
    be_cfg = comps.executor.backend_config(backend_cls, run_backend_config(cfg, registry, "reference"))
    spec = dataclasses.replace(episode_spec(cfg, registry, be_cfg), early_stop=False, measures=())
    top = store.read_top_gaits()
    best_file = store.path / BEST_GAIT
    best = load_gait(best_file) if best_file.is_file() else None
    ep = build_episode(spec, registry, intact=comps.intact)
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
        store.write_top_gaits(top)
    out = {"fidelity": cfg.fidelity, "best": None, "top": [[g["scores"].get(key), g["scores"][cfg.backend]] for g in top]}
    if best is not None:
        best.scores[cfg.backend] = scores[-1]
        store.save_best(best)
        out["best"] = {"search": best.scores.get(key), "reference": scores[-1]}
    return out


def resume_run(path: str | Path, progress: ProgressFn | None = None, batch_progress: BatchProgressFn | None = None,
               generations: int | None = None, advice: AdviceFn = resume_advice, **overrides: Any) -> RunResult:
    """Continue a run from its last checkpoint; ends as if it had never stopped.

    ``generations``: a new total (a run extended from 20 to 40 generations ends as a 40-generation run
    would); written to config.json once everything is built and the checkpoint has loaded, right before the
    first new generation (a resume that fails before that, e.g. because the plugin that made the run is not
    installed, leaves config.json as it was). ``overrides``: RunConfig fields that do not change a score
    (``max_memory``, ``max_batch_time``) set for this process only (config.json keeps the run's own).

    A run whose plugins resolve its options to other values than it recorded (a default changed since it was
    made) is refused in one line (:func:`gaitlab.runs.resolved.check_resolved`), ending with ``advice(diffs,
    version)``, what to do; one made before gaitlab recorded them resumes with a warning."""
    store = RunStore(path)
    cfg = RunConfig.from_dict(store.read_config())
    unknown = set(overrides) - RESUME_OVERRIDES
    if unknown:
        raise ConfigError(f"resume cannot change {', '.join(sorted(unknown))}; only generations, "
                          f"{', '.join(sorted(RESUME_OVERRIDES))}")
    store.check_no_pickle()  # before any plugin code runs
    store.lock()  # one process per run folder
    try:
        extended = None
        if generations is not None and generations != cfg.generations:
            extended = dataclasses.replace(cfg, generations=generations)  # validated by RunConfig
            cfg = extended
        cfg = dataclasses.replace(cfg, **{k: v for k, v in overrides.items() if v is not None})
        return _resume_locked(store, cfg, progress, batch_progress, extended, advice)
    finally:
        store.close()


#: RunConfig fields ``resume`` may change (budgets: they never change a score).
RESUME_OVERRIDES = frozenset({"max_memory", "max_batch_time"})


def _resume_locked(store: RunStore, cfg: RunConfig, progress: ProgressFn | None,
                   batch_progress: BatchProgressFn | None = None, extended: RunConfig | None = None,
                   advice: AdviceFn = resume_advice) -> RunResult:
    """The resume of a locked folder; ``extended``: the run's own config with a new total of generations, written
    to config.json just before the first new generation runs."""
    pm, registry = get_plugin_manager()
    check_resolved(store, cfg, registry, advice)  # the plugins' defaults it was made with
    state = store.load_checkpoint()  # a damaged checkpoint or record is refused before anything is built
    done = state.get("generation") if state is not None else 0
    if isinstance(done, int) and not isinstance(done, bool) and done >= 0:
        store.check_records(done, search_key(cfg))  # the search's scores
    comps = _build_checked(cfg, registry)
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
        if extended is not None:
            store.rewrite_config(extended.to_dict())
        store.truncate_metrics(optimizer.generation)
        store.truncate_evaluations(optimizer.generation)
        store.clear_status()
        return _run_to_end(cfg, store, comps, optimizer, pm, progress, best_duration, new=False,
                           best_variants=best_variants if state is not None else None)
    finally:
        comps.close()
