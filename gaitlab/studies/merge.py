"""``gaitlab priors merge``: one prior set from several made for the same map over the same elites.

Each prior set brings its training damages (one repertoire each in ``ite``) and its specialists. The merged set
holds every damage and every specialist of every set: the elites' scores under each damage and each set's own
specialists' are copied; the scores it lacks, each set's specialists under the other sets' damages, are played
on this machine on the engines the specialists were scored on, with their behaviour descriptors where the sets
hold them. The sets must agree on the map, the elites, the engine of the elites' scores, the engines of the
specialists' scores and the engine versions (this machine's too), and share no training damage: a merged set is
the set that one build over all the damages would have made.

A shortened leg keeps touching the ground while a lifted leg does not: merged, a set trained on shortened legs
and one trained on lifted legs give ``ite`` repertoires for both contact patterns, and both sets' specialists.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError


def scored_on(priors) -> str:
    """The engine entries a prior set's specialists were scored on (``evolved["score_backend"]``; the set's
    ``backend`` when not recorded)."""
    return str(priors.evolved.get("score_backend") or priors.evolved.get("backend") or priors.backend)


def check_mergeable(bmap, sets) -> None:
    """ConfigError (one line) unless ``sets`` (two or more PriorSets) can be merged for ``bmap`` (module
    docstring)."""
    from gaitlab.engine.damage import canonical_spec
    from gaitlab.studies.specialists import ENGINE_PACKAGES, same_engine_versions

    if len(sets) < 2:
        raise ConfigError(f"priors merge: give two or more prior sets, got {len(sets)}")
    first = sets[0]
    seen: dict = {}
    for ps in sets:
        name = Path(ps.source).name or "a prior set"
        if ps.map_digest != bmap.digest():
            raise ConfigError(f"priors merge: {name} was made for another map than {bmap.source!r}")
        if ps.rows.shape != first.rows.shape or not np.array_equal(ps.rows, first.rows):
            raise ConfigError(f"priors merge: {name} scores other elites of the map than {Path(first.source).name}")
        if ps.backend != first.backend:
            raise ConfigError(f"priors merge: {name} scored its elites on {ps.backend}, "
                              f"{Path(first.source).name} on {first.backend}")
        if ps.n_gaits and first.n_gaits and scored_on(ps) != scored_on(first):
            raise ConfigError(f"priors merge: {name} scored its specialists on {scored_on(ps)}, "
                              f"{Path(first.source).name} on {scored_on(first)}")
        if ps.evolved.get("robust"):
            raise ConfigError(f"priors merge: the specialists of {name} are scored over servo offsets ('gaitlab priors "
                              "robust'): merge the sets first, then score the merged set's specialists so")
        changed = [k for k in ENGINE_PACKAGES if k in ps.versions and k in first.versions
                   and ps.versions[k] != first.versions[k]]
        if changed:
            raise ConfigError(f"priors merge: {name} was scored with other versions of {', '.join(changed)} than "
                              f"{Path(first.source).name}")
        same_engine_versions(ps, "priors merge")
        if bool(ps.damaged_measures.size) != bool(first.damaged_measures.size):
            raise ConfigError(f"priors merge: {Path(first.source).name} and {name} do not both hold descriptors "
                              "(add them with 'gaitlab priors descriptors')")
        for label, specs in zip(ps.labels, ps.damages):
            key = frozenset(canonical_spec(dict(d)) for d in specs)
            if label in seen or key in seen:
                raise ConfigError(f"priors merge: the training damage {label} of {name} is in "
                                  f"{seen.get(label, seen.get(key))} too")
            seen[label] = seen[key] = name


def merge_priors(bmap, sets, progress=None, partial: str | Path | None = None):
    """Merge the PriorSets ``sets`` (module docstring) -> a PriorSet with K = sum of their K damages and
    E = sum of their E specialists (in the order of ``sets``).

    ``progress`` gets {"done", "total", "damage"} over the episodes played (each set's damages x the other sets'
    specialists); ``partial``: as :func:`gaitlab.studies.priors.build_priors`'s, one file per set
    (``partial.0``, ...), so that an interrupted merge started again goes on from the next damage."""
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.runs.store import versions
    from gaitlab.studies.priors import episode_config
    from gaitlab.studies.specialists import search_engines

    check_mergeable(bmap, sets)
    m = len(sets[0].rows)
    with_gaits = [ps for ps in sets if ps.n_gaits]
    engines = scored_on(with_gaits[0]) if with_gaits else sets[0].backend
    base = episode_config(bmap, **search_engines(sets[0], None if engines == sets[0].backend else engines))
    described = bool(sets[0].damaged_measures.size)
    total = sum(len(ps.labels) * (sum(q.n_gaits for q in sets) - ps.n_gaits) for ps in sets)
    done = 0
    objectives, measures = [], []
    for i, ps in enumerate(sets):
        others = [q for j, q in enumerate(sets) if j != i and q.n_gaits]
        played = _play(bmap, base, ps, others, progress, partial and f"{partial}.{i}", done, total)
        done += sum(q.n_gaits for q in others) * len(ps.labels)
        cols, descs, at = [ps.objectives[:, :m]], [ps.damaged_measures[:, :m]] if described else [], 0
        for j, q in enumerate(sets):  # the specialists in the order of the sets: own scores or played ones
            if j == i:
                cols.append(ps.objectives[:, m:])
                descs += [ps.damaged_measures[:, m:]] if described else []
            elif q.n_gaits:
                cols.append(played[0][:, at:at + q.n_gaits])
                descs += [played[1][:, at:at + q.n_gaits]] if described else []
                at += q.n_gaits
        objectives.append(np.hstack(cols))
        measures.append(np.concatenate(descs, axis=1) if described else None)
    offsets = np.cumsum([0] + [len(ps.labels) for ps in sets])[:-1]
    extra = {}
    if with_gaits:
        extra = dict(gaits=np.vstack([ps.gaits for ps in with_gaits]),
                     gait_measures=np.vstack([ps.gait_measures for ps in with_gaits]),
                     gait_intact=np.concatenate([ps.gait_intact for ps in with_gaits]),
                     gait_damages=np.concatenate([ps.gait_damages + o for ps, o in zip(sets, offsets) if ps.n_gaits]),
                     gait_sources=np.concatenate([ps.gait_sources + o for ps, o in zip(sets, offsets) if ps.n_gaits]),
                     evolved={"merged": [Path(ps.source).name for ps in sets],
                              "sets": [dict(ps.evolved) for ps in sets], "score_backend": engines})
    if described:
        extra["damaged_measures"] = np.concatenate(measures, axis=0)
    return PriorSet(rows=sets[0].rows, objectives=np.vstack(objectives),
                    labels=tuple(label for ps in sets for label in ps.labels),
                    damages=tuple(specs for ps in sets for specs in ps.damages), map_digest=sets[0].map_digest,
                    backend=sets[0].backend, versions={**versions(), **sets[0].versions}, **extra)


def _play(bmap, base, ps, others, progress, partial, done: int, total: int) -> tuple[np.ndarray, np.ndarray]:
    """The specialists of the sets ``others``, stacked in their order, under each damage of the set ``ps`` on
    ``base``'s engines -> (K, E') scores [m] and (K, E', D) descriptors ((K, 0) and (K, 0, 0) without any);
    ``progress`` counts on from ``done`` of ``total`` episodes."""
    from gaitlab.runs.store import versions
    from gaitlab.studies.priors import build_key, score_damages

    if not others:
        return np.zeros((len(ps.labels), 0)), np.zeros((len(ps.labels), 0, 0))
    params = np.vstack([q.gaits for q in others])
    damages = list(zip(ps.labels, ps.damages))

    def step(rec):
        progress({"done": done + rec["done"], "total": total, "damage": rec["damage"]})

    key = build_key(bmap, damages, np.arange(len(params)), f"merge:{base.backend}", base.fidelity, versions(), params)
    return score_damages(base, params, damages, progress and step, partial, key)
