"""Cross-simulator validation: one gait (or a run's best gaits) on several engines, compared metric by metric.

The flow of ``gaitlab validate``::

    Subject (controller, params, robot, defects, duration)
      --simulate on each backend--> Rollouts --basic_metrics--> per-engine metrics
      --compare against TOLERANCES--> a table with differences and pass/warn flags
      --sweeps (friction factor, timestep) on each engine--> sensitivity curves
      --verdict--> plain-words conclusions

Everything here is engine-free until :func:`simulate` builds a backend (through the registry); plots
and the HTML / Markdown writers live in :mod:`gaitlab.reports.plots` and :mod:`gaitlab.reports.html`.

Seeds: the engines are deterministic, so ``seeds = N`` runs N episodes per engine: the nominal one
and N - 1 with Gaussian noise on the servo commands (the ``noise`` defect, std ``noise_std`` rad,
noise seeds 1 .. N-1), applied to the controller's targets before the damage's run-time defects.
The table then shows the mean over the N episodes and their standard deviation ("spread"), and a
difference between engines smaller than twice the spread is reported as within the run-to-run noise.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.core.errors import ConfigError
from gaitlab.core.metrics import SLIP_SPEED_THRESHOLD, basic_metrics

SCHEMA = "gaitlab.validation/1"

#: friction factors of the sweep (multiplying the floor friction of the gait's scenario)
DEFAULT_FRICTIONS = (0.3, 0.5, 0.75, 1.0, 1.5)
#: physics timesteps of the sweep [s]; each must divide the control period (10 ms), hence 5 and not 4 ms
DEFAULT_TIMESTEPS = (0.001, 0.002, 0.005)
DEFAULT_NOISE_STD = 0.02
#: slip_distance_ratio above which a gait's progress "relies on foot sliding" / shows "noticeable sliding"
SLIP_RELIES = 0.5
SLIP_NOTICEABLE = 0.25
#: relative change of distance across the timestep sweep above which a gait depends on the integrator
TIMESTEP_SENSITIVE = 0.15
#: a roll / pitch maximum reached before this time [s] is called a landing transient in the verdict
TRANSIENT_S = 0.5


@dataclass(frozen=True)
class Tolerance:
    """How far two engines may differ on a metric and still agree.

    Agreement: ``|b - a| <= max(abs, rel * max(|a|, |b|))``; for boolean metrics: ``a == b``.
    """

    label: str
    unit: str = ""
    abs: float = 0.0
    rel: float = 0.0
    boolean: bool = False

    def limit(self, a: float, b: float) -> float:
        return max(self.abs, self.rel * max(abs(a), abs(b)))

    def describe(self) -> str:
        if self.boolean:
            return "equal"
        parts = []
        if self.abs:
            parts.append(f"{self.abs:g}{(' ' + self.unit) if self.unit else ''}")
        if self.rel:
            parts.append(f"{self.rel * 100:g} %")
        return " or ".join(parts)


#: Documented tolerances of the compared metrics (docs/validation.md explains each one).
TOLERANCES: dict[str, Tolerance] = {
    "distance_m": Tolerance("forward distance", "m", abs=0.10, rel=0.15),
    "speed_mps": Tolerance("forward speed", "m/s", abs=0.01, rel=0.15),
    "lateral_m": Tolerance("lateral drift", "m", abs=0.10),
    "heading_error_deg": Tolerance("final heading error", "deg", abs=10.0),
    "straightness": Tolerance("path straightness", "", abs=0.05),
    "roll_rms_deg": Tolerance("roll RMS", "deg", abs=1.0, rel=0.3),
    "roll_max_deg": Tolerance("roll max", "deg", abs=2.0, rel=0.3),
    "pitch_rms_deg": Tolerance("pitch RMS", "deg", abs=1.0, rel=0.3),
    "pitch_max_deg": Tolerance("pitch max", "deg", abs=2.0, rel=0.3),
    "height_mean_m": Tolerance("mean body height", "m", abs=0.01),
    "height_std_m": Tolerance("body height std", "m", abs=0.003, rel=0.3),
    "duty_factor_mean": Tolerance("duty factor (mean of legs)", "", abs=0.10),
    "slip_speed_mean_mps": Tolerance("foot slip speed in contact", "m/s", abs=0.02, rel=0.3),
    "slip_share_mean": Tolerance("share of stance slipping", "", abs=0.15),
    "slip_distance_ratio": Tolerance("foot slip / distance", "", abs=0.10),
    "energy_j": Tolerance("mechanical energy", "J", rel=0.2),
    "cot": Tolerance("cost of transport", "", abs=0.1, rel=0.2),
    "flipped": Tolerance("flipped", boolean=True),
    "fell": Tolerance("fell", boolean=True),
}

#: Metrics shown for information only (no flag).
INFO_METRICS: dict[str, tuple[str, str]] = {
    "displacement_m": ("horizontal displacement", "m"),
    "path_length_m": ("base path length (1 s samples)", "m"),
    "drift_deg": ("direction of travel", "deg"),
    "height_var_m2": ("body height variance", "m^2"),
    "min_height_m": ("lowest body height", "m"),
    "min_up_z": ("lowest up-axis z", ""),
    "power_mean_w": ("mean mechanical power", "W"),
}

PER_LEG = ("duty_factor", "slip_speed_mps", "slip_share", "slip_distance_m")


# ----------------------------------------------------------------------------- what is validated
@dataclass
class Subject:
    """A gait to validate: controller, parameters and the conditions it runs under.

    Attributes:
        label: a name for the report; params: (P,) or (K, P) parameter vectors.
        defects: defect specs of the damage (scenario and extra defects).
        source: where it came from (file, preset, run).
    """

    label: str
    controller: str
    params: np.ndarray
    controller_config: dict = field(default_factory=dict)
    robot: str = "hexapod"
    defects: list = field(default_factory=list)
    duration: float = 10.0
    control_dt: float = 0.01
    source: dict = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return {"label": self.label, "controller": self.controller, "controller_config": self.controller_config,
                "robot": self.robot, "defects": self.defects, "duration_s": self.duration,
                "control_dt_s": self.control_dt, "source": self.source}


# ----------------------------------------------------------------------------- simulation
class Engines:
    """Backends by (name, config), built once and closed together; a context manager."""

    def __init__(self, registry, base_config: dict | None = None):
        self.registry = registry
        self.base_config = dict(base_config or {})
        self._open: dict[tuple, Any] = {}

    def get(self, name: str, **overrides):
        from gaitlab.core.runner import make_backend

        cfg = {**self.base_config, **overrides}
        key = (name, tuple(sorted(cfg.items())))
        if key not in self._open:
            self._open[key] = make_backend(self.registry, name, cfg)
        return self._open[key]

    def close(self) -> None:
        for be in self._open.values():
            be.close()
        self._open.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class SimResult:
    """Episodes of one subject on one engine: rows ``(gait k, noise seed or None)``."""

    rollout: Any
    rows: list
    mass: float
    robot: Any

    def metrics(self, i: int) -> dict:
        return basic_metrics(self.rollout, i, mass=self.mass)


def simulate(subject: Subject, engines: Engines, backend: str, registry, extra_defects: tuple = (),
             noise_seeds: tuple = (None,), noise_std: float = DEFAULT_NOISE_STD, backend_config: dict | None = None
             ) -> SimResult:
    """Play ``subject`` on ``backend``: every gait (K) x every noise seed (None = nominal) in one batch.

    ``extra_defects`` (e.g. ``[{"name": "friction", "factor": 0.5}]``) are applied on top of the
    subject's damage (to the robot the damage produced), so a friction factor multiplies the
    scenario's friction instead of conflicting with it.
    """
    from gaitlab.core.defects import Fault, build_defects
    from gaitlab.core.evaluate import control_times
    from gaitlab.core.runner import build_robot

    intact = build_robot(subject.robot)
    damage = build_defects(subject.defects, intact, registry)
    robot = damage.robot
    fault = damage.fault()
    if extra_defects:
        extra = build_defects(list(extra_defects), robot, registry)
        robot = extra.robot
        if fault is not None:
            after = fault.robot
            for d in extra.defects:
                after = d.modify_robot(after)
            fault = Fault(fault.time, after)
    ctrl = registry.get("controller", subject.controller)(damage.robot, subject.controller_config)
    params = np.atleast_2d(np.asarray(subject.params, dtype=float))
    for k, p in enumerate(params):
        ctrl.space.validate(p, f"{subject.label}: gait {k}")
    t = control_times(subject.duration, subject.control_dt)
    base = ctrl.trajectory(params, t)  # (K, T, J)
    noise_cls = registry.get("defect", "noise")
    batch, rows = [], []
    for k in range(params.shape[0]):
        for seed in noise_seeds:
            tg = base[k:k + 1]
            if seed is not None:
                tg = noise_cls({"std": noise_std, "seed": int(seed)}).modify_targets(tg, t, damage.robot)
            batch.append(damage.modify_targets(tg, t) if damage else tg)
            rows.append((k, seed))
    targets = np.concatenate(batch, axis=0)
    be = engines.get(backend, **(backend_config or {}))
    be.substeps(subject.control_dt)
    model = be.build(robot)
    rollout = be.rollout(model, targets, subject.control_dt, fault=fault)
    return SimResult(rollout=rollout, rows=rows, mass=float(robot.total_mass), robot=robot)


# ----------------------------------------------------------------------------- comparison
def _num(v) -> float | None:
    if v is None or isinstance(v, (list, dict)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def aggregate(episodes: list[dict]) -> tuple[dict, dict]:
    """Metrics of several episodes -> (mean per metric, std per metric); booleans: any episode."""
    mean, std = {}, {}
    for key, first in episodes[0].items():
        values = [e[key] for e in episodes]
        if isinstance(first, bool):  # any episode; the "spread" is the share of episodes
            mean[key] = any(values)
            std[key] = float(np.mean(values))
        elif isinstance(first, list):
            arr = np.array(values, dtype=float)
            mean[key] = [float(x) for x in arr.mean(axis=0)]
            std[key] = [float(x) for x in arr.std(axis=0)]
        else:
            nums = [v for v in (_num(x) for x in values) if v is not None]
            mean[key] = float(np.mean(nums)) if nums else None
            std[key] = float(np.std(nums)) if len(nums) > 1 else (0.0 if nums else None)
    return mean, std


def compare(metrics: dict[str, dict], spread: dict[str, dict] | None = None) -> list[dict]:
    """Rows of the comparison table: every compared metric's values per engine, the difference of
    each engine to the first (reference) one, the tolerance and a ``pass`` / ``warn`` flag
    (``None`` when undefined on an engine or when only one engine ran)."""
    engines = list(metrics)
    ref = engines[0]
    rows = []
    for key, tol in TOLERANCES.items():
        values = {e: metrics[e].get(key) for e in engines}
        row = {"metric": key, "label": tol.label, "unit": tol.unit, "tolerance": tol.describe(),
               "values": values, "diff": {}, "flag": None, "spread": None}
        flags = []
        for e in engines[1:]:
            a, b = values[ref], values[e]
            if tol.boolean:
                if a is None or b is None:
                    continue
                row["diff"][e] = None
                flags.append(bool(a) == bool(b))
            else:
                a, b = _num(a), _num(b)
                if a is None or b is None:
                    row["diff"][e] = None
                    continue
                row["diff"][e] = b - a
                flags.append(abs(b - a) <= tol.limit(a, b) + 1e-12)
        if flags:
            row["flag"] = "pass" if all(flags) else "warn"
        if spread is not None and not tol.boolean:
            s = [_num(spread[e].get(key)) for e in engines]
            s = [x for x in s if x is not None]
            row["spread"] = max(s) if s else None
        rows.append(row)
    for key, (label, unit) in INFO_METRICS.items():
        values = {e: metrics[e].get(key) for e in engines}
        diff = {}
        for e in engines[1:]:
            a, b = _num(values[ref]), _num(values[e])
            diff[e] = None if a is None or b is None else b - a
        rows.append({"metric": key, "label": label, "unit": unit, "tolerance": "", "values": values, "diff": diff,
                     "flag": None, "spread": None, "info": True})
    return rows


def spearman(a, b) -> float | None:
    """Spearman rank correlation of two equal-length sequences (ties get their mean rank); None if undefined."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size != b.size or a.size < 2:
        return None

    def ranks(x):
        order = np.argsort(x, kind="mergesort")
        r = np.empty(x.size)
        r[order] = np.arange(x.size, dtype=float)
        for v in np.unique(x):
            m = x == v
            r[m] = r[m].mean()
        return r

    ra, rb = ranks(a), ranks(b)
    sa, sb = ra.std(), rb.std()
    if sa == 0 or sb == 0:
        return None
    return float(np.mean((ra - ra.mean()) * (rb - rb.mean())) / (sa * sb))


