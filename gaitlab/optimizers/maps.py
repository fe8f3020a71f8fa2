"""Behaviour-performance maps on disk: what ``map-elites`` builds and ``ite`` adapts from.

A map is an ``.npz`` written by the run store (``<run>/map.npz``, see
:meth:`gaitlab.optimizers.map_elites.MapElites.artifacts`) and read here without pickle. It records,
besides the elites, the episode it was built on (robot, controller and its options, duration, control
period, backend), so that trials on a damaged robot play the map's gaits the way they were measured.

The default map for the default hexapod ships with gaitlab (:data:`DEFAULT_MAP`); ``gaitlab adapt`` and
``ite`` load it when no map is given. It is ``hexapod-sincos-grown``: every elite scored on MuJoCo at
1, 2 and 5 ms and on PyBullet, at its worst, and the map closed under the robot's left-right mirror image
(docs/benchmarks.md); ``hexapod-sincos-symmetric`` is the same recipe on a shorter build, and
``hexapod-sincos-duty`` the map scored on MuJoCo alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError

#: File name of the shipped map (package data in ``gaitlab/data/maps``).
DEFAULT_MAP = "hexapod-sincos-grown.npz"


@dataclass(frozen=True, eq=False)
class BehaviourMap:
    """A MAP-Elites archive as data.

    Attributes:
        solutions: (N, P) the elites' parameter vectors (gaits of ``controller``).
        objectives: (N,) their scores on the intact robot [fitness units, m for ``distance``].
        measures: (N, M) their behaviour descriptors (per-leg duty factors for ``duty-factor``).
        index: (N,) their cell indices in the grid.
        bins: (M,) cells per dimension; ranges: (M, 2) the grid's bounds.
        measure: the measure spec the map is laid over.
        controller, controller_config, robot, duration [s], control_dt [s], backend, fitness, fitness_config:
            the episode the elites were scored in.
        curves: coverage / QD-score / best per generation (arrays keyed ``evaluations``, ``coverage``,
            ``qd_score``, ``best``).
        source: where it came from (a path).
        pruned: for a map written by :func:`prune_map_file`, the pruning (``min_objective`` [m], ``kept``,
            ``of``: elites before, ``source_digest``); empty otherwise. The curves are the unpruned build's.
        versions: the versions of gaitlab and the engines the elites were scored with (by package name;
            empty for a map that does not record them).
        aggregate: how an elite's scores on several engines combined (``min``: its worst), "" for one engine.
    """

    solutions: np.ndarray
    objectives: np.ndarray
    measures: np.ndarray
    index: np.ndarray
    bins: tuple[int, ...]
    ranges: np.ndarray
    measure: str = "duty-factor"
    controller: str = "sincos"
    controller_config: dict = field(default_factory=dict)
    robot: str = "hexapod"
    duration: float = 5.0
    control_dt: float = 0.01
    backend: str = "mujoco"
    fitness: str = "distance"
    fitness_config: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    source: str = ""
    pruned: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    aggregate: str = ""

    @property
    def engines(self) -> tuple[str, ...]:
        """The engine entries each elite was scored on (``("mujoco", "mujoco@fine", "pybullet")``)."""
        return tuple(e.strip() for e in self.backend.split(","))

    @property
    def trial_backend(self) -> str:
        """The engine ``ite`` and ``gaitlab adapt`` play this map's gaits on by default: the first it was
        scored on (a map scored at its worst over several engines is played on one)."""
        from gaitlab.engine.multi import parse_backends

        return parse_backends(self.backend)[0]

    @property
    def size(self) -> int:
        """N, the number of elites."""
        return int(self.objectives.shape[0])

    @property
    def cells(self) -> int:
        """Cells of the grid."""
        return int(np.prod(self.bins)) if len(self.bins) else 0

    @property
    def coverage(self) -> float:
        """Share of the grid's cells holding an elite."""
        return self.size / self.cells if self.cells else 0.0

    def best(self) -> int:
        """Row of the best elite."""
        return int(np.argmax(self.objectives))

    def digest(self) -> str:
        """A digest of the elites (cells, gaits, scores, descriptors): which map a checkpoint was made with."""
        import hashlib

        h = hashlib.sha1()
        for a in (self.index, self.solutions, self.objectives, self.measures):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


def default_map_path() -> Path:
    """Path of the map shipped for the default hexapod."""
    return Path(str(resources.files("gaitlab") / "data" / "maps" / DEFAULT_MAP))


def shipped_maps() -> dict[str, Path]:
    """The maps shipped with gaitlab: name (file name without ``.npz``) -> path."""
    folder = default_map_path().parent
    return {p.stem: p for p in sorted(folder.glob("*.npz"))}


def map_label(source: str | Path) -> str:
    """How a map is named in summaries and messages: a shipped map by its name (``hexapod-sincos-duty``), any
    other by its path, so that a published summary names no folder of the machine that made it."""
    p = Path(source)
    shipped = shipped_maps().get(p.stem)
    try:
        if shipped is not None and p.resolve() == shipped.resolve():
            return p.stem
    except OSError:
        pass
    return str(source)


