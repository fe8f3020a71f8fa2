"""Scoring a gait on several engines and under randomised physics at once.

A run may score every gait on more than one *variant* of its episode: on each engine of
``--backend mujoco,pybullet`` and, with ``--randomize``, on K physics draws (floor friction, servo
gains and torque limits, body mass, latency, timestep drawn from named ranges). The variants' scores are
combined into the one score the optimizer sees (``--aggregate min|mean|max|quantile:q``), and every
variant's score is kept (``evaluations.jsonl``, ``metrics.jsonl``, the gait files).

This module is engine-free: it turns a run's options into :class:`Variant` s (plain data: a backend name,
backend options and extra defects each) and combines the Evaluators built from them
(:class:`MultiEvaluator`). The runner builds one episode, backend and executor per variant
(:func:`gaitlab.runs.build.build_components`); the engines run side by side, one thread per engine
(MuJoCo's own threads and PyBullet's worker processes at once), the draws of one engine in turn.

Determinism: the physics draws come from the run's seed alone (a spawned child of it, distinct from the
optimizer's), each variant is scored independently of the others and of the number of workers, and the
aggregate is taken in a fixed order, so a seed fixes every score.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.engine.fidelity import REFERENCE, score_key

#: Named ranges ``--randomize`` accepts, what each scales or sets, and its unit.
RANDOMIZABLE: dict[str, str] = {
    "friction": "floor friction multiplier",
    "gain": "servo kp and kv multiplier",
    "torque": "servo torque-limit multiplier",
    "mass": "body mass multiplier",
    "latency": "command latency [s] (whole control steps)",
    "timestep": "physics timestep [s] (a divisor of the control period)",
}
#: Most physics draws a run may ask for.
MAX_DRAWS = 64
#: Aggregates of the variants' scores.
AGGREGATES = ("min", "mean", "max", "quantile:Q")


@dataclass(frozen=True)
class Variant:
    """One way a gait is scored in a multi-variant run.

    Attributes:
        key: its score key (``mujoco``, ``pybullet``, ``mujoco#2`` for draw 2 on MuJoCo).
        backend: the engine's registered name.
        backend_config: options on top of the run's own (a drawn ``timestep``).
        defects: defect specs added after the scenario's (a drawn ``physics`` and ``latency``).
        draw: the physics draw's index (None without ``--randomize``).
        physics: the drawn values by range name (empty without ``--randomize``).
        fidelity: the engine's fidelity profile for this variant (``mujoco@draft`` in ``--backend``: MuJoCo
            at its ``draft`` profile, a 5 ms step); ``reference`` unless the entry names one.
    """

    key: str
    backend: str
    backend_config: dict = field(default_factory=dict)
    defects: tuple = ()
    draw: int | None = None
    physics: dict = field(default_factory=dict)
    fidelity: str = REFERENCE


# ---------------------------------------------------------------------------------- options
def parse_engine_entries(text: str) -> tuple[tuple[str, str], ...]:
    """``"mujoco,mujoco@draft,pybullet"`` -> ``(("mujoco", "reference"), ("mujoco", "draft"), ("pybullet",
    "reference"))``: each entry an engine, optionally at one of its fidelity profiles (``NAME@PROFILE``).

    Raises:
        ConfigError: an empty entry, an empty profile or an entry given twice.
    """
    entries = tuple(s.strip() for s in str(text).split(","))
    if not entries or any(not e for e in entries):
        raise ConfigError(f"backend: expected a name or a comma-separated list of names, got {text!r}")
    if len(set(entries)) != len(entries):
        raise ConfigError(f"backend: {text!r} names an engine twice")
    out = []
    for e in entries:
        name, sep, profile = e.partition("@")
        name, profile = name.strip(), profile.strip()
        if not name or (sep and not profile):
            raise ConfigError(f"backend: expected NAME or NAME@PROFILE, got {e!r} in {text!r}")
        out.append((name, profile or REFERENCE))
    if len(set(out)) != len(out):
        raise ConfigError(f"backend: {text!r} names an engine twice")
    return tuple(out)


def parse_backends(text: str) -> tuple[str, ...]:
    """``"mujoco,pybullet"`` -> ``("mujoco", "pybullet")``: the engines a ``--backend`` list names, each once,
    in order (``"mujoco,mujoco@draft"`` -> ``("mujoco",)``); ConfigError for an empty or repeated entry."""
    names: list[str] = []
    for name, _profile in parse_engine_entries(text):
        if name not in names:
            names.append(name)
    return tuple(names)


def parse_aggregate(text: str) -> tuple[str, float | None]:
    """``"min"``, ``"mean"``, ``"max"`` or ``"quantile:Q"`` (Q in [0, 1]) -> (kind, Q or None)."""
    text = str(text).strip()
    if text in ("min", "mean", "max"):
        return text, None
    head, sep, q = text.partition(":")
    if head == "quantile" and sep:
        try:
            value = float(q)
        except ValueError:
            value = math.nan
        if 0 <= value <= 1:
            return "quantile", value
    raise ConfigError(f"aggregate must be one of {', '.join(AGGREGATES)} (Q in [0, 1]), got {text!r}")


def aggregate_scores(scores: np.ndarray, aggregate: str) -> np.ndarray:
    """(V, B) scores of B gaits on V variants -> (B,) combined by ``aggregate`` (NaN if any is NaN)."""
    kind, q = parse_aggregate(aggregate)
    scores = np.asarray(scores, dtype=float)
    if kind == "min":
        return scores.min(axis=0)
    if kind == "max":
        return scores.max(axis=0)
    if kind == "mean":
        return scores.mean(axis=0)
    return np.quantile(scores, q, axis=0)


def parse_range(name: str, value: Any) -> tuple[float, float]:
    """A range of ``--randomize``: ``[lo, hi]``, ``"lo:hi"`` or one number (a fixed value) -> (lo, hi)."""
    where = f"randomize {name!r}"
    if isinstance(value, str) and ":" in value:
        parts = value.split(":")
    elif isinstance(value, (list, tuple)):
        parts = list(value)
    else:
        parts = [value, value]
    try:
        lo, hi = (float(p) for p in parts)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: expected LO:HI or [LO, HI] (two numbers), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ConfigError(f"{where}: expected finite LO <= HI, got {value!r}")
    if name in ("friction", "gain", "torque", "mass") and not (0 < lo and hi <= 10):
        raise ConfigError(f"{where}: a multiplier range must lie in (0, 10], got {value!r}")
    if name == "latency" and not (0 <= lo and hi <= 5):
        raise ConfigError(f"{where}: a latency range must lie in [0, 5] s, got {value!r}")
    if name == "timestep" and not lo > 0:
        raise ConfigError(f"{where}: a timestep range must be > 0 s, got {value!r}")
    return lo, hi


def check_randomize(ranges: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """The parsed ranges of ``--randomize``; ConfigError naming an unknown range."""
    if not isinstance(ranges, Mapping):
        raise ConfigError(f"randomize: expected NAME=LO:HI items, got {ranges!r}")
    unknown = sorted(set(ranges) - set(RANDOMIZABLE))
    if unknown:
        raise ConfigError(f"randomize: unknown range {unknown[0]!r}; ranges: {', '.join(RANDOMIZABLE)}")
    return {name: parse_range(name, ranges[name]) for name in RANDOMIZABLE if name in ranges}


def timestep_choices(lo: float, hi: float, control_dt: float) -> list[float]:
    """(n,) timesteps control_dt / k in [lo, hi] (k = 1, 2, ...), largest first [s]; ConfigError if none."""
    out = []
    k = max(1, math.floor(control_dt / hi - 1e-9))
    while control_dt / k >= lo - 1e-12 and k <= 10_000:
        dt = control_dt / k
        if dt <= hi + 1e-12:
            out.append(dt)
        k += 1
    if not out:
        raise ConfigError(f"randomize 'timestep': no divisor of the control period {control_dt} s lies in "
                          f"[{lo}, {hi}] s")
    return out


def draw_physics(ranges: Mapping[str, Any], draws: int, seed: int, control_dt: float) -> list[dict[str, float]]:
    """K physics draws: per draw a value of every range, uniform in it (a timestep uniform among the
    divisors of ``control_dt`` in its range; latency rounded to whole control steps).

    Drawn from ``SeedSequence(seed, spawn_key=(1,))``, the seed's second child (the optimizer uses the
    first), so the draws depend on the seed and the ranges alone.
    """
    parsed = check_randomize(ranges)
    if not 1 <= int(draws) <= MAX_DRAWS:
        raise ConfigError(f"draws must be in [1, {MAX_DRAWS}], got {draws}")
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(1,)))
    out = []
    for _ in range(int(draws)):
        d: dict[str, float] = {}
        for name, (lo, hi) in parsed.items():  # a fixed order: RANDOMIZABLE's
            if name == "timestep":
                choices = timestep_choices(lo, hi, control_dt)
                d[name] = float(choices[int(rng.integers(len(choices)))])
            elif name == "latency":
                d[name] = float(round(rng.uniform(lo, hi) / control_dt) * control_dt)
            else:
                d[name] = float(rng.uniform(lo, hi))
        out.append(d)
    return out


def draw_variant_parts(physics: Mapping[str, float]) -> tuple[dict, tuple]:
    """A draw's values -> (backend options, extra defect specs)."""
    backend_config = {"timestep": physics["timestep"]} if "timestep" in physics else {}
    scales = {k: physics[k] for k in ("friction", "gain", "torque", "mass") if k in physics}
    defects = []
    if scales:
        defects.append({"name": "physics", **scales})
    if physics.get("latency", 0.0) > 0:
        defects.append({"name": "latency", "delay": physics["latency"]})
    return backend_config, tuple(defects)


