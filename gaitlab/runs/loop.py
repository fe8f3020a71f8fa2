"""The generation loop: ask, evaluate, tell, record, checkpoint; and the episodic learners' generation."""

from __future__ import annotations

import logging
import time

import numpy as np

from gaitlab.api.episodic import EpisodicLearner
from gaitlab.api.errors import ConfigError, short_repr
from gaitlab.api.faults import bad_value, plugin_code
from gaitlab.engine.executors import WorkerError
from gaitlab.engine.metrics import failure_flags
from gaitlab.engine.multi import search_key
from gaitlab.engine.registry import call_lifecycle
from gaitlab.engine.score_cache import ScoreCache
from gaitlab.formats.gait import Gait
from gaitlab.runs.build import Components
from gaitlab.runs.config import RunConfig, RunContext, RunResult
from gaitlab.runs.guarded import (
    _artifacts,
    _episode_duration,
    _generation_metrics,
    _state_dict,
    _stop_reasons,
)
from gaitlab.runs.store import RunStore

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


def _episodic_generation(cfg: RunConfig, comps: Components, optimizer):
    """One generation of an episodic learner: learn on the step interface, then score its greedy gait."""
    env = comps.env
    if env is None:
        if comps.evaluator.fault is not None:
            raise ConfigError(f"optimizer {cfg.optimizer!r} does not support mid-episode faults (fault-at)")
        session = comps.backend.session(comps.model)
        with plugin_code(optimizer):
            env = optimizer.make_env(session, comps.controller, cfg.control_dt, comps.backend.substeps(cfg.control_dt),
                                     cfg.duration, defects=comps.defects)
        comps.env = env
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


def _gait(cfg: RunConfig, store: RunStore, defects: list, params, scores: dict, duration: float,
          generation: int) -> Gait:
    """The gait file of (P,) ``params`` found by this run in ``generation``, scored ``scores`` (by key) on
    episodes of ``duration`` [s]: the one place the run's best gait and its top gaits are made."""
    return Gait(controller=cfg.controller, params=params, controller_config=cfg.controller_config, robot=cfg.robot,
                defects=list(defects), duration=float(duration), control_dt=cfg.control_dt, scores=scores,
                source={"run": str(store.path), "optimizer": cfg.optimizer, "seed": cfg.seed,
                        "generation": int(generation)})


def _loop(cfg: RunConfig, store: RunStore, comps: Components, optimizer, pm, progress,
          best_duration: float | None = None, best_variants: dict | None = None) -> RunResult:
    ctx = RunContext(store.path, cfg, store)
    best_duration = cfg.duration if best_duration is None else best_duration
    key = search_key(cfg)  # the search's score key, in every gait file and record of the run
    defect_specs = comps.defects.specs()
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
        flags = failure_flags(result.failures)
        record = {
            "generation": optimizer.generation - 1,
            "best_score": float(np.max(scores)),
            "mean_score": float(np.mean(scores)),
            "min_score": float(np.min(scores)),
            "best_so_far": float(optimizer.best_score),
            "evaluations": int(optimizer.evaluations),
            "flipped": int(flags["flipped"].sum()),
            "unstable": int(flags["unstable"].sum()),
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
            store.save_artifact(name, {**arrays, "run": cfg.to_dict(), "defect_specs": defect_specs})
        store.append_metrics(record)
        best_params, best_score = optimizer.best
        generation = record["generation"]
        if best_params is not None:
            store.save_best(_gait(cfg, store, defect_specs, best_params, {key: best_score, **best_variants},
                                  best_duration, generation))

        def top_gait(i: int, params=params, scores=scores, duration=duration, variants=result.variant_scores,
                     generation=generation) -> dict:
            row_scores = {key: float(scores[i]), **{k: float(v[i]) for k, v in (variants or {}).items()}}
            return _gait(cfg, store, defect_specs, params[i], row_scores, duration, generation).to_json()

        store.update_top_gaits(params, scores, key, top_gait)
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