# ----------------------------------------------------------------------------- verdict
def _fmt(v, unit: str = "") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    s = f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return f"{s} {unit}".strip()


def verdict(report: dict) -> list[str]:
    """Plain-words conclusions of a gait report (a list of sentences)."""
    out: list[str] = []
    engines = report["backends"]
    metrics = report["metrics"]
    rows = [r for r in report["comparison"] if not r.get("info")]
    if len(engines) > 1:
        agree = [r for r in rows if r["flag"] == "pass"]
        differ = [r for r in rows if r["flag"] == "warn"]
        ref = engines[0]
        out.append(f"{len(agree)} of {len(agree) + len(differ)} compared metrics agree between "
                   f"{' and '.join(engines)} within their tolerances"
                   + (f": {', '.join(r['label'] for r in agree)}." if agree else "."))
        for r in differ:
            vals = ", ".join(f"{e} {_fmt(_num(r['values'][e]) if not isinstance(r['values'][e], bool) else r['values'][e], r['unit'])}"
                             for e in engines)
            note = ""
            diffs = [abs(d) for d in r["diff"].values() if d is not None]
            if r.get("spread") and diffs and max(diffs) <= 2 * r["spread"]:
                note = " — but within twice the run-to-run spread over seeds, so not a clear engine difference"
            if r["metric"] in ("roll_max_deg", "pitch_max_deg"):
                worst = max(engines, key=lambda e: _num(metrics[e].get(r["metric"])) or 0.0)
                when = _num(metrics[worst].get(r["metric"].replace("_deg", "_t_s")))
                if when is not None and when <= TRANSIENT_S:
                    note += (f" — {worst}'s maximum comes at t = {when:.2f} s, in the landing transient after "
                             "the robot is placed")
            out.append(f"They differ on {r['label']} ({vals}; tolerance {r['tolerance']}){note}.")
        key = {r["metric"]: r["flag"] for r in rows}
        if all(key.get(k) == "pass" for k in ("distance_m", "lateral_m", "heading_error_deg", "flipped")):
            out.append(f"The gait transfers: it walks the same distance in the same direction on every engine "
                       f"(reference {ref}).")
        elif key.get("distance_m") == "warn":
            d = ", ".join(f"{e} {_fmt(metrics[e]['distance_m'], 'm')}" for e in engines)
            out.append(f"The gait does not transfer as is: the forward distance differs ({d}).")
    for e in engines:
        m = metrics[e]
        ratio = _num(m.get("slip_distance_ratio"))
        share = _num(m.get("slip_share_mean"))
        eps = (report.get("episodes") or {}).get(e) or [m]
        n_flip, n_fell = sum(bool(x["flipped"]) for x in eps), sum(bool(x["fell"]) for x in eps)
        of = f" in {n_flip} of {len(eps)} episodes" if len(eps) > 1 else ""
        if n_flip:
            out.append(f"On {e} the robot flipped over{of}.")
        elif n_fell:
            of = f" in {n_fell} of {len(eps)} episodes" if len(eps) > 1 else ""
            out.append(f"On {e} the body fell (dropped below half its start height){of}.")
        if n_flip == len(eps):
            continue  # slip per distance means nothing for a robot on its back
        if ratio is None:
            out.append(f"On {e} the robot barely moved, so foot slip cannot be set against distance.")
        elif ratio >= SLIP_RELIES:
            out.append(f"On {e} the gait's speed relies on foot sliding: each touching foot slid on average "
                       f"{ratio * 100:.0f} % of the distance the body travelled ({_fmt(share * 100 if share is not None else None, '%')} "
                       f"of stance time above {SLIP_SPEED_THRESHOLD} m/s).")
        elif ratio >= SLIP_NOTICEABLE:
            out.append(f"On {e} the feet slide noticeably: each slid on average {ratio * 100:.0f} % of the "
                       f"distance travelled ({_fmt(share * 100 if share is not None else None, '%')} of stance time slipping).")
        else:
            out.append(f"On {e} the feet mostly grip: slip is {ratio * 100:.0f} % of the distance travelled.")
    sweeps = report.get("sweeps") or {}
    for e, points in (sweeps.get("friction") or {}).items():
        if len(points) < 2:
            continue
        nominal = _num(metrics[e]["distance_m"])
        lo, hi = points[0], points[-1]
        dlo, dhi = _num(lo["distance_m"]), _num(hi["distance_m"])
        if nominal is None or dlo is None or dhi is None:
            continue
        if dlo > max(nominal, dhi) + 0.05:
            out.append(f"On {e} the gait goes further on a slippery floor (friction x{lo['factor']:g}: "
                       f"{_fmt(dlo, 'm')} vs {_fmt(nominal, 'm')} nominal): it gains from sliding (feet that "
                       "drag or skate brake it less when grip is low).")
        elif nominal > 0.05 and dlo < 0.5 * nominal:
            out.append(f"On {e} the gait needs grip: at friction x{lo['factor']:g} it covers "
                       f"{_fmt(dlo, 'm')} ({dlo / nominal * 100:.0f} % of nominal).")
        else:
            out.append(f"On {e} the distance holds up from friction x{lo['factor']:g} to x{hi['factor']:g} "
                       f"({_fmt(dlo, 'm')} to {_fmt(dhi, 'm')}).")
        if any(p.get("flipped") for p in points):
            bad = ", ".join(f"x{p['factor']:g}" for p in points if p.get("flipped"))
            out.append(f"On {e} the robot flips at friction {bad}.")
    for e, points in (sweeps.get("timestep") or {}).items():
        d = [_num(p["distance_m"]) for p in points]
        d = [x for x in d if x is not None]
        if len(d) < 2:
            continue
        scale = max(abs(_num(metrics[e]["distance_m"]) or 0.0), 0.1)
        change = (max(d) - min(d)) / scale
        steps = ", ".join(f"{p['timestep'] * 1000:g} ms: {_fmt(_num(p['distance_m']), 'm')}" for p in points)
        if change > TIMESTEP_SENSITIVE:
            out.append(f"On {e} the result depends on the integrator step ({steps}; {change * 100:.0f} % change).")
        else:
            out.append(f"On {e} the result is converged in the timestep ({steps}).")
    return out


