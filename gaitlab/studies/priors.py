"""``gaitlab priors build``: score a map's best elites under training damages (damage-aware IT&E priors).

The result is a :class:`gaitlab.optimizers.priors.PriorSet` file that ``ite:priors=FILE`` adapts from. Each
training damage is played on the map's episode (robot, controller and options, duration, control period),
on one engine at one fidelity profile, every elite once: ``top`` elites x K damages episodes in all.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.runs.config import RunConfig

#: Elites scored per batch (one progress step).
CHUNK = 250
#: Largest share of a damage's episodes that may diverge (flagged unstable) before the build is refused: a
#: diverged episode is the engine's failure, not the gait's, and would enter the prior as a flipped robot.
MAX_UNSTABLE = 0.01


def training_damages(names: list[str]) -> list[tuple[str, tuple[dict, ...]]]:
    """(label, defect specs) of every scenario or family member named in ``names``."""
    from gaitlab.engine.scenarios import expand

    out = []
    for name in names:
        for scen in expand(name):
            out.append((scen.name, tuple(dict(d) for d in scen.defects)))
    if not out:
        raise ConfigError("priors: no training damage given")
    labels = [label for label, _ in out]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"priors: a training damage is named twice in {names}")
    return out


def build_priors(bmap, damages: list[tuple[str, tuple[dict, ...]]], top: int, backend: str = "mujoco",
                 fidelity: str = "fine", progress=None, partial: str | Path | None = None):
    """Score the ``top`` best elites of ``bmap`` under each damage -> PriorSet (with their descriptors there).

    Args:
        bmap: the BehaviourMap. damages: (label, defect specs) pairs (:func:`training_damages`).
        top: how many elites (the best by intact score; all if the map has fewer).
        backend, fidelity: the engine and its fidelity profile the damages are played on (default: MuJoCo at
            1 ms, the step MuJoCo integrates legs shortened to 30 % with at any coarser step too).
        progress: optional callable({"done", "total", "damage"}) after each batch.
            Raises ConfigError when more than :data:`MAX_UNSTABLE` of a damage's episodes diverge on the engine
            at that fidelity (the damages finished before it stay in ``partial``).
        partial: optional file where the scores of each finished damage are kept (an ``.npz`` of plain arrays),
            so that a build interrupted and started again with the same arguments and engine versions goes on
            from the next damage; a file made for another build is ignored and overwritten.
    """
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.runs.store import versions

    if int(top) < 1:
        raise ConfigError(f"priors: top must be >= 1, got {top}")
    rows = np.argsort(-bmap.objectives, kind="stable")[: int(top)]
    base = episode_config(bmap, backend=backend, fidelity=fidelity)
    key = build_key(bmap, damages, rows, backend, fidelity, versions())
    objectives, measures = score_damages(base, bmap.solutions[rows], damages, progress, partial, key)
    return PriorSet(rows=rows.astype(np.int64), objectives=objectives, labels=tuple(label for label, _ in damages),
                    damages=tuple(specs for _, specs in damages), map_digest=bmap.digest(),
                    backend=backend if fidelity == "reference" else f"{backend}@{fidelity}",
                    versions=versions(), damaged_measures=measures)


def episode_config(bmap, **engine) -> RunConfig:
    """The RunConfig of the map's episode (robot, controller and options, fitness, duration, control period),
    measuring the map's descriptor, on the engine fields ``engine`` (``backend``, ``fidelity``, ...)."""
    return RunConfig(controller=bmap.controller, controller_config=dict(bmap.controller_config), fitness=bmap.fitness,
                     fitness_config=dict(bmap.fitness_config), robot=bmap.robot, duration=bmap.duration,
                     control_dt=bmap.control_dt, executor="auto", measures=(bmap.measure,), **engine)