def run_variants(cfg) -> list[Variant]:
    """The variants a RunConfig scores each gait on: every entry of ``cfg.backend`` (an engine, or an engine
    at a fidelity profile: ``mujoco@draft``) x every physics draw (one variant per entry without
    ``cfg.randomize``). A plain run has one variant (its backend)."""
    entries = parse_engine_entries(cfg.backend)
    ranges = cfg.randomize or {}
    draws = int(cfg.draws or 1)
    physics = draw_physics(ranges, draws, cfg.seed, cfg.control_dt) if ranges else []
    if (len(entries) > 1 or physics) and cfg.fidelity != REFERENCE:
        raise ConfigError("--fidelity other than reference cannot be combined with several backends or "
                          "--randomize yet")
    out = []
    for b, profile in entries:
        key = score_key(b, profile)
        if not physics:
            out.append(Variant(key=key, backend=b, fidelity=profile))
            continue
        for k, d in enumerate(physics):
            be, defects = draw_variant_parts(d)
            out.append(Variant(key=f"{key}#{k}", backend=b, backend_config=be, defects=defects, draw=k, physics=d,
                               fidelity=profile))
    return out


def is_multi(cfg) -> bool:
    """True when ``cfg`` scores each gait on more than one engine or on randomised physics."""
    return len(parse_engine_entries(cfg.backend)) > 1 or bool(cfg.randomize)