# ----------------------------------------------------------------------------- gait report
@dataclass
class Options:
    """Options of a validation.

    Attributes:
        backends: engines; the first is the reference of the differences.
        seeds: episodes per engine (1: the nominal one only; see the module docstring).
        noise_std: servo-command noise of the extra seeds [rad].
        sweeps: run the friction and timestep sweeps; frictions: factors; timesteps: [s].
        backend_config: options given to every backend.
        top_k: gaits of a run to score (RUN_DIR mode).
    """

    backends: tuple = ("mujoco", "pybullet")
    seeds: int = 1
    noise_std: float = DEFAULT_NOISE_STD
    sweeps: bool = True
    frictions: tuple = DEFAULT_FRICTIONS
    timesteps: tuple = DEFAULT_TIMESTEPS
    backend_config: dict = field(default_factory=dict)
    top_k: int = 10

    def __post_init__(self):
        if not self.backends:
            raise ConfigError("validate: give at least one backend")
        if len(set(self.backends)) != len(self.backends):
            raise ConfigError(f"validate: backend listed twice in {','.join(self.backends)}")
        if self.seeds < 1:
            raise ConfigError(f"validate: --seeds must be >= 1, got {self.seeds}")
        if not 0 <= self.noise_std <= 1:
            raise ConfigError(f"validate: noise std must be in [0, 1] rad, got {self.noise_std}")
        if self.top_k < 1:
            raise ConfigError(f"validate: --top-k must be >= 1, got {self.top_k}")
        for f in self.frictions:
            if not 0 < f <= 10:
                raise ConfigError(f"validate: friction factor {f} must be in (0, 10]")
        for ts in self.timesteps:
            if not 0 < ts <= 0.05:
                raise ConfigError(f"validate: timestep {ts} s must be in (0, 0.05]")


