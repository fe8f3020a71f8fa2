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
                 fidelity: str = "draft", progress=None):
    """Score the ``top`` best elites of ``bmap`` under each damage -> PriorSet.

    Args:
        bmap: the BehaviourMap. damages: (label, defect specs) pairs (:func:`training_damages`).
        top: how many elites (the best by intact score; all if the map has fewer).
        backend, fidelity: the engine and its fidelity profile the damages are played on.
        progress: optional callable({"done", "total", "damage"}) after each batch.
    """
    from gaitlab.engine.registry import get_registry
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.runs.build import build_components
    from gaitlab.runs.store import versions

    if int(top) < 1:
        raise ConfigError(f"priors: top must be >= 1, got {top}")
    rows = np.argsort(-bmap.objectives, kind="stable")[: int(top)]
    params = bmap.solutions[rows]
    registry = get_registry()
    base = RunConfig(backend=backend, fidelity=fidelity, controller=bmap.controller,
                     controller_config=dict(bmap.controller_config), fitness=bmap.fitness,
                     fitness_config=dict(bmap.fitness_config), robot=bmap.robot, duration=bmap.duration,
                     control_dt=bmap.control_dt, executor="auto")
    total = len(damages) * len(rows)
    done = 0
    objectives = np.empty((len(damages), len(rows)))
    for k, (label, specs) in enumerate(damages):
        comps = build_components(dataclasses.replace(base, defects=tuple(specs)), registry)
        try:
            for lo in range(0, len(rows), CHUNK):
                objectives[k, lo:lo + CHUNK] = comps.evaluator(params[lo:lo + CHUNK], with_rollout=False).scores
                done += min(CHUNK, len(rows) - lo)
                if progress is not None:
                    progress({"done": done, "total": total, "damage": label})
        finally:
            comps.close()
    return PriorSet(rows=rows.astype(np.int64), objectives=objectives, labels=tuple(label for label, _ in damages),
                    damages=tuple(specs for _, specs in damages), map_digest=bmap.digest(),
                    backend=backend if fidelity == "reference" else f"{backend}@{fidelity}",
                    versions=versions())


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