def search_key(cfg) -> str:
    """The key of the score the optimizer sees, in gait files and records: the backend's (``mujoco``,
    ``mujoco@fast``) for a plain run; ``"<engines joined by +>[~<K>]:<aggregate>"`` otherwise, e.g.
    ``mujoco+pybullet:min`` or ``mujoco~4:mean``."""
    if not is_multi(cfg):
        return score_key(cfg.backend, cfg.fidelity)
    engines = "+".join(score_key(b, p) for b, p in parse_engine_entries(cfg.backend))
    draws = f"~{int(cfg.draws or 1)}" if cfg.randomize else ""
    return f"{engines}{draws}:{cfg.aggregate}"


def describe_search(cfg) -> str:
    """What a run's gaits were scored on, in words: ``"mujoco"``, ``"mujoco and pybullet (min of the
    scores)"``, ``"mujoco under randomised physics (4 draws of friction 0.7-1.3, ...; mean)"``."""
    engines = " and ".join(b if p == REFERENCE else f"{b} at {p}" for b, p in parse_engine_entries(cfg.backend))
    ranges = check_randomize(cfg.randomize or {})
    if ranges:
        what = ", ".join(f"{k} {lo:g}-{hi:g}" for k, (lo, hi) in ranges.items())
        return f"{engines} under randomised physics ({int(cfg.draws)} draws of {what}; {cfg.aggregate} of the scores)"
    if is_multi(cfg):
        return f"{engines} ({cfg.aggregate} of the scores)"
    return engines