def check_timesteps(timesteps, control_dt: float) -> None:
    for ts in timesteps:
        n = round(control_dt / ts)
        if n < 1 or abs(n * ts - control_dt) > 1e-9:
            raise ConfigError(f"validate: timestep {ts * 1000:g} ms does not divide the control period "
                              f"{control_dt * 1000:g} ms; use divisors such as 1, 2, 5 ms")


@dataclass
class GaitReport:
    """A gait's validation: the JSON-ready ``data`` and the nominal rollouts (per engine) for plots."""

    data: dict
    nominal: dict  # engine -> SimResult (all seeds)
    robot: Any = None


def _episode_metrics(sim: SimResult) -> list[dict]:
    return [sim.metrics(i) for i in range(len(sim.rows))]


def validate_gait(subject: Subject, options: Options, registry=None, progress=None) -> GaitReport:
    """Run ``subject`` on every engine (with seeds and sweeps) and compare; see the module docstring."""
    from gaitlab.core.plugins import get_registry

    registry = registry or get_registry()
    say = progress or (lambda msg: None)
    if options.sweeps:
        check_timesteps(options.timesteps, subject.control_dt)
    seeds = (None,) + tuple(range(1, options.seeds))
    t0 = time.perf_counter()
    timing: dict[str, float] = {}
    metrics, spread, per_episode, nominal = {}, {}, {}, {}
    sweeps: dict[str, dict] = {"friction": {}, "timestep": {}}
    with Engines(registry, options.backend_config) as engines:
        for e in options.backends:
            t1 = time.perf_counter()
            say(f"{e}: {len(seeds)} episode(s) of {subject.duration:g} s")
            sim = simulate(subject, engines, e, registry, noise_seeds=seeds, noise_std=options.noise_std)
            eps = _episode_metrics(sim)
            nominal[e] = sim
            per_episode[e] = eps
            metrics[e], spread[e] = aggregate(eps) if len(eps) > 1 else (eps[0], {})
            if options.sweeps:
                pts = []
                for f in options.frictions:
                    if f == 1.0:
                        m = eps[0]
                    else:
                        s = simulate(subject, engines, e, registry, extra_defects=({"name": "friction", "factor": f},))
                        m = s.metrics(0)
                    pts.append({"factor": f, **_sweep_point(m)})
                sweeps["friction"][e] = pts
                default_ts = engines.get(e).timestep
                pts = []
                for ts in options.timesteps:
                    if math.isclose(ts, default_ts):
                        m = eps[0]
                    else:
                        s = simulate(subject, engines, e, registry, backend_config={"timestep": ts})
                        m = s.metrics(0)
                    pts.append({"timestep": ts, **_sweep_point(m)})
                sweeps["timestep"][e] = pts
            timing[e] = round(time.perf_counter() - t1, 3)
    robot = next(iter(nominal.values())).robot
    data = {
        "schema": SCHEMA,
        "kind": "gait",
        "subject": subject.describe(),
        "robot": {"name": robot.name, "mass_kg": robot.total_mass, "legs": list(robot.leg_names),
                  "present": [bool(x) for x in robot.present]},
        "backends": list(options.backends),
        "seeds": options.seeds,
        "noise_std": options.noise_std if options.seeds > 1 else 0.0,
        "slip_threshold_mps": SLIP_SPEED_THRESHOLD,
        "tolerances": {k: {"label": t.label, "unit": t.unit, "abs": t.abs, "rel": t.rel, "boolean": t.boolean}
                       for k, t in TOLERANCES.items()},
        "metrics": metrics,
        "spread": spread,
        "episodes": per_episode,
        "comparison": compare(metrics, spread if options.seeds > 1 else None),
        "sweeps": sweeps if options.sweeps else None,
        "timing_s": {**timing, "total": round(time.perf_counter() - t0, 3)},
    }
    data["verdict"] = verdict(data)
    return GaitReport(data=data, nominal=nominal, robot=robot)


