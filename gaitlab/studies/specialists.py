"""``gaitlab priors evolve``: specialists for a prior set, each evolved on one of its training damages.

A prior set (:mod:`gaitlab.studies.priors`) re-ranks the map's elites under training damages; it cannot hold a
gait the map does not. This adds, for each training damage, the best gait of a search on that damage itself:
``map-ga`` (a (mu + lambda) GA with Gaussian mutation, :mod:`gaitlab.optimizers.map_ga`) started from the
``top`` elites that walk furthest under it (their scores in the prior set), noise-free, on the map's episode,
on the prior set's engine and fidelity or on the engines given as ``backend`` (``mujoco@fine,pybullet``: each
gait scored at its worst over them, so that no specialist owes its score to one engine's contacts). Each
specialist is then scored like the map's elites: under every training damage (its priors there) on the engines
its search ran on (or those of ``score_backend``), and on the intact robot as the map scored its elites (on its
engines, combined by its aggregate: an honest map's worst over them), where its behaviour descriptor (the map's
measure) places it among the candidates of ``ite``.

The searches see the training damages only, never a damage a benchmark tests: a prior set trained on shortened
legs stays trained on shortened legs. Each search is an ordinary run folder under ``work`` (one per damage,
named after it): an interrupted build started again goes on from where it stopped (``gaitlab resume``
semantics), and a finished search is read back, not run again. With ``mirror``, the mirror image of each
specialist joins as a specialist of the mirror damage (its search's damage recorded as its source, so that
leave-one-out drops it with either).

``gaitlab priors descriptors`` (:func:`add_descriptors`) plays a prior set's elites and specialists again under its
damages, on the engines of their scores, to add the behaviour descriptors of those episodes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.runs.config import RunConfig

#: The search of each damage: map-ga from the prior set's best elites there, without re-scoring the parents
#: (the episodes are noise-free, so a parent's score is its score) or jittering the episode length.
SEARCH_OPTIONS = {"rescore": False, "tmax_jitter": False}
#: The packages whose versions the prior set's scores and the specialists' must share.
ENGINE_PACKAGES = ("mujoco", "dm-control", "pybullet", "drake", "numpy")


def folder_name(label: str) -> str:
    """A training damage's label as a folder name (``shortened:FR+RL`` -> ``shortened_FR+RL``)."""
    return "".join(c if c.isalnum() or c in "+-." else "_" for c in label)


def engine_of(priors) -> tuple[str, str]:
    """(engine, fidelity profile) of a prior set's ``backend`` (``mujoco@fine`` -> ``("mujoco", "fine")``)."""
    engine, _, fidelity = priors.backend.partition("@")
    return engine, fidelity or "reference"


def search_engines(priors, backend: str | None) -> dict:
    """The RunConfig fields of the searches' and the damaged scores' engines: the prior set's engine and fidelity
    without ``backend``; with it, those engine entries (``mujoco@fine,pybullet``) at their worst."""
    if not backend:
        engine, fidelity = engine_of(priors)
        return {"backend": engine, "fidelity": fidelity}
    return {"backend": backend, "fidelity": "reference", "aggregate": "min"}


def search_config(bmap, priors, k: int, seed_map: str | Path, top: int, pop: int, generations: int,
                  seed: int, backend: str | None = None) -> RunConfig:
    """The RunConfig of the search on the prior set's ``k``-th training damage: ``map-ga`` from the ``top``
    elites of ``seed_map`` (all screened), ``pop`` parents, ``generations`` generations on the map's episode
    with the damage's defects, on the prior set's engine and fidelity or ``backend`` (:func:`search_engines`)."""
    opts = {"map": str(seed_map), "screen": int(top), "pop_size": int(pop), **SEARCH_OPTIONS}
    return RunConfig(optimizer="map-ga", optimizer_config=opts, controller=bmap.controller,
                     controller_config=dict(bmap.controller_config), fitness=bmap.fitness,
                     fitness_config=dict(bmap.fitness_config), robot=bmap.robot,
                     defects=tuple(dict(d) for d in priors.damages[k]), duration=bmap.duration,
                     control_dt=bmap.control_dt, generations=int(generations), seed=int(seed), early_stop=True,
                     **search_engines(priors, backend))


