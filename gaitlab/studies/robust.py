"""``gaitlab priors robust``: a prior set's specialists scored by their mean over servo calibration errors.

A specialist is the best gait of a search on one noise-free training damage: its score there is the search's
maximum, and a gait balanced on the exact joint angles it was evolved with may fall over once each servo is
off by a few hundredths of a radian, as every real servo (and every benchmark trial with ``noise``) is. This
plays each specialist under each training damage ``repeats`` times, each time with another fixed servo offset
(the ``noise`` defect, std ``std`` [rad], seeds ``SEED0 + r``: never a benchmark run's seed), on the engines of
its scores, and replaces its scores and descriptors by their means over the repeats. The map's elites keep
their noise-free scores: no search on the damage chose them, so their scores carry no search's optimism.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gaitlab.api.errors import ConfigError

#: The noise seed of the first repeat (the r-th uses SEED0 + r): far from the seeds 0, 1, ... of benchmark runs.
SEED0 = 10_000


def noise_specs(std: float, repeats: int) -> list[dict]:
    """The ``repeats`` servo offsets: ``noise`` defect specs with std ``std`` [rad] and seeds SEED0, SEED0 + 1, ..."""
    return [{"name": "noise", "std": float(std), "seed": SEED0 + r} for r in range(int(repeats))]


def robust_specialists(bmap, priors, std: float = 0.02, repeats: int = 5, progress=None, partial=None):
    """``priors`` with each specialist's scores (and descriptors, where it holds them) under each training damage
    replaced by their means over ``repeats`` servo offsets of std ``std`` [rad] (module docstring) -> PriorSet;
    the settings are recorded in ``evolved["robust"]``.

    ``progress`` gets {"done", "total", "damage"}; ``partial``: as :func:`gaitlab.studies.priors.build_priors`'s
    (the episodes of each finished damage and offset kept, so an interrupted run goes on from the next)."""
    from gaitlab.studies.merge import scored_on
    from gaitlab.studies.priors import build_key, episode_config, score_damages
    from gaitlab.studies.specialists import same_engine_versions, search_engines

    if not priors.n_gaits:
        raise ConfigError(f"priors robust: the prior set {priors.source!r} holds no specialists "
                          "(add them with 'gaitlab priors evolve')")
    if priors.evolved.get("robust"):
        raise ConfigError(f"priors robust: the specialists of {priors.source!r} are scored over servo offsets already")
    if priors.map_digest != bmap.digest():
        raise ConfigError(f"priors robust: the prior set {priors.source!r} was made for another map than {bmap.source!r}")
    if not 0 < float(std) <= 1 or int(repeats) < 1:
        raise ConfigError(f"priors robust: std must be in (0, 1] rad and repeats >= 1, got std={std}, "
                          f"repeats={repeats}")
    now = same_engine_versions(priors, "priors robust")
    engines = scored_on(priors)
    base = episode_config(bmap, **search_engines(priors, None if engines == priors.backend else engines))
    offsets = noise_specs(std, repeats)
    damages = [(f"{label} (offset {r + 1}/{len(offsets)})", tuple(specs) + (spec,))
               for label, specs in zip(priors.labels, priors.damages) for r, spec in enumerate(offsets)]
    key = build_key(bmap, damages, np.arange(priors.n_gaits), f"robust:{base.backend}", base.fidelity, now,
                    priors.gaits)
    scores, measures = score_damages(base, priors.gaits, damages, progress, partial, key)
    k, e, m = len(priors.labels), priors.n_gaits, len(priors.rows)
    objectives = priors.objectives.copy()
    objectives[:, m:] = scores.reshape(k, len(offsets), e).mean(axis=1)
    extra = {}
    if priors.damaged_measures.size:
        described = priors.damaged_measures.copy()
        described[:, m:] = measures.reshape(k, len(offsets), e, -1).mean(axis=1)
        extra["damaged_measures"] = described
    robust = {"noise": float(std), "repeats": int(repeats), "seeds": [s["seed"] for s in offsets], "statistic": "mean"}
    return dataclasses.replace(priors, objectives=objectives, evolved={**priors.evolved, "robust": robust}, **extra)
