"""The two validations: :func:`validate_gait` (one gait on every engine, with seeds and sweeps) and
:func:`validate_runs` (the top gaits of run folders on every engine). They simulate through
:mod:`~gaitlab.reports.validation.simulate`, compute with :mod:`~gaitlab.reports.validation.stats`
and conclude with :mod:`~gaitlab.reports.validation.verdict`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.engine.metrics import SLIP_SPEED_THRESHOLD
from gaitlab.engine.multi import describe_search, parse_backends, search_key
from gaitlab.reports.validation.simulate import Engines, SimResult, simulate
from gaitlab.reports.validation.stats import TOLERANCES, aggregate, compare, spearman
from gaitlab.reports.validation.subject import Options, Subject, check_timesteps, load_run, run_subject
from gaitlab.reports.validation.verdict import run_verdict, verdict

SCHEMA = "gaitlab.validation/1"


class _Steps:
    """Reports each step of a validation as ``progress(what, done, total)``: ``what`` is starting and
    ``done`` steps of ``total`` are finished (a final call with ``done == total`` and ``what == "done"``)."""

    def __init__(self, progress, total: int):
        self.progress, self.total, self.done = progress, int(total), -1

    def __call__(self, what: str) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(what, min(self.done, self.total), self.total)

    def finish(self) -> None:
        self.done = self.total
        if self.progress is not None:
            self.progress("done", self.total, self.total)


@dataclass
class GaitReport:
    """A gait's validation: the JSON-ready ``data`` and the nominal rollouts (per engine) for plots."""

    data: dict
    nominal: dict  # engine -> SimResult (all seeds)
    robot: Any = None


def _sweep_point(m: dict, failure: str | None) -> dict:
    point = {k: m[k] for k in ("distance_m", "lateral_m", "slip_distance_ratio", "slip_share_mean",
                               "slip_speed_mean_mps", "cot", "flipped")}
    point["failure"] = failure
    return point


#: Standing-height test: the robot holds its initial pose this long [s]; the height is the mean of the last 0.2 s.
STAND_DURATION = 1.0


def model_summary(backend, robot, control_dt: float = 0.01) -> dict:
    """What ``backend`` loads for ``robot``: total mass [kg] (the engine's own sum where the backend tells
    it), actuated joints, the standing height [m] (base height after holding the initial pose for
    ``STAND_DURATION``) and the engine's approximations of the model (:meth:`Backend.model_approximations`)."""
    import numpy as np

    model = backend.build(robot)
    mass = backend.model_mass(model)
    n = int(round(STAND_DURATION / control_dt))
    targets = np.broadcast_to(robot.initial_joint_angles(), (1, n, robot.n_joints)).copy()
    ro = backend.rollout(model, targets, control_dt)
    tail = max(1, int(round(0.2 / control_dt)))
    return {"mass_kg": float(mass) if mass is not None else float(robot.total_mass),
            "joints": int(np.sum(robot.joint_present)), "legs": int(np.sum(robot.present)),
            "standing_height_m": float(np.mean(ro.base_pos[0, -tail:, 2])),
            "approximations": list(backend.model_approximations(model))}