def resolve_map_path(path: str | Path | None) -> Path:
    """The file of a map spec: ``None`` or ``""``: the default shipped map; a run folder: its ``map.npz``;
    a path that does not exist but is the name of a shipped map (``hexapod-sincos-duty``, with or without
    ``.npz``): that map."""
    if not path:
        return default_map_path()
    p = Path(path)
    if p.is_dir():
        return p / "map.npz"
    if not p.exists() and p.parent == Path("."):
        shipped = shipped_maps()
        name = p.name[:-4] if p.name.endswith(".npz") else p.name
        if name in shipped:
            return shipped[name]
    return p


def load_map(path: str | Path | None = None) -> BehaviourMap:
    """Read a map (``None`` or ``""``: the default shipped one; the name of a shipped map; a file; a run
    folder, which reads its ``map.npz``: see :func:`resolve_map_path`).

    Raises ConfigError, in one line, for a missing, damaged or pickled file.
    """
    from gaitlab.formats.artifacts import load_npz

    p = resolve_map_path(path)
    if not p.is_file():
        hint = (" (build one with 'gaitlab run --optimizer map-elites'; shipped maps: "
                f"{', '.join(shipped_maps()) or 'none'})")
        raise ConfigError(f"map {str(p)!r} does not exist{hint}")
    d = load_npz(p)
    try:
        if d.get("schema") != "gaitlab.map/1":
            raise KeyError("schema")
        run: dict[str, Any] = d.get("run") or {}
        sol = np.asarray(d["solution"], dtype=float)
        obj = np.asarray(d["objective"], dtype=float)
        mea = np.asarray(d["measures"], dtype=float)
        idx = np.asarray(d["index"], dtype=np.int64)
        if sol.ndim != 2 or obj.shape != (sol.shape[0],) or mea.shape[0] != sol.shape[0] or idx.shape != obj.shape:
            raise ValueError("inconsistent shapes")
        n_dims = len(d["bins"])
        mea = mea.reshape(sol.shape[0], n_dims)
        curves = {k[len("curve_"):]: np.asarray(v) for k, v in d.items() if k.startswith("curve_")}
        return BehaviourMap(
            solutions=sol, objectives=obj, measures=mea, index=idx,
            bins=tuple(int(b) for b in d["bins"]), ranges=np.asarray(d["ranges"], dtype=float).reshape(-1, 2),
            measure=str(d.get("measure", "duty-factor")), controller=str(run.get("controller", "sincos")),
            controller_config=dict(run.get("controller_config") or {}), robot=str(run.get("robot", "hexapod")),
            duration=float(run.get("duration", 5.0)), control_dt=float(run.get("control_dt", 0.01)),
            backend=str(run.get("backend", "mujoco")), fitness=str(run.get("fitness", "distance")),
            fitness_config=dict(run.get("fitness_config") or {}), curves=curves, source=str(p),
            pruned=dict(d.get("pruned") or {}),
            versions=dict(d.get("versions") or (_run_versions(p.parent) if p.name == "map.npz" else {})),
            aggregate=str(run.get("aggregate", "")) if "," in str(run.get("backend", "")) else "")
    except (KeyError, ValueError, TypeError) as exc:
        raise ConfigError(f"{str(p)!r} is not a gaitlab map ({type(exc).__name__}: {exc})") from None


#: Entries of a map file with one row per elite (pruning keeps their rows together).
_PER_ELITE = ("index", "solution", "objective", "measures")


def prune_map_file(src: str | Path, dst: str | Path, min_objective: float) -> tuple[int, int]:
    """Write to ``dst`` a compressed copy of the map ``src`` (a map file or a run folder) that keeps only
    the elites scoring at least ``min_objective`` [fitness units, m for ``distance``] on the intact robot.

    The kept elites are byte-identical (gaits, scores, descriptors, cells), so they replay exactly as
    measured; the curves and the episode record are copied, and the file records the pruning (threshold,
    elites before and after, the source map's digest) under ``pruned``. Returns (elites kept, elites in
    ``src``). Raises ConfigError when ``src`` is not a map or no elite would be kept.
    """
    source = load_map(src)  # validates the file
    keep = source.objectives >= float(min_objective)
    if not keep.any():
        raise ConfigError(f"no elite of {source.source!r} scores >= {min_objective} (best {source.objectives.max():.3f})")
    _write_subset(src, source, keep, dst, {"min_objective": float(min_objective)})
    return int(keep.sum()), source.size