def score_damages(base: RunConfig, params: np.ndarray, damages, progress=None, partial: str | Path | None = None,
                  key: str = "", expect=None) -> tuple[np.ndarray, np.ndarray]:
    """Play the (n, P) gaits ``params`` under each of the K (label, defect specs) ``damages`` on ``base``'s engine
    -> (K, n) scores [fitness units] and (K, n, D) their behaviour descriptors (``base``'s measures).

    ``progress`` gets {"done", "total", "damage"} after each batch of :data:`CHUNK`; with ``partial``, each finished
    damage is kept there under ``key`` and a call with the same key goes on from the next one. Raises
    ConfigError when more than :data:`MAX_UNSTABLE` of a damage's episodes diverge. ``expect``: optional
    callable(k, (n,) scores) called as each damage finishes (e.g. to refuse scores that differ from a record)."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components

    n = len(params)
    total = len(damages) * n
    objectives = np.empty((len(damages), n))
    measures = None
    finished = _read_partial(partial, key) if partial is not None else None
    if finished is None or finished[0].ndim != 2 or finished[0].shape[1] != n or len(finished[0]) > len(damages):
        finished = (np.empty((0, n)), None)
    done_k = len(finished[0])
    if done_k:
        objectives[:done_k] = finished[0]
        measures = np.empty((len(damages), n, finished[1].shape[2]))
        measures[:done_k] = finished[1]
    done = done_k * n
    registry = get_registry()
    for k, (label, specs) in enumerate(damages):
        if k < done_k:
            continue
        comps = build_components(dataclasses.replace(base, defects=tuple(dict(d) for d in specs)), registry)
        diverged = 0
        try:
            for lo in range(0, n, CHUNK):
                result = comps.evaluator(params[lo:lo + CHUNK], with_rollout=False)
                if measures is None:
                    measures = np.empty((len(damages), n, result.measures.shape[1]))
                objectives[k, lo:lo + CHUNK] = result.scores
                measures[k, lo:lo + CHUNK] = result.measures
                diverged += sum(f == "unstable" for f in result.failures)
                done += min(CHUNK, n - lo)
                if progress is not None:
                    progress({"done": done, "total": total, "damage": label})
        finally:
            comps.close()
        if diverged > MAX_UNSTABLE * n:
            raise ConfigError(
                f"priors: the simulation diverged in {diverged} of {n} episodes under {label} on {base.backend} "
                f"at the {base.fidelity!r} fidelity (a diverged episode is the engine's failure, not the gait's, and "
                "would enter the prior as a flipped robot): build at a smaller step, e.g. --fidelity fine")
        if expect is not None:
            expect(k, objectives[k])
        if partial is not None:
            _write_partial(partial, key, objectives[: k + 1], measures[: k + 1])
    return objectives, measures


def build_key(bmap, damages, rows, backend, fidelity, engine_versions, gaits: np.ndarray | None = None) -> str:
    """SHA-256 of what a prior build's scores depend on: the map, the damages, the elites, the engine, its
    fidelity and the versions; with ``gaits`` ((n, P) gaits that are not the map's elites), those too."""
    import hashlib
    import json

    fields = {"map": bmap.digest(), "damages": [[label, list(specs)] for label, specs in damages],
              "rows": [int(r) for r in rows], "backend": backend, "fidelity": fidelity, "versions": engine_versions}
    if gaits is not None:
        fields["gaits"] = hashlib.sha256(np.ascontiguousarray(gaits, dtype=float).tobytes()).hexdigest()
    text = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _read_partial(path: str | Path, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(k, n) scores and (k, n, D) descriptors of the first k damages a build with ``key`` finished, from
    ``path``; None when the file is missing, unreadable or made for another build."""
    from gaitlab.formats.artifacts import load_npz

    try:
        d = load_npz(path)
        if d.get("key") == key:
            return np.asarray(d["objectives"], dtype=float), np.asarray(d["measures"], dtype=float)
    except (ConfigError, OSError, KeyError, ValueError):
        pass
    return None


def _write_partial(path: str | Path, key: str, objectives: np.ndarray, measures: np.ndarray) -> None:
    """Keep the scores and descriptors of the damages finished so far (atomically)."""
    from gaitlab.formats.artifacts import dump_npz
    from gaitlab.formats.atomic import write_bytes_atomic

    write_bytes_atomic(Path(path), dump_npz({"key": key, "objectives": np.asarray(objectives, dtype=float),
                                               "measures": np.asarray(measures, dtype=float)}))


def describe(priors, bmap) -> dict[str, Any]:
    """Per damage: the median share of the elites' intact score they keep, and the rank correlation of
    damaged and intact scores (Spearman) - how much the damage reshuffles the map."""
    intact = bmap.objectives[priors.rows]
    out = {}
    for label, obj in zip(priors.labels, priors.objectives):
        ranks = [np.argsort(np.argsort(v)) for v in (intact, obj)]
        rho = float(np.corrcoef(*ranks)[0, 1]) if len(intact) > 1 else float("nan")
        kept = np.maximum(obj, 0.0) / np.where(intact > 0, intact, np.nan)  # a flip walked nowhere: 0 m
        out[label] = {"median_share": float(np.nanmedian(kept)) if np.isfinite(kept).any() else float("nan"),
                      "best": float(obj.max()), "spearman_intact": rho}
    return out


def write_priors_file(priors, out: str | Path) -> Path:
    """Write the prior set (see :func:`gaitlab.optimizers.priors.write_priors`)."""
    from gaitlab.optimizers.priors import write_priors

    return write_priors(out, priors)