def seed_rows(priors, k: int, top: int) -> np.ndarray:
    """(top,) map rows of the elites that walk furthest under the ``k``-th training damage, best first."""
    m = len(priors.rows)
    return priors.rows[np.argsort(-priors.objectives[k, :m], kind="stable")[: int(top)]]


def search_damage(bmap, priors, k: int, work: Path, top: int, pop: int, generations: int, seed: int,
                  backend: str | None = None) -> np.ndarray:
    """Run (or continue, or read back) the search on the ``k``-th training damage in ``work`` -> (P,) its best
    gait."""
    from gaitlab.formats.gait import load_gait
    from gaitlab.optimizers.maps import load_map, subset_map_file
    from gaitlab.runs.lifecycle import resume_run, start_run

    name = folder_name(priors.labels[k])
    seed_map = work / f"seed-{name}.npz"
    rows = seed_rows(priors, k, top)
    if not seed_map.is_file():
        subset_map_file(bmap.source, seed_map, rows)
    elif load_map(seed_map).pruned.get("rows") != sorted(int(r) for r in rows):
        raise ConfigError(f"priors evolve: {str(seed_map)!r} holds other elites than this prior set's best under "
                          f"{priors.labels[k]}: the work folder was made for another prior set or --top")
    folder = work / name
    cfg = search_config(bmap, priors, k, seed_map, top, pop, generations, seed, backend)
    if (folder / "config.json").is_file():
        from gaitlab.runs.store import RunStore

        done = RunConfig.from_dict(RunStore(folder).read_config())
        if (done.backend, done.fidelity) != (cfg.backend, cfg.fidelity):
            raise ConfigError(f"priors evolve: {str(folder)!r} searched on {done.backend} ({done.fidelity}), not "
                              f"{cfg.backend} ({cfg.fidelity}): use another work folder")
        resume_run(folder, generations=cfg.generations)
    else:
        start_run(cfg, out=folder)
    return np.asarray(load_gait(folder / "best_gait.json").params, dtype=float)