def _sweep_point(m: dict) -> dict:
    return {k: m[k] for k in ("distance_m", "lateral_m", "slip_distance_ratio", "slip_share_mean",
                              "slip_speed_mean_mps", "cot", "flipped")}


# ----------------------------------------------------------------------------- run folders
@dataclass
class RunEntry:
    path: Path
    config: Any
    gaits: list  # gait-file dicts, best first


def load_run(path, top_k: int) -> RunEntry:
    """A run folder's config and its top-k gaits (``top_gaits.json``, else ``best_gait.json``)."""
    from gaitlab.core.gait import gait_from_json, load_gait
    from gaitlab.core.runner import RunConfig
    from gaitlab.core.runstore import BEST_GAIT, RunStore

    store = RunStore(path)
    cfg = RunConfig.from_dict(store.read_config())
    gaits = store.read_top_gaits()
    if gaits:
        gaits = [gait_from_json(g, where=f"{path}/top_gaits.json") for g in gaits[:top_k]]
    elif (Path(path) / BEST_GAIT).is_file():
        gaits = [load_gait(Path(path) / BEST_GAIT)]
    else:
        raise ConfigError(f"run folder {str(path)!r} has no gaits yet (no top_gaits.json or best_gait.json)")
    return RunEntry(Path(path), cfg, gaits)


