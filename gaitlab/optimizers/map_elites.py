"""MAP-Elites: a behaviour-performance map of gaits (Mouret & Clune 2015), the prior of IT&E.

The archive is a pyribs :class:`ribs.archives.GridArchive` over a behaviour measure (by default the
per-leg ``duty-factor``: L values in [0, 1], ``bins`` cells per leg: 5^6 = 15,625 cells for the hexapod
is the discretisation of Cully et al. 2015, and the shipped map's; see docs/benchmarks.md).
Each generation asks ``batch_size`` gaits:

* the first ``random_generations`` generations draw gaits from the controller's init ranges (the
  first candidate is the run's initial gait, e.g. the tripod preset, when one is given);
* or, with ``seed_map`` (a map file, a map-elites run folder, a shipped map's name or ``shipped``), the
  first generations play that map's elites instead, ``batch_size`` at a time in cell order (the last batch topped up with
  random gaits): the elites are re-scored in this run's episode, so a map built with other bins, another
  episode length or on another engine seeds this one honestly; variation starts once they are told;
* after that, Iso+LineDD variation (Vassiliades & Mouret 2018) of elites drawn uniformly from the
  archive: ``x = x_i + iso_sigma * N(0, I) + line_sigma * N(0, 1) * (x_j - x_i)``, in units of each
  gene's bound range, then a ``redraw_rate`` share of genes redrawn from their init distribution
  (which also reaches the controller's discrete frequency choices).

Told gaits enter the cell of their measures when they beat its elite. Episodes that flipped or
diverged are not added. With ``safe=true``, neither are episodes in which the torso touched the floor or
the base rose above ``max_height`` (the ``body-clearance`` measure): the rule of Cully et al.'s reference
simulator (resibots' ``hexapod_dart``, whose duty-factor maps stop an episode on a body collision, a centre
of mass above 0.3 m or a turn-over, and keep the gait out of the map). It keeps out gaits that drag the
torso or bounce (docs/benchmarks.md, "A third map"). Parents are drawn with this optimizer's own
generator from the elites in cell order, so a seed fixes the map and a resumed run continues exactly.

The map is an artifact of the run: ``<run>/map.npz`` (see :meth:`MapElites.artifacts`), holding the
elites' solutions (N, P), objectives (N,), measures (N, M), cell indices (N,), the grid and the
coverage / QD-score curves; it is read back without pickle by :func:`gaitlab.optimizers.maps.load_map`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.api.optimizer import Optimizer

#: The measure ``safe=true`` reads: (B, 2) lowest torso corner and highest base over the episode [m].
SAFETY_MEASURE = "body-clearance"


@dataclass(frozen=True)
class MapElitesConfig:
    """Options of ``map-elites``.

    Attributes:
        measure: the behaviour measure spec the map is laid over (``duty-factor``).
        bins: cells per measure dimension.
        low, high: the range of every measure dimension (duty factors: 0, 1).
        batch_size: gaits per generation.
        random_generations: generations of random gaits before variation starts.
        iso_sigma, line_sigma: Iso+LineDD mutation strengths, in units of each gene's bound range.
        redraw_rate: share of genes redrawn from their init distribution in each child.
        qd_offset: objective offset of the QD score (a cell counts ``objective - qd_offset``).
        seed_map: a map whose elites the first generations play (path of a ``.npz`` or a run folder;
            ``shipped``: the map shipped with gaitlab); empty: random generations.
        safe: keep out of the map the episodes whose torso touched the floor (lowest torso corner at or
            below ``clearance`` [m]) or whose base rose above ``max_height`` [m] (flipped ones are always
            kept out); needs a robot with a box torso.
        max_height: [m] the reference's 0.3 m, for robots of the default hexapod's size (it stands with its
            base 0.13 m up; a fully stretched leg reaches 0.21 m, so above 0.3 m the robot is in the air).
            The reference tests the centre of mass; gaitlab tests the base (the torso's centre), which
            sits above it, so it is slightly stricter.
        clearance: [m] the torso counts as touching the floor when its lowest corner is at or below it.
    """

    measure: str = "duty-factor"
    bins: int = 5
    low: float = 0.0
    high: float = 1.0
    batch_size: int = 100
    random_generations: int = 2
    iso_sigma: float = 0.01
    line_sigma: float = 0.2
    redraw_rate: float = 0.02
    qd_offset: float = -10.0
    seed_map: str = ""
    safe: bool = False
    max_height: float = 0.3
    clearance: float = 0.0

    def __post_init__(self):
        if self.bins < 1 or self.batch_size < 1 or self.random_generations < 1:
            raise ValueError("bins, batch_size and random_generations must be >= 1")
        if not self.high > self.low:
            raise ValueError(f"high ({self.high}) must be > low ({self.low})")
        if self.iso_sigma < 0 or self.line_sigma < 0 or not 0 <= self.redraw_rate <= 1:
            raise ValueError("iso_sigma and line_sigma must be >= 0, redraw_rate in [0, 1]")
        if not self.max_height > 0:
            raise ValueError(f"max_height must be > 0 m, got {self.max_height}")


class MapElites(Optimizer):
    """MAP-Elites over a behaviour measure, with a pyribs grid archive and Iso+LineDD variation."""

    name = "map-elites"
    Config = MapElitesConfig

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None,
                 initial: np.ndarray | None = None):
        super().__init__(space, config, rng=rng, initial=initial)
        self.archive = None  # built at the first tell, when the measure's size is known
        self.curves: dict[str, list] = {"evaluations": [], "coverage": [], "qd_score": [], "elites": [],
                                        "best": []}
        self.seed_solutions, self.seed_digest = self._load_seed_map(self.config.seed_map)
        self.kept_out = 0  # episodes safe=true kept out of the map so far (neither flipped nor diverged)

    def _load_seed_map(self, spec: str) -> tuple[np.ndarray | None, str]:
        """(S, P) the seed map's elites clipped to the bounds, and its digest; (None, "") without one."""
        if not spec:
            return None, ""
        from gaitlab.api.errors import ConfigError
        from gaitlab.optimizers.maps import load_map

        bmap = load_map(None if spec == "shipped" else spec)
        if bmap.solutions.shape[1] != self.space.size:
            raise ConfigError(f"optimizer 'map-elites': the seed map {bmap.source!r} holds gaits of "
                              f"{bmap.solutions.shape[1]} parameters ({bmap.controller} {bmap.controller_config}), "
                              f"the run's controller has {self.space.size}: run with the map's controller and options")
        return self.space.clip(bmap.solutions), bmap.digest()

    @property
    def seeding(self) -> bool:
        """True while the generations still play the seed map's elites."""
        return self.seed_solutions is not None and self.generation * self.config.batch_size < len(self.seed_solutions)

    @classmethod
    def required_measures(cls, config: Any = None) -> tuple[str, ...]:
        from gaitlab.api.config import build_config

        c = build_config(MapElitesConfig, config, "optimizer 'map-elites'")
        return (c.measure, SAFETY_MEASURE) if c.safe else (c.measure,)

    # ------------------------------------------------------------------------------ archive
    def _make_archive(self, m: int):
        from ribs.archives import GridArchive

        c = self.config
        return GridArchive(solution_dim=self.space.size, dims=[c.bins] * m, ranges=[(c.low, c.high)] * m,
                           qd_score_offset=c.qd_offset)

    def elites(self) -> dict[str, np.ndarray]:
        """The archive's elites in cell order: ``index`` (N,), ``solution`` (N, P), ``objective`` (N,),
        ``measures`` (N, M); empty arrays before the first tell."""
        if self.archive is None or self.archive.empty:
            p = self.space.size
            return {"index": np.zeros(0, dtype=np.int64), "solution": np.zeros((0, p)),
                    "objective": np.zeros(0), "measures": np.zeros((0, 0))}
        d = self.archive.data()
        order = np.argsort(d["index"])
        return {"index": np.asarray(d["index"])[order].astype(np.int64),
                "solution": np.asarray(d["solution"], dtype=float)[order],
                "objective": np.asarray(d["objective"], dtype=float)[order],
                "measures": np.asarray(d["measures"], dtype=float)[order]}

    # ------------------------------------------------------------------------------ ask / tell
    def _ask(self) -> np.ndarray:
        c = self.config
        if self.seeding:
            k = self.generation * c.batch_size
            out = self.seed_solutions[k: k + c.batch_size]
            if len(out) < c.batch_size:
                out = np.concatenate([out, self.space.sample(self.rng, c.batch_size - len(out))])
            return out.copy()
        if self.seed_solutions is None and self.generation < c.random_generations or \
                self.archive is None or self.archive.empty:
            out = self.space.sample(self.rng, c.batch_size)
            if self.generation == 0 and self.initial is not None:
                k = min(len(self.initial), c.batch_size)
                out[:k] = self.initial[:k]
            return out
        return self._vary(c.batch_size)

    def _vary(self, n: int) -> np.ndarray:
        """(n, P) Iso+LineDD children of elites drawn uniformly from the archive, with gene redraws."""
        c = self.config
        sols = self.elites()["solution"]
        i = self.rng.integers(len(sols), size=n)
        j = self.rng.integers(len(sols), size=n)
        span = self.space.high - self.space.low
        x = (sols[i] + c.iso_sigma * span * self.rng.standard_normal((n, self.space.size))
             + c.line_sigma * self.rng.standard_normal((n, 1)) * (sols[j] - sols[i]))
        redraw = self.rng.random(x.shape) < c.redraw_rate
        rows, cols = np.nonzero(redraw)
        if cols.size:
            x[rows, cols] = self.space.sample_gene(self.rng, cols)
        return self.space.clip(x)

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        if measures.shape[1] == 0:
            raise ValueError(f"optimizer 'map-elites' needs the {self.config.measure!r} measure in tell()")
        columns = info.get("measure_columns", {})
        unsafe = np.zeros(len(scores), bool)
        if self.config.safe:  # its columns, or the last two (the order of required_measures)
            where = columns.get(SAFETY_MEASURE, (measures.shape[1] - 2, measures.shape[1]))
            unsafe = self.unsafe(measures[:, where[0]:where[1]])
        own = columns.get(self.config.measure)
        if own is not None:  # the run may compute other measures after this optimizer's own
            measures = measures[:, own[0]:own[1]]
        elif self.config.safe:  # without a run's columns: in the order of required_measures
            measures = measures[:, :-2]
        if self.archive is None:
            self.archive = self._make_archive(measures.shape[1])
        failed = np.asarray(info.get("flipped", np.zeros(len(scores), bool)), dtype=bool) | \
            np.asarray(info.get("unstable", np.zeros(len(scores), bool)), dtype=bool) | \
            ~np.all(np.isfinite(measures), axis=1)
        self.kept_out += int((unsafe & ~failed).sum())  # flipped or diverged ones stay out anyway
        ok = ~(failed | unsafe)
        if ok.any():
            lo, hi = self.config.low, self.config.high
            self.archive.add(params[ok], scores[ok], np.clip(measures[ok], lo, hi))
        stats = self.archive.stats
        self.curves["evaluations"].append(self.evaluations)  # the base class has counted this batch
        self.curves["coverage"].append(float(stats.coverage))
        self.curves["qd_score"].append(float(stats.qd_score))
        self.curves["elites"].append(int(stats.num_elites))
        self.curves["best"].append(float(stats.obj_max) if stats.num_elites else float("nan"))

    def unsafe(self, clearance: np.ndarray) -> np.ndarray:
        """(B,) episodes ``safe=true`` keeps out, from their (B, 2) ``body-clearance`` values (lowest torso
        corner, highest base [m]): the torso touched the floor or the base rose above ``max_height``. A
        diverged episode's NaN row is not flagged here (it fails anyway)."""
        low, high = clearance[:, 0], clearance[:, 1]
        with np.errstate(invalid="ignore"):
            return (low <= self.config.clearance) | (high > self.config.max_height)

    def generation_metrics(self) -> dict:
        if not self.curves["coverage"]:
            return {}
        out = {"coverage": self.curves["coverage"][-1], "qd_score": self.curves["qd_score"][-1],
               "elites": self.curves["elites"][-1]}
        if self.config.safe:
            out["kept_out"] = self.kept_out
        return out

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        state = super().state_dict()
        state["own"] = {"elites": self.elites(), "curves": {k: list(v) for k, v in self.curves.items()},
                        "seed_digest": self.seed_digest, "kept_out": self.kept_out}
        return state

    def load_state_dict(self, state: dict) -> None:
        own = state.get("own", {})
        if own.get("seed_digest", "") != self.seed_digest:
            from gaitlab.api.errors import ConfigError

            raise ConfigError("optimizer 'map-elites': the seed map changed since the run was checkpointed "
                              f"(digest {own.get('seed_digest', '')!r}, now {self.seed_digest!r})")
        super().load_state_dict({**state, "own": {}})
        self.curves = {k: list(v) for k, v in own["curves"].items()}
        self.kept_out = int(own.get("kept_out", 0))
        e = own["elites"]
        self.archive = None
        if len(e["index"]):
            self.archive = self._make_archive(np.asarray(e["measures"]).shape[1])
            self.archive.add(np.asarray(e["solution"]), np.asarray(e["objective"]), np.asarray(e["measures"]))

    def artifacts(self) -> dict[str, dict]:
        e = self.elites()
        c = self.config
        m = self.archive.measure_dim if self.archive is not None else 0
        return {"map": {
            "schema": "gaitlab.map/1", "measure": c.measure, "bins": [c.bins] * m,
            "ranges": [[c.low, c.high]] * m, "cells": int(c.bins ** m) if m else 0,
            "index": e["index"], "solution": e["solution"], "objective": e["objective"],
            "measures": e["measures"].reshape(len(e["index"]), m),
            "curve_evaluations": np.asarray(self.curves["evaluations"], dtype=np.int64),
            "curve_coverage": np.asarray(self.curves["coverage"], dtype=float),
            "curve_qd_score": np.asarray(self.curves["qd_score"], dtype=float),
            "curve_best": np.asarray(self.curves["best"], dtype=float),
            "safety": ({"measure": SAFETY_MEASURE, "max_height": c.max_height, "clearance": c.clearance,
                        "kept_out": self.kept_out} if c.safe else {}),
        }}