def subset_map_file(src: str | Path, dst: str | Path, rows) -> int:
    """Write to ``dst`` a compressed copy of the map ``src`` that keeps only its elites ``rows`` (indices into
    the map's order; duplicates count once), byte-identical as :func:`prune_map_file` keeps them; the file
    records the rows under ``pruned``. Returns the elites kept. Raises ConfigError for no row or one outside
    the map."""
    source = load_map(src)
    rows = np.unique(np.asarray(rows, dtype=int))
    if rows.size == 0 or rows.min() < 0 or rows.max() >= source.size:
        raise ConfigError(f"rows of {source.source!r} must be within 0..{source.size - 1}, got {rows.size} rows "
                          f"in {rows.min() if rows.size else '-'}..{rows.max() if rows.size else '-'}")
    keep = np.zeros(source.size, dtype=bool)
    keep[rows] = True
    _write_subset(src, source, keep, dst, {"rows": [int(r) for r in rows]})
    return int(rows.size)


def _write_subset(src: str | Path, source: BehaviourMap, keep: np.ndarray, dst: str | Path, record: dict) -> None:
    """The elites of ``source`` (loaded from ``src``) where the (N,) mask ``keep`` holds, written to ``dst``."""
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.formats.atomic import write_bytes_atomic

    raw = load_npz(source.source)
    out = {k: (np.asarray(v)[keep] if k in _PER_ELITE else v) for k, v in raw.items()}
    out["pruned"] = {**record, "kept": int(keep.sum()), "of": source.size, "source_digest": source.digest()}
    if not out.get("versions") and Path(src).is_dir():  # a run folder records them in its config.json
        out["versions"] = _run_versions(Path(src))
    write_bytes_atomic(dst, dump_npz(out, compress=True))


def _run_versions(folder: Path) -> dict:
    """The engine versions a run folder's ``config.json`` records (empty if none)."""
    import json

    try:
        return dict(json.loads((folder / "config.json").read_text(encoding="utf-8")).get("versions") or {})
    except (OSError, ValueError, AttributeError):
        return {}


#: What two maps must share to be merged: the episode their elites were scored in, and the grid.
_SAME_EPISODE = ("measure", "controller", "controller_config", "robot", "duration", "control_dt", "backend",
                 "fitness", "fitness_config", "bins")


def merge_map_files(sources: list[str | Path], dst: str | Path, best_per_cell: bool = False) -> int:
    """Write to ``dst`` one map holding every elite of ``sources`` (map files, run folders or shipped maps'
    names), which must share their episode and grid (controller and options, robot, duration, control
    period, backend, fitness, measure, bins and ranges): a union of repertoires, where a cell may hold one
    elite per source. IT&E's GP then spans all of them, each elite with its own intact score as prior mean.

    The elites are copied byte for byte, in source order; the first source's curves and episode record
    are kept (not its ``pruned`` or ``safety`` record, which need not hold for the others), and the file
    records the merge under ``merged`` (each source's path, digest and size).

    With ``best_per_cell`` each cell keeps only its best elite over the sources (the first source's on a
    tie), as one map-elites archive would: the merge of a map with a build that re-scored other gaits on
    the same engines (its mirror images, ``benchmarks/map_mirror.py``). The elites are then in cell order.
    Returns the number of elites written. Raises ConfigError for fewer than two sources or a mismatch
    (the engines' aggregate included).
    """
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.formats.atomic import write_bytes_atomic

    if len(sources) < 2:
        raise ConfigError("merging maps needs at least two maps")
    maps = [load_map(s) for s in sources]
    first = maps[0]
    for other in maps[1:]:
        for key in _SAME_EPISODE:
            if getattr(other, key) != getattr(first, key):
                raise ConfigError(f"cannot merge {other.source!r} into {first.source!r}: their {key} differ "
                                  f"({getattr(other, key)!r} vs {getattr(first, key)!r})")
        if not np.array_equal(other.ranges, first.ranges):
            raise ConfigError(f"cannot merge {other.source!r} into {first.source!r}: their grid ranges differ")
        if other.aggregate != first.aggregate:
            raise ConfigError(f"cannot merge {other.source!r} into {first.source!r}: their scores combine the "
                              f"engines differently ({other.aggregate!r} vs {first.aggregate!r})")
    raws = [load_npz(m.source) for m in maps]
    out = {k: v for k, v in raws[0].items() if k not in ("pruned", "safety")}
    for k in _PER_ELITE:
        out[k] = np.concatenate([np.asarray(r[k]) for r in raws])
    if best_per_cell:
        keep = _best_per_cell(out["index"], out["objective"])
        for k in _PER_ELITE:
            out[k] = out[k][keep]
    out["merged"] = {"sources": [m.source for m in maps], "digests": [m.digest() for m in maps],
                     "sizes": [m.size for m in maps], "best_per_cell": bool(best_per_cell)}
    write_bytes_atomic(dst, dump_npz(out, compress=True))
    return int(len(out["index"]))


def _best_per_cell(index: np.ndarray, objective: np.ndarray) -> np.ndarray:
    """(K,) rows of the best elite of each cell of ``index`` (N,) by ``objective`` (N,), the first row on a
    tie, in cell order."""
    order = np.lexsort((np.arange(len(index)), -np.asarray(objective, float), np.asarray(index)))
    first = np.ones(len(order), bool)
    first[1:] = np.asarray(index)[order][1:] != np.asarray(index)[order][:-1]
    return order[first]
