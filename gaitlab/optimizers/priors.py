"""Damage-aware priors for IT&E: a map's elites re-scored under a set of *training* damages.

A prior set (``gaitlab priors build``, :func:`gaitlab.studies.priors.build_priors`) holds, for M elites of one
map (its best M by intact score), their scores under K training damages (legs shortened, joints locked,
motors weakened: damages other than the ones a benchmark tests). ``ite:priors=FILE`` then keeps K + 2 prior
repertoires over those elites: the mean over the intact map and the K damages (a gait that walks under many
damages), the intact map itself, and each damage. After each trial it uses the prior under which the GP
explains the trials so far best (the highest marginal likelihood; Pautrat, Chatzilygeroudis & Mouret 2018,
"Bayesian optimization with automatic prior selection for data-efficient direct policy search"); before the
first trial, the intact map (``first_prior=mean``: the mean).

**No test damage may inform its own prior**: the file records its training damages (defect specs), and a run
whose damage contains one of them is refused (:func:`gaitlab.engine.damage.check_not_trained_on`), unless it
runs with ``ite:leave_out=true``: then the run drops every training damage that shares a defect with its own
(leave-one-out over a set of damages such as the 21 leg losses).

A prior set may also bring gaits of its own (``gaitlab priors evolve``, :mod:`gaitlab.studies.specialists`): E
*specialists*, each evolved on one training damage from the map's best elites there. They are IT&E candidates
beside the map's elites, scored under every training damage like them; a run that leaves a damage out
(``leave_out=true``) leaves out the specialists of it and those whose search ran on it (a mirror image's).

The file is an ``.npz`` of plain arrays (``gaitlab.formats.artifacts``; read without pickle):

* ``rows`` (M,) int: rows of the map's elites; ``objectives`` (K, M + E) float: their scores under each damage,
  then the E specialists' [fitness units, m for ``distance``, over the map's episode length];
* with specialists: ``gaits`` (E, P) their parameters, ``gait_measures`` (E, D) their behaviour descriptors on
  the intact robot (the map's measure), ``gait_intact`` (E,) their intact scores [m], ``gait_damages`` (E,) int
  the training damage each is a specialist of (an index into the K), ``gait_sources`` (E,) int the damage its
  search ran on (another for the mirror image of a specialist of the mirror damage), ``evolved`` how (a dict);
* optionally ``damaged_measures`` (K, M + E, D) float: the behaviour descriptor (the map's measure) of every elite
  and specialist in the episode of its score under each damage (``gaitlab priors descriptors``; ``ite``'s
  ``descriptor_sd`` judges the repertoires by them);
* ``damages``: K labels and K lists of defect specs; ``map_digest``: :meth:`BehaviourMap.digest` of the map;
  ``backend``, ``versions``: the engine they were scored on and its version.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError

SCHEMA = "gaitlab.priors/2"
#: Schemas :func:`load_priors` reads (``/1``: a prior set without specialists).
READABLE = ("gaitlab.priors/1", SCHEMA)


@dataclass(frozen=True, eq=False)
class PriorSet:
    """A map's elites scored under training damages.

    Attributes:
        rows: (M,) map rows of the elites. objectives: (K, M + E) their scores under each damage, then the E
            specialists' [m].
        labels: K damage labels. damages: K tuples of defect specs (dicts).
        map_digest: the map's digest. backend: the engine. versions: engine versions by package.
        source: the file it was read from.
        gaits: (E, P) the specialists' parameters ((0, 0) without). gait_measures: (E, D) their intact
            descriptors. gait_intact: (E,) their intact scores [m]. gait_damages: (E,) the damage (index into
            ``labels``) each is a specialist of. gait_sources: (E,) the damage each one's search ran on (empty:
            ``gait_damages``). evolved: how they were evolved (optimizer, generations, ...).
        damaged_measures: (K, M + E, D) the descriptors of the elites, then the specialists, in the episodes of
            ``objectives`` ((0, 0, 0) when not recorded).
    """

    rows: np.ndarray
    objectives: np.ndarray
    labels: tuple[str, ...]
    damages: tuple[tuple[dict, ...], ...]
    map_digest: str
    backend: str = "mujoco"
    versions: dict = field(default_factory=dict)
    source: str = ""
    gaits: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    gait_measures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    gait_intact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gait_damages: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    gait_sources: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    evolved: dict = field(default_factory=dict)
    damaged_measures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))

    def __post_init__(self):
        k, c = self.objectives.shape if self.objectives.ndim == 2 else (-1, -1)
        e = self.n_gaits
        if self.rows.ndim != 1 or c != len(self.rows) + e or len(self.labels) != k or len(self.damages) != k or k < 1:
            raise ValueError(f"inconsistent prior set: rows {self.rows.shape}, {e} specialists, objectives "
                             f"{self.objectives.shape}, {len(self.labels)} labels, {len(self.damages)} damages")
        if e and not len(self.gait_sources):
            object.__setattr__(self, "gait_sources", np.asarray(self.gait_damages, dtype=np.int64).copy())
        if e and (len(self.gait_measures) != e or self.gait_intact.shape != (e,) or self.gait_damages.shape != (e,)
                  or self.gait_sources.shape != (e,) or min(self.gait_damages.min(), self.gait_sources.min()) < 0
                  or max(self.gait_damages.max(), self.gait_sources.max()) >= k):
            raise ValueError(f"inconsistent prior set: {e} specialists, measures {self.gait_measures.shape}, intact "
                             f"{self.gait_intact.shape}, damages {self.gait_damages.tolist()} and sources "
                             f"{self.gait_sources.tolist()} of {k}")
        if self.damaged_measures.size and (self.damaged_measures.ndim != 3 or self.damaged_measures.shape[:2] != (k, c)):
            raise ValueError(f"inconsistent prior set: damaged descriptors {self.damaged_measures.shape} for scores "
                             f"{self.objectives.shape}")

    @property
    def n_gaits(self) -> int:
        """E, the specialists the set brings (0 for a set of the map's elites alone)."""
        return int(self.gaits.shape[0]) if self.gaits.ndim == 2 else 0


def write_priors(path: str | Path, priors: PriorSet) -> Path:
    """Write ``priors`` to ``path`` (an ``.npz`` of plain arrays, atomically); returns the path."""
    from gaitlab.formats.artifacts import dump_npz
    from gaitlab.formats.atomic import write_bytes_atomic

    data = {"schema": SCHEMA, "rows": np.asarray(priors.rows, dtype=np.int64),
            "objectives": np.asarray(priors.objectives, dtype=float), "labels": list(priors.labels),
            "damages": [list(d) for d in priors.damages], "map_digest": priors.map_digest,
            "backend": priors.backend, "versions": dict(priors.versions)}
    if priors.n_gaits:
        data.update(gaits=np.asarray(priors.gaits, dtype=float), gait_measures=np.asarray(priors.gait_measures, dtype=float),
                    gait_intact=np.asarray(priors.gait_intact, dtype=float),
                    gait_damages=np.asarray(priors.gait_damages, dtype=np.int64),
                    gait_sources=np.asarray(priors.gait_sources, dtype=np.int64), evolved=dict(priors.evolved))
    if priors.damaged_measures.size:
        data["damaged_measures"] = np.asarray(priors.damaged_measures, dtype=float)
    path = Path(path)
    write_bytes_atomic(path, dump_npz(data, compress=True))
    return path


def shipped_priors() -> dict[str, Path]:
    """The prior sets shipped with gaitlab (package data in ``gaitlab/data/priors``): name -> path. A shipped
    prior set is named after the shipped map it was made for."""
    from importlib import resources

    folder = Path(str(resources.files("gaitlab") / "data" / "priors"))
    return {p.stem: p for p in sorted(folder.glob("*.npz"))} if folder.is_dir() else {}


def load_priors(path: str | Path) -> PriorSet:
    """Read a prior set (a file, or the name of a shipped one); ConfigError (one line) for a missing or
    malformed file."""
    from gaitlab.formats.artifacts import load_npz

    p = Path(path)
    if not p.exists() and p.parent == Path(".") and p.stem in shipped_priors():
        p = shipped_priors()[p.stem]
    if not p.is_file():
        raise ConfigError(f"prior set {str(p)!r} does not exist (make one with 'gaitlab priors build'; shipped: "
                          f"{', '.join(shipped_priors()) or 'none'})")
    d = load_npz(p)
    try:
        if d.get("schema") not in READABLE:
            raise KeyError("schema")
        extra = {}
        if "gaits" in d:
            extra = dict(gaits=np.asarray(d["gaits"], dtype=float), gait_measures=np.asarray(d["gait_measures"], dtype=float),
                         gait_intact=np.asarray(d["gait_intact"], dtype=float),
                         gait_damages=np.asarray(d["gait_damages"], dtype=np.int64),
                         gait_sources=np.asarray(d.get("gait_sources", d["gait_damages"]), dtype=np.int64),
                         evolved=dict(d.get("evolved") or {}))
        if "damaged_measures" in d:
            extra["damaged_measures"] = np.asarray(d["damaged_measures"], dtype=float)
        return PriorSet(rows=np.asarray(d["rows"], dtype=np.int64), objectives=np.asarray(d["objectives"], dtype=float),
                        labels=tuple(str(x) for x in d["labels"]),
                        damages=tuple(tuple(dict(s) for s in dmg) for dmg in d["damages"]),
                        map_digest=str(d["map_digest"]), backend=str(d.get("backend", "mujoco")),
                        versions=dict(d.get("versions") or {}), source=str(p), **extra)
    except (KeyError, ValueError, TypeError) as exc:
        raise ConfigError(f"{str(p)!r} is not a gaitlab prior set ({type(exc).__name__}: {exc})") from None