def validate_gait(subject: Subject, options: Options, registry=None, progress=None) -> GaitReport:
    """Run ``subject`` on every engine (with seeds and sweeps) and compare; see :mod:`gaitlab.reports.validation`.

    ``progress(what, done, total)``, if given, is called before each batch of episodes (``done`` of
    ``total`` batches finished) and once at the end.

    ``data["failures"][engine]`` lists each episode's failure (``"unstable"``, ``"flipped"`` or None) as
    a run would record it; sweep points carry theirs as ``"failure"``.
    """
    from gaitlab.engine.registry import get_registry

    registry = registry or get_registry()
    if options.sweeps:
        check_timesteps(options.timesteps, subject.control_dt)
    seeds = (None,) + tuple(range(1, options.seeds))
    t0 = time.perf_counter()
    timing: dict[str, float] = {}
    metrics, spread, per_episode, nominal, failures = {}, {}, {}, {}, {}
    sweeps: dict[str, dict] = {"friction": {}, "timestep": {}}
    with Engines(registry, options.backend_config) as engines:
        plan = {e: 2 + (sum(f != 1.0 for f in options.frictions)
                        + sum(not math.isclose(ts, engines.get(e).timestep) for ts in options.timesteps)
                        if options.sweeps else 0) for e in options.backends}
        say = _Steps(progress, sum(plan.values()))
        for e in options.backends:
            t1 = time.perf_counter()
            say(f"{e}: {len(seeds)} episode(s) of {subject.duration:g} s")
            sim = simulate(subject, engines, e, registry, noise_seeds=seeds, noise_std=options.noise_std)
            eps = sim.episode_metrics()
            nominal[e] = sim
            per_episode[e] = eps
            failures[e] = sim.failures
            metrics[e], spread[e] = aggregate(eps) if len(eps) > 1 else (eps[0], {})
            if options.sweeps:
                pts = []
                for f in options.frictions:
                    if f == 1.0:
                        s = sim
                    else:
                        say(f"{e}: friction x{f:g}")
                        s = simulate(subject, engines, e, registry, extra_defects=({"name": "friction", "factor": f},))
                    pts.append({"factor": f, **_sweep_point(s.metrics(0), s.failures[0])})
                sweeps["friction"][e] = pts
                default_ts = engines.get(e).timestep
                pts = []
                for ts in options.timesteps:
                    if math.isclose(ts, default_ts):
                        s = sim
                    else:
                        say(f"{e}: timestep {ts * 1000:g} ms")
                        s = simulate(subject, engines, e, registry, backend_config={"timestep": ts})
                    pts.append({"timestep": ts, **_sweep_point(s.metrics(0), s.failures[0])})
                sweeps["timestep"][e] = pts
            timing[e] = round(time.perf_counter() - t1, 3)
        robot = next(iter(nominal.values())).robot
        models = {}
        for e in options.backends:
            say(f"{e}: standing height")
            models[e] = model_summary(engines.get(e), nominal[e].robot, subject.control_dt)
        say.finish()
    data = {
        "schema": SCHEMA,
        "kind": "gait",
        "subject": subject.describe(),
        "robot": {"name": robot.name, "mass_kg": robot.total_mass, "legs": list(robot.leg_names),
                  "present": [bool(x) for x in robot.present], "joints": robot.n_joints},
        "models": models,
        "backends": list(options.backends),
        "seeds": options.seeds,
        "noise_std": options.noise_std if options.seeds > 1 else 0.0,
        "slip_threshold_mps": SLIP_SPEED_THRESHOLD,
        "tolerances": {k: {"label": t.label, "unit": t.unit, "abs": t.abs, "rel": t.rel, "boolean": t.boolean}
                       for k, t in TOLERANCES.items()},
        "metrics": metrics,
        "spread": spread,
        "episodes": per_episode,
        "failures": failures,
        "comparison": compare(metrics, spread if options.seeds > 1 else None),
        "sweeps": sweeps if options.sweeps else None,
        "timing_s": {**timing, "total": round(time.perf_counter() - t0, 3)},
    }
    data["verdict"] = verdict(data)
    return GaitReport(data=data, nominal=nominal, robot=robot)


def validate_runs(paths: list, options: Options, duration: float | None = None, registry=None,
                  progress=None) -> dict:
    """Score the top-k gaits of each run on every engine with the run's own fitness: rank correlation
    per run, transfer matrix, and each gait's failure (``failures[engine]``) as a run records it.
    ``progress(what, done, total)`` as in :func:`validate_gait` (one step per run and engine)."""
    from gaitlab.engine.registry import get_registry

    registry = registry or get_registry()
    say = _Steps(progress, len(paths) * len(options.backends))
    runs = []
    with Engines(registry, options.backend_config) as engines:
        for path in paths:
            entry = load_run(path, options.top_k)
            subject = run_subject(entry, duration)
            fitness = registry.get("fitness", entry.config.fitness)(entry.config.fitness_config)
            scores, distances, slip, failures = {}, {}, {}, {}
            for e in options.backends:
                say(f"{entry.path.name}: {len(entry.gaits)} gait(s) on {e}")
                sim: SimResult = simulate(subject, engines, e, registry, fitness=fitness)
                scores[e] = [float(x) for x in sim.scores]
                ms = sim.episode_metrics()
                distances[e] = [m["distance_m"] for m in ms]
                slip[e] = [m["slip_distance_ratio"] for m in ms]
                failures[e] = sim.failures
            origin = entry.config.backend  # "mujoco,pybullet" for a gait evolved on both
            searched = search_key(entry.config)  # the score its optimizer saw
            recorded = [float(g.scores.get(searched, float("nan"))) for g in entry.gaits]
            recorded_duration = [float(g.duration) for g in entry.gaits]
            home = parse_backends(origin)[0]
            ref = home if home in options.backends else options.backends[0]
            rank = {e: spearman(scores[ref], scores[e]) for e in options.backends if e != ref}
            runs.append({
                "path": str(entry.path), "name": entry.path.name, "origin": origin,
                "evolved_with": describe_search(entry.config), "search_key": searched,
                "fitness": entry.config.fitness, "fitness_config": entry.config.fitness_config,
                "defects": subject.defects, "k": len(entry.gaits), "duration_s": subject.duration,
                "recorded": recorded, "recorded_duration_s": recorded_duration, "scores": scores,
                "distance_m": distances, "slip_distance_ratio": slip, "failures": failures,
                "spearman": rank, "reference": ref,
            })
    say.finish()
    matrix = {r["name"]: {e: r["scores"][e][0] for e in options.backends} for r in runs}
    origins = sorted({r["origin"] for r in runs})
    by_origin = {o: {e: float(np.mean([r["scores"][e][0] for r in runs if r["origin"] == o]))
                     for e in options.backends} for o in origins}
    data = {"runs": runs, "transfer": matrix, "transfer_by_origin": by_origin, "backends": list(options.backends)}
    data["verdict"] = run_verdict(data)
    return data