def run_subject(entry: RunEntry, duration: float | None = None) -> Subject:
    """The run's top gaits as one Subject with (K, P) params (they share controller, robot and damage).

    Every gait runs for ``duration`` (default: the run's configured episode length), so the engines
    and the gaits are compared on equal episodes even where the optimizer jittered t_max.
    """
    g0 = entry.gaits[0]
    params = np.stack([np.asarray(g.params, dtype=float) for g in entry.gaits])
    return Subject(label=f"{entry.path.name}", controller=g0.controller, params=params,
                   controller_config=g0.controller_config, robot=g0.robot, defects=list(g0.defects),
                   duration=duration if duration is not None else entry.config.duration, control_dt=g0.control_dt,
                   source={"run": str(entry.path), "backend": entry.config.backend,
                           "optimizer": entry.config.optimizer, "fitness": entry.config.fitness})


def validate_runs(paths: list, options: Options, duration: float | None = None, registry=None,
                  progress=None) -> dict:
    """Score the top-k gaits of each run on every engine: rank correlation per run, transfer matrix."""
    from gaitlab.core.plugins import get_registry

    registry = registry or get_registry()
    say = progress or (lambda msg: None)
    runs = []
    with Engines(registry, options.backend_config) as engines:
        for path in paths:
            entry = load_run(path, options.top_k)
            subject = run_subject(entry, duration)
            fitness = registry.get("fitness", entry.config.fitness)(entry.config.fitness_config)
            scores, distances, slip = {}, {}, {}
            for e in options.backends:
                say(f"{entry.path.name}: {len(entry.gaits)} gait(s) on {e}")
                sim = simulate(subject, engines, e, registry)
                scores[e] = [float(x) for x in fitness(sim.rollout)]
                ms = _episode_metrics(sim)
                distances[e] = [m["distance_m"] for m in ms]
                slip[e] = [m["slip_distance_ratio"] for m in ms]
            origin = entry.config.backend
            recorded = [float(g.scores.get(origin, float("nan"))) for g in entry.gaits]
            recorded_duration = [float(g.duration) for g in entry.gaits]
            ref = origin if origin in options.backends else options.backends[0]
            rank = {e: spearman(scores[ref], scores[e]) for e in options.backends if e != ref}
            runs.append({
                "path": str(entry.path), "name": entry.path.name, "origin": origin,
                "fitness": entry.config.fitness, "fitness_config": entry.config.fitness_config,
                "defects": subject.defects, "k": len(entry.gaits), "duration_s": subject.duration,
                "recorded": recorded, "recorded_duration_s": recorded_duration, "scores": scores, "distance_m": distances, "slip_distance_ratio": slip,
                "spearman": rank, "reference": ref,
            })
    matrix = {r["name"]: {e: r["scores"][e][0] for e in options.backends} for r in runs}
    origins = sorted({r["origin"] for r in runs})
    by_origin = {o: {e: float(np.mean([r["scores"][e][0] for r in runs if r["origin"] == o]))
                     for e in options.backends} for o in origins}
    data = {"runs": runs, "transfer": matrix, "transfer_by_origin": by_origin, "backends": list(options.backends)}
    data["verdict"] = run_verdict(data)
    return data