# ---------------------------------------------------------------------------------- evaluation
class MultiEvaluator:
    """Scores a batch on every variant and combines the scores.

    Args:
        variants: the V variants, in order.
        evaluators: their V :class:`~gaitlab.engine.evaluate.Evaluator` s (same controller parameterisation).
        aggregate: how the V scores of a gait combine (:func:`aggregate_scores`).

    Calling it returns an :class:`~gaitlab.engine.evaluate.EvalResult` whose ``scores`` are the aggregate,
    ``variant_scores`` every variant's (B,) scores by key, ``failures`` a gait's failure on any variant
    (the first in variant order: a gait that flips on one engine is not to be trusted), ``measures`` the
    variants' mean (NaN where any variant has none) and ``rollout`` the first variant's.
    """

    def __init__(self, variants: Sequence[Variant], evaluators: Sequence, aggregate: str):
        if len(variants) != len(evaluators) or not variants:
            raise ValueError("one evaluator per variant, at least one")
        parse_aggregate(aggregate)
        self.variants = list(variants)
        self.evaluators = list(evaluators)
        self.aggregate = aggregate
        first = self.evaluators[0]
        labels = first.measure_labels
        for v, e in zip(self.variants, self.evaluators):
            if e.measure_labels != labels:
                raise ConfigError(f"variant {v.key!r} measures {e.measure_labels}, the first {labels}")
        self.progress = None
        # one lane per engine: its draws in turn, engines side by side
        self._lanes: dict[str, list[int]] = {}
        for i, v in enumerate(self.variants):
            self._lanes.setdefault(v.backend, []).append(i)
        self._pool = ThreadPoolExecutor(max_workers=len(self._lanes), thread_name_prefix="gaitlab-engine") \
            if len(self._lanes) > 1 else None

    # the parts of the Evaluator interface the runner reads
    @property
    def fault(self):
        return self.evaluators[0].fault

    @property
    def measure_columns(self) -> dict:
        return self.evaluators[0].measure_columns

    @property
    def measure_labels(self) -> tuple:
        return self.evaluators[0].measure_labels

    def _lane(self, indices: list[int], params, duration, with_rollout):
        return [(i, self.evaluators[i](params, duration, with_rollout=with_rollout and i == 0)) for i in indices]

    def __call__(self, params: np.ndarray, duration: float | None = None, *, with_rollout: bool = True):
        from gaitlab.engine.evaluate import EvalResult

        params = np.atleast_2d(np.asarray(params, dtype=float))
        lanes = list(self._lanes.values())
        if self._pool is None:
            done = [self._lane(lane, params, duration, with_rollout) for lane in lanes]
        else:
            futures = [self._pool.submit(self._lane, lane, params, duration, with_rollout) for lane in lanes]
            done = [f.result() for f in futures]  # every lane finishes (or raises) before we go on
        results = [None] * len(self.variants)
        for lane in done:
            for i, r in lane:
                results[i] = r
        per = np.stack([r.scores for r in results])  # (V, B)
        scores = aggregate_scores(per, self.aggregate)
        failures = []
        for b in range(params.shape[0]):
            failures.append(next((r.failures[b] for r in results if r.failures[b] is not None), None))
        measures = np.mean(np.stack([r.measures for r in results]), axis=0)  # NaN anywhere -> NaN
        return EvalResult(scores=scores, rollout=results[0].rollout if with_rollout else None, failures=failures,
                          measures=measures, variant_scores={v.key: r.scores for v, r in zip(self.variants, results)})

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