def score_gaits(bmap, priors, gaits: np.ndarray, backend: str | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The specialists scored as the map's elites are: (K, E) under each training damage on the engines of
    their searches (:func:`search_engines`) [m] and (K, E, D) their behaviour descriptors there (the map's
    measure), (E,) on the intact robot as the map scored its elites (its engines and aggregate) [m], and (E, D)
    their intact behaviour descriptors."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components
    from gaitlab.studies.priors import episode_config, score_damages

    base = episode_config(bmap, **search_engines(priors, backend))
    damaged, damaged_measures = score_damages(base, gaits, list(zip(priors.labels, priors.damages)))
    # intact as the map scored its elites: on its engine entries, combined by its aggregate (an honest map's
    # worst over them), the descriptor their mean
    intact_cfg = dataclasses.replace(base, backend=bmap.backend, fidelity="reference",
                                     aggregate=bmap.aggregate or base.aggregate)
    comps = build_components(intact_cfg, get_registry())
    try:
        result = comps.evaluator(gaits, with_rollout=False)
    finally:
        comps.close()
    return damaged, damaged_measures, np.asarray(result.scores, dtype=float), np.asarray(result.measures, dtype=float)


def mirror_images(bmap, priors, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mirror image of each specialist as a specialist of the mirror damage, for every specialist whose
    damage's mirror image is a training damage of ``priors`` too -> (E', P) gaits, (E',) the damages they are
    specialists of, (E',) the damages their searches ran on (indices into ``priors.labels``)."""
    from gaitlab.api.robot import mirror_columns, mirror_damage
    from gaitlab.engine.damage import canonical_spec
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components

    comps = build_components(RunConfig(controller=bmap.controller, controller_config=dict(bmap.controller_config),
                                       robot=bmap.robot, duration=bmap.control_dt, control_dt=bmap.control_dt),
                             get_registry())
    try:
        robot, names = comps.controller.robot, comps.controller.space.names
    finally:
        comps.close()
    cols = mirror_columns(names, robot)
    where = {frozenset(canonical_spec(dict(d)) for d in specs): k for k, specs in enumerate(priors.damages)}
    images, damages, sources = [], [], []
    for k, specs in enumerate(priors.damages):
        image = where.get(frozenset(canonical_spec(d) for d in mirror_damage(specs, robot)))
        if image is not None:  # a damage that is its own image gets a second specialist, its image
            images.append(gaits[k][cols])
            damages.append(image)
            sources.append(k)
    p = gaits.shape[1]
    return (np.asarray(images).reshape(-1, p), np.asarray(damages, dtype=np.int64),
            np.asarray(sources, dtype=np.int64))


def same_engine_versions(priors, command: str) -> dict:
    """The versions of gaitlab's packages here; ConfigError (naming ``command``) when ``priors`` was scored with
    other versions of an engine package (its scores would not be this machine's)."""
    from gaitlab.runs.store import versions

    now = versions()
    changed = [f"{k} {priors.versions[k]} -> {now[k]}" for k in ENGINE_PACKAGES
               if k in priors.versions and k in now and priors.versions[k] != now[k]]
    if changed:
        raise ConfigError(f"{command}: the prior set {priors.source!r} was scored with other engine versions "
                          f"({', '.join(changed)}): rebuild it with 'gaitlab priors build' first")
    return now


def add_descriptors(bmap, priors, progress=None, partial: str | Path | None = None):
    """``priors`` with the behaviour descriptors of its elites and specialists under each of its damages -> a
    PriorSet with ``damaged_measures`` (K, M + E, D).

    Every elite and specialist is played again under each damage on the engines its scores were made on (the prior
    set's; the specialists', where they were scored on others: ``evolved["score_backend"]``), with the map's
    measure. ``progress`` gets {"done", "total", "damage"} over all of them; ``partial``: as
    :func:`gaitlab.studies.priors.build_priors`'s (one file per group, ``partial.0`` and ``partial.1``). Raises
    ConfigError when the engine versions differ from the prior set's or, as soon as a damage is replayed, when a
    score differs from the recorded one (the descriptors would belong to other episodes)."""
    from gaitlab.studies.priors import build_key, episode_config, score_damages

    if priors.map_digest != bmap.digest():
        raise ConfigError(f"priors descriptors: the prior set {priors.source!r} was made for another map than "
                          f"{bmap.source!r}")
    if priors.evolved.get("robust"):
        raise ConfigError(f"priors descriptors: the specialists of {priors.source!r} are scored over servo offsets "
                          "('gaitlab priors robust'): add the descriptors to the set it was made from, then score it so")
    now = same_engine_versions(priors, "priors descriptors")
    damages = list(zip(priors.labels, priors.damages))
    engine, fidelity = engine_of(priors)
    groups = [(episode_config(bmap, backend=engine, fidelity=fidelity), bmap.solutions[priors.rows])]
    if priors.n_gaits:
        scored_on = priors.evolved.get("score_backend") or priors.backend
        fields = search_engines(priors, None if scored_on == priors.backend else scored_on)
        groups.append((episode_config(bmap, **fields), priors.gaits))
    measures = []
    total, offset, lo = sum(len(params) for _, params in groups) * len(damages), 0, 0
    for g, (base, params) in enumerate(groups):
        def step(rec, offset=offset):  # the episodes of every group: the elites', then the specialists'
            progress({"done": offset + rec["done"], "total": total, "damage": rec["damage"]})

        def check(k, scores, cols=slice(lo, lo + len(params))):
            worst = float(np.max(np.abs(scores - priors.objectives[k, cols])))
            if worst > 1e-9:
                raise ConfigError(f"priors descriptors: replayed on this machine, the scores of {priors.source!r} under "
                                  f"{priors.labels[k]} differ by up to {worst:.3g} m from its record: its descriptors "
                                  "would belong to other episodes")

        key = build_key(bmap, damages, np.arange(len(params)), f"{g}:{base.backend}", base.fidelity, now)
        measures.append(score_damages(base, params, damages, progress and step, partial and f"{partial}.{g}", key,
                                      expect=check)[1])
        offset += len(params) * len(damages)
        lo += len(params)
    return dataclasses.replace(priors, damaged_measures=np.concatenate(measures, axis=1))


def evolve_specialists(bmap, priors, work: str | Path, generations: int = 150, top: int = 16, pop: int = 8,
                       seed: int = 0, progress=None, mirror: bool = False, backend: str | None = None,
                       score_backend: str | None = None):
    """One specialist per training damage of ``priors`` (module docstring) -> a PriorSet with them.

    Args:
        bmap: the map the prior set was made for. priors: a PriorSet without specialists.
        work: the folder of the searches' run folders (and their seed maps).
        generations, top, pop, seed: each search's generations, the elites it starts from (all screened; a
            multiple of ``pop``), its parents and its seed.
        progress: optional callable({"done", "total", "damage"}) after each search.
        mirror: also add the mirror image of each specialist as a specialist of the mirror damage, where that
            is a training damage too (a left-right symmetric robot walks a gait's image as it walks the gait):
            two specialists per damage of a set closed under the mirror image. No search is added.
        backend: the engine entries of the searches and of the damaged scores, at their worst (``mujoco@fine,
            pybullet``); default: the prior set's engine and fidelity. Recorded as ``evolved["backend"]``.
        score_backend: the engine entries of the damaged scores alone, at their worst, where they differ from the
            searches' (searches on MuJoCo, their specialists scored on MuJoCo and PyBullet: a specialist that
            flips on one engine is not rated by the other). Recorded as ``evolved["score_backend"]``.
    """
    from gaitlab.optimizers.priors import PriorSet

    if priors.map_digest != bmap.digest():
        raise ConfigError(f"priors evolve: the prior set {priors.source!r} was made for another map than {bmap.source!r}")
    if priors.n_gaits:
        raise ConfigError(f"priors evolve: the prior set {priors.source!r} already holds {priors.n_gaits} specialists")
    if int(generations) < 1 or int(pop) < 1 or int(top) < int(pop) or int(top) % int(pop):
        raise ConfigError(f"priors evolve: generations and pop must be >= 1 and top a multiple of pop, got "
                          f"generations={generations}, top={top}, pop={pop}")
    now = same_engine_versions(priors, "priors evolve")
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    gaits = []
    for k, label in enumerate(priors.labels):
        gaits.append(search_damage(bmap, priors, k, work, top, pop, generations, seed, backend))
        if progress is not None:
            progress({"done": k + 1, "total": len(priors.labels), "damage": label})
    gaits = np.asarray(gaits)
    damages = sources = np.arange(len(priors.labels), dtype=np.int64)
    if mirror:
        images, image_damages, image_sources = mirror_images(bmap, priors, gaits)
        gaits = np.vstack([gaits, images])
        damages, sources = np.r_[damages, image_damages], np.r_[sources, image_sources]
    damaged, damaged_measures, intact, measures = score_gaits(bmap, priors, gaits, score_backend or backend)
    if priors.damaged_measures.size:  # the elites' descriptors under the damages, then the specialists'
        damaged_measures = np.concatenate([priors.damaged_measures, damaged_measures], axis=1)
    else:
        damaged_measures = np.zeros((0, 0, 0))
    return PriorSet(rows=priors.rows, objectives=np.hstack([priors.objectives, damaged]), labels=priors.labels,
                    damages=priors.damages, map_digest=priors.map_digest, backend=priors.backend,
                    versions={**now, **priors.versions}, gaits=gaits, gait_measures=measures,
                    gait_intact=intact, gait_damages=damages, gait_sources=sources, damaged_measures=damaged_measures,
                    evolved={"optimizer": "map-ga", "options": SEARCH_OPTIONS, "generations": int(generations),
                             "top": int(top), "pop": int(pop), "seed": int(seed), "mirror": bool(mirror),
                             "source": Path(priors.source).name, "backend": backend or priors.backend,
                             "score_backend": score_backend or backend or priors.backend})