def run_verdict(runs_data: dict) -> list[str]:
    out = []
    for r in runs_data["runs"]:
        for e, rho in r["spearman"].items():
            if rho is None:
                out.append(f"{r['name']}: rank correlation {r['reference']} vs {e} undefined ({r['k']} gait(s) or ties).")
                continue
            word = ("keeps its ordering" if rho >= 0.7 else "partly keeps its ordering" if rho >= 0.3
                    else "does not keep its ordering")
            out.append(f"{r['name']} (evolved on {r['origin']}): the ranking of its {r['k']} best gaits "
                       f"{word} on {e} (Spearman rho = {rho:.2f}).")
        best = {e: r["scores"][e][0] for e in r["scores"]}
        if r["origin"] in best:
            home = best[r["origin"]]
            for e, v in best.items():
                if e != r["origin"]:
                    out.append(f"{r['name']}: its best gait scores {v:.3f} on {e} against {home:.3f} on "
                               f"{r['origin']} ({(v - home):+.3f}).")
    return out


# ----------------------------------------------------------------------------- writing
def default_out(label: str, parent: str | Path = "reports") -> Path:
    from gaitlab.core.runstore import default_run_dir

    return default_run_dir(parent, f"validate-{label}")


def json_ready(obj):
    """Replace NaN / inf by None and numpy scalars by Python ones, recursively."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_report(out: str | Path, gait: GaitReport | None = None, runs: dict | None = None,
                 title: str = "gaitlab validation", command: list | None = None) -> dict[str, Path]:
    """Write ``report.html`` (self-contained), ``report.md``, ``report.json`` and the PNG figures into ``out``.

    Returns the written files by name.
    """
    import json

    from gaitlab.core.runstore import versions
    from gaitlab.reports import html, plots

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, str, bytes]] = []  # (file name, caption, png)
    if gait is not None:
        figures += plots.gait_figures(gait)
    if runs is not None:
        figures += plots.run_figures(runs)
    meta = {"title": title, "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "versions": versions(), "command": list(command or [])}
    data = json_ready({"meta": meta, "gait": gait.data if gait else None, "runs": runs,
                       "figures": [f for f, _, _ in figures]})
    files = {}
    for name, _, png in figures:
        (out / name).write_bytes(png)
        files[name] = out / name
    (out / "report.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    (out / "report.html").write_text(html.render_html(data, figures), encoding="utf-8")
    (out / "report.md").write_text(html.render_markdown(data, figures), encoding="utf-8")
    for name in ("report.json", "report.html", "report.md"):
        files[name] = out / name
    return files


def replace_duration(subject: Subject, duration: float | None) -> Subject:
    return subject if duration is None else replace(subject, duration=float(duration))
