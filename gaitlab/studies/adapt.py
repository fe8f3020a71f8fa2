"""Damage recovery: ``gaitlab adapt`` (one recovery from a map) and ``gaitlab bench adapt`` (many).

Every recovery is an ordinary run folder (the optimizer, the damaged robot, one evaluation per trial
for ``ite``), so it can be resumed, reported and validated like any run. The benchmark lays them out as
``<out>/runs/<scenario>/<optimizer>-s<seed>/`` and, for each scenario, scores the references once:

* ``intact_tripod``: the controller's tripod preset on the intact robot;
* ``intact_map_best``: the map's best gait on the intact robot (IT&E's "intact performance");
* ``damaged_tripod`` / ``damaged_map_best``: the same gaits on the damaged robot, before any adaptation.

From each run's ``evaluations.jsonl`` it takes the best score so far after every evaluation (only
episodes of the scenario's base length: the GA's jittered generations are not comparable), and reports
the best after k evaluations, the evaluations and wall time to 90 % and 100 % of the intact reference,
and the final share. ``summary.json`` holds everything; the Markdown table and plots are made from it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.runs.build import build_components
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import resume_run, start_run
from gaitlab.runs.resolved import check_resolved, study_advice
from gaitlab.runs.store import RunStore
from gaitlab.studies.links import report_run, reports_section

#: Published recoveries over the 21 one- and two-leg losses of the hexapod, by group (S1: one leg, S2: two
#: opposite legs, S3: two legs one apart, S4: two adjacent legs): median trials, median share of the best
#: intact gait, of the intact tripod, and the share of runs ending at >= 90 % of the tripod.
PUBLISHED = {
    "Mailer et al. 2021, 20k map": {"engine": "PyBullet", "trials": (2, 3, 8, 24), "share_best": (0.97, 0.97, 0.89, 0.59),
                                    "share_tripod": "104-172 %", "runs_at_90_tripod": 0.91},
    "Mailer et al. 2021, 40k map": {"engine": "PyBullet", "trials": (2, 3, 7, 18), "share_best": (0.97, 0.97, 0.89, 0.67),
                                    "share_tripod": "104-172 %", "runs_at_90_tripod": 0.91},
    "Cully et al. 2015": {"engine": "their own simulator (ODE)", "trials": (2, 3, 8, 20), "share_best": None, "share_tripod": None, "runs_at_90_tripod": None},
}
GROUPS = ("S1", "S2", "S3", "S4")
#: Evaluation counts at which the best score is reported.
CHECKPOINTS = (1, 2, 3, 5, 8, 10, 16, 20, 32, 64, 128, 160, 320, 640)
STUDY_DURATION = 10.0


def score_params(cfg: RunConfig, params: np.ndarray) -> np.ndarray:
    """(B,) scores of (B, P) ``params`` in the episode of ``cfg`` (robot, damage, controller, backend)."""
    from gaitlab.engine.registry import get_registry

    comps = build_components(dataclasses.replace(cfg, executor="auto"), get_registry())
    try:
        return comps.evaluator(np.atleast_2d(params)).scores
    finally:
        comps.close()


def map_run_config(bmap, scenario: str, trials: int, seed: int = 0, backend: str | None = None,
                   duration: float | None = None, defects: tuple = (), optimizer_config: dict | None = None,
                   name: str = "", optimizer: str = "ite", fidelity: str = "reference") -> RunConfig:
    """The RunConfig of a recovery that searches ``bmap`` (``ite``: ``trials`` generations of one trial; others:
    ``trials`` generations): the map's controller and episode, the damaged robot; the trials on ``backend``
    (default: the map's ``trial_backend``, the first engine it was scored on) at its ``fidelity`` profile."""
    opt = {"map": bmap.source, **(optimizer_config or {})}
    return RunConfig(backend=backend or bmap.trial_backend, controller=bmap.controller,
                     controller_config=dict(bmap.controller_config), optimizer=optimizer, optimizer_config=opt,
                     fitness=bmap.fitness, fitness_config=dict(bmap.fitness_config),
                     robot=bmap.robot, scenario=scenario, defects=tuple(defects), generations=int(trials), seed=seed,
                     duration=float(duration if duration is not None else bmap.duration),
                     control_dt=bmap.control_dt, name=name, fidelity=fidelity)


# ------------------------------------------------------------------------------------------ bench
@dataclass(frozen=True)
class OptimizerSpec:
    """``NAME[:k=v,...]``: an optimizer and its options (``ga:init=random``)."""

    label: str
    name: str
    options: dict = field(default_factory=dict)

    @classmethod
    def parse(cls, text: str) -> OptimizerSpec:
        from gaitlab.api.config import parse_kv

        name, _, rest = text.partition(":")
        name = name.strip()
        if not name:
            raise ConfigError(f"optimizer {text!r}: expected NAME[:key=value,...]")
        return cls(text.strip(), name, parse_kv(rest, f"optimizer {text!r}"))

    @property
    def safe(self) -> str:
        import re

        return re.sub(r"[^A-Za-z0-9_.-]+", "-", self.label).strip("-")


def batch_size(registry, spec: OptimizerSpec) -> int:
    """Evaluations per generation of an optimizer with these options (1 for trial-by-trial ones)."""
    from gaitlab.api.config import build_config

    cls = registry.get("optimizer", spec.name)
    conf = build_config(cls.Config, spec.options, f"optimizer {spec.label!r}")
    fields = {f.name for f in dataclasses.fields(conf)}
    for attr in ("pop_size", "batch_size"):
        if attr in fields:
            value = getattr(conf, attr)
            if value is None:
                raise ConfigError(f"optimizer {spec.label!r}: give {attr}=N, so that a budget of evaluations "
                                  "is a number of generations")
            return int(value)
    return 1


def default_duration(scenario: str, bmap) -> float:
    """The study's 10 s for its scenarios, the map's episode length otherwise."""
    return STUDY_DURATION if scenario.startswith("study") else bmap.duration


def best_curve(store: RunStore, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """(E,) best score so far after each of a run's E evaluations (episodes of other lengths carry the previous
    best) and (E,) the run's wall time [s] when each was known (its generation's end)."""
    rows = store.read_evaluations()
    wall = np.cumsum([m.get("wall_s", 0.0) for m in store.read_metrics()])
    best, out, t = -np.inf, [], []
    for r in rows:
        if abs(float(r["duration"]) - duration) < 1e-9 and np.isfinite(r["score"]):
            best = max(best, float(r["score"]))
        out.append(best)
        g = int(r["generation"])
        t.append(float(wall[g]) if g < len(wall) else float("nan"))
    return np.asarray(out, dtype=float), np.asarray(t, dtype=float)


def first_reaching(curve: np.ndarray, target: float) -> int | None:
    """1-based evaluation count at which ``curve`` first reaches ``target`` (None if never)."""
    hit = np.flatnonzero(curve >= target)
    return int(hit[0]) + 1 if hit.size else None


def _comparable(config: dict) -> dict:
    """A run config as JSON data, less where it ran (executor, workers) and its label."""
    data = json.loads(json.dumps(config))
    return {k: v for k, v in data.items() if k not in ("executor", "workers", "executor_config", "name")}


def _run_one(cfg: RunConfig, path: Path):
    """Run ``cfg`` into ``path``, or continue the run already there if it was made with the same settings and
    its plugins still resolve them to the options it recorded (:func:`gaitlab.runs.resolved.check_resolved`:
    a run made under another default is refused, finished or not)."""
    if (path / "config.json").is_file():
        store = RunStore(path)
        stored = store.read_config()
        if _comparable(stored) != _comparable(cfg.to_dict()):
            raise ConfigError(f"{str(path)!r} holds a run made with other settings (budget, noise, duration, map, "
                              "backend or fidelity): benchmark into another --out folder")
        status = store.read_status()
        done = len(store.read_metrics())
        if status.get("state") == "complete" or done >= cfg.generations:  # finished: read, don't resume
            from gaitlab.engine.registry import get_registry

            check_resolved(store, RunConfig.from_dict(stored), get_registry(), study_advice)
            return _Finished(status.get("stop_reason", "generations"))
        return resume_run(path, advice=study_advice)
    return start_run(cfg, out=path)


@dataclass
class _Finished:
    """What ``_run_one`` says of a run folder that was already complete."""

    stop_reason: str


def references(scenario: str, duration: float, bmap, backend: str, registry, cache: dict,
               fidelity: str = "reference") -> dict[str, float]:
    """Scores [fitness units: m for ``distance``] of the tripod preset and of the map's best gait on the intact
    and on the damaged robot, in ``duration`` [s] episodes on ``backend`` at its ``fidelity`` profile: keys
    ``intact_tripod``, ``damaged_tripod``, ``intact_map_best``, ``damaged_map_best`` (cached per scenario,
    duration, backend and fidelity)."""
    key = f"{scenario}|{duration}|{backend}|{fidelity}"
    if key in cache:
        return cache[key]
    out = {}
    base = RunConfig(backend=backend, robot=bmap.robot, duration=duration, control_dt=bmap.control_dt,
                     fidelity=fidelity)
    tripod = registry.get("controller", base.controller)
    from gaitlab.engine.robots import build_robot

    tri = tripod(build_robot(bmap.robot), base.controller_config).preset("tripod")
    best = bmap.solutions[bmap.best()]
    for label, scen in (("intact", "intact"), ("damaged", scenario)):
        out[f"{label}_tripod"] = float(score_params(dataclasses.replace(base, scenario=scen), tri)[0])
        mcfg = dataclasses.replace(base, scenario=scen, controller=bmap.controller,
                                   controller_config=dict(bmap.controller_config))
        out[f"{label}_map_best"] = float(score_params(mcfg, best)[0])
    cache[key] = out
    return out


def run_bench(scenarios: list[str], optimizers: list[str], seeds: list[int], budget: int, out: str | Path,
              bmap, backend: str = "mujoco", duration: float | None = None, noise: float = 0.0,
              progress=None, run_report=None, fidelity: str = "reference") -> dict[str, Any]:
    """Run every scenario x optimizer x seed (resuming unfinished runs) and summarise them -> summary dict.

    Args:
        scenarios: scenario names (families expanded by the caller).
        optimizers: ``NAME[:k=v]`` specs; ``ite`` uses ``bmap``, the others the study's ``sincos`` law.
        seeds: run seeds. budget: evaluations per run (rounded up to whole generations).
        out: the benchmark folder. bmap: the BehaviourMap. duration: episode length [s] (default: 10 s for
            the study's scenarios, the map's episode length otherwise).
        noise: std of servo-command noise [rad] added to every trial (``noise:std=..,seed=<run seed>``), so
            that seeds differ for deterministic searches; 0 for none. The references are scored on the
            nominal (noise-free) robot.
        fidelity: the engine's fidelity profile of every trial and reference (default: its reference step;
            ``fine``, MuJoCo at 1 ms).
        run_report: called with each run folder once it is complete (to write its report); ``summary.md``
            links each run's report pages that exist (:mod:`gaitlab.studies.links`; ``links`` of a seed's row).

    Returns:
        ``{"budget", "backend", "fidelity", "map", "noise", "rows"}``; a row per scenario x optimizer with the references
        [m], the medians over seeds and ``per_seed`` (each seed's best-so-far curve [m], shares, evaluations
        and wall time [s] to 90 % / 100 % of its reference, stop reason).
    """
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = [OptimizerSpec.parse(o) for o in optimizers]
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.maps import map_label
    from gaitlab.runs.store import versions

    robot = build_robot(bmap.robot, registry)

    def context(rows):  # what the summary records besides its rows: where the map and the trials were scored
        return {"backend": backend, "fidelity": fidelity, "map": map_label(bmap.source), "map_backend": bmap.backend,
                "map_versions": bmap.versions, "noise": noise, "versions": versions(), "groups": group_summary(rows, robot, budget)}

    cache: dict = {}
    rows = []
    total = len(scenarios) * len(specs) * len(seeds)
    done = 0
    for scen in scenarios:
        dur = float(duration) if duration is not None else default_duration(scen, bmap)
        refs = references(scen, dur, bmap, backend, registry, cache, fidelity)
        for spec in specs:
            per_seed = []
            for seed in seeds:
                extra = ({"name": "noise", "std": float(noise), "seed": int(seed)},) if noise > 0 else ()
                path = out / "runs" / scen.replace(":", "_") / f"{spec.safe}-s{seed}"
                gens = max(1, math.ceil(budget / batch_size(registry, spec)))
                searches_map = registry.get("optimizer", spec.name).searches_map
                if searches_map:
                    cfg = map_run_config(bmap, scen, gens, seed, backend, dur, extra, dict(spec.options),
                                         optimizer=spec.name, fidelity=fidelity)
                else:
                    cfg = RunConfig(backend=backend, optimizer=spec.name, optimizer_config=dict(spec.options),
                                    robot=bmap.robot, scenario=scen, defects=extra, generations=gens, seed=seed,
                                    duration=dur, control_dt=bmap.control_dt, fidelity=fidelity)
                result = _run_one(cfg, path)
                store = RunStore(path)
                curve, wall = best_curve(store, dur)
                played = min(len(curve), budget)
                curve, wall = _to_budget(curve[:budget], wall[:budget], budget)
                per_seed.append(_seed_row(curve, wall, refs, searches_map, seed, played))
                per_seed[-1]["stop_reason"] = result.stop_reason
                per_seed[-1]["links"] = report_run(run_report, path, out)
                done += 1
                if progress is not None:
                    progress({"scenario": scen, "optimizer": spec.label, "seed": seed, "done": done, "total": total,
                              **per_seed[-1]})
            rows.append(_summarise(scen, spec, dur, refs, per_seed, budget))
            _write(out, rows, budget, context(rows))
    return {"budget": budget, **context(rows), "rows": rows}


def _to_budget(curve: np.ndarray, wall: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """A run that stopped early (IT&E at its target) keeps its best: the curve extended to the budget with its
    last value, so that medians over seeds and plots never drop the seeds that finished first."""
    if 0 < len(curve) < budget:
        curve = np.concatenate([curve, np.full(budget - len(curve), curve[-1])])
        wall = np.concatenate([wall, np.full(budget - len(wall), wall[-1])])
    return curve, wall


def _seed_row(curve, wall, refs, searches_map: bool, seed, played: int | None = None) -> dict:
    """One seed's statistics from its best-so-far ``curve`` [m] over the budget and ``wall`` [s]; ``played``: the
    evaluations the run played before its optimizer stopped (IT&E's trials to recover; default: all). A map
    searcher's own reference is the map's best intact gait, the others' the intact tripod."""
    ref_key = "intact_map_best" if searches_map else "intact_tripod"
    ref = refs[ref_key]
    tri = refs["intact_tripod"]
    row = {"seed": seed, "evaluations": int(len(curve)), "played": int(len(curve) if played is None else played),
           "final": float(curve[-1]) if len(curve) else float("nan"),
           "curve": [float(x) for x in curve], "reference": ref_key}
    for pct in (90, 100):
        k = first_reaching(curve, pct / 100 * ref)
        row[f"evals_to_{pct}"] = k
        row[f"wall_to_{pct}"] = float(wall[k - 1]) if k else None
        k2 = first_reaching(curve, pct / 100 * tri)
        row[f"evals_to_{pct}_tripod"] = k2
    row["share"] = row["final"] / ref if ref > 0 else float("nan")
    row["share_tripod"] = row["final"] / tri if tri > 0 else float("nan")
    row["best_at"] = {str(k): float(curve[k - 1]) / ref for k in CHECKPOINTS if k <= len(curve)}
    return row


def _median(values) -> float | None:
    """Median of the values (None and NaN left out; -inf, a run with no comparable episode, counts as the worst)."""
    vals = [v for v in values if v is not None and not np.isnan(v)]
    return float(np.median(vals)) if vals else None


def _median_evals(values, budget) -> tuple[float | None, int]:
    """Median of evaluations (or seconds) to a target, counting a run that never reached it as infinite
    (None when more than half never did), and how many reached it."""
    n_hit = sum(v is not None for v in values)
    filled = [v if v is not None else math.inf for v in values]
    med = float(np.median(filled)) if filled else None
    return (None if med is None or not np.isfinite(med) else med), n_hit


def _summarise(scen, spec, dur, refs, per_seed, budget) -> dict:
    out = {"scenario": scen, "optimizer": spec.label, "duration": dur, "seeds": len(per_seed), **refs,
           "reference": per_seed[0]["reference"] if per_seed else "", "per_seed": per_seed}
    out["median_played"] = _median([r.get("played", r["evaluations"]) for r in per_seed])
    out["median_share"] = _median([r["share"] for r in per_seed])
    out["median_share_tripod"] = _median([r["share_tripod"] for r in per_seed])
    for pct in (90, 100):
        out[f"median_evals_to_{pct}"], out[f"reached_{pct}"] = _median_evals([r[f"evals_to_{pct}"] for r in per_seed], budget)
        out[f"median_evals_to_{pct}_tripod"], out[f"reached_{pct}_tripod"] = _median_evals(
            [r[f"evals_to_{pct}_tripod"] for r in per_seed], budget)
        out[f"median_wall_to_{pct}"], _ = _median_evals([r[f"wall_to_{pct}"] for r in per_seed], budget)
    out["median_best_at"] = {k: _median([r["best_at"].get(k) for r in per_seed]) for k in map(str, CHECKPOINTS)
                             if any(k in r["best_at"] for r in per_seed)}
    return out


def markdown_table(rows: list[dict]) -> str:
    """The summary as a Markdown table (medians over seeds).

    Each optimizer is measured against its own intact reference (the map's best gait for a map-based one,
    the tripod for the others) *and* against the intact tripod, the study's reference, in separate columns.
    Evaluations to a target: the median over seeds, a seed that never reached it counting as infinite ("-"
    when more than half never did); in brackets how many seeds reached it. Wall time: the run's own time
    per generation, summed up to the evaluation that reached 90 % (no model building, no I/O). *Played*: the
    median of the evaluations a run played before its optimizer stopped (for IT&E, Cully et al.'s "trials to
    recover": until the best trial reached 90 % of the best prediction), the budget for the others.
    """
    def f(v, fmt="{:g}"):
        return "-" if v is None or not np.isfinite(v) else fmt.format(v)

    def pct(v):
        return "-" if v is None or not np.isfinite(v) else f"{100 * v:.0f} %"

    head = ("| scenario | optimizer | T [s] | seeds | own reference: intact [m] | undamaged gait, damaged robot | "
            "played | median final, % of own reference | evals to 90 % of own (reached) | evals to 100 % of own "
            "(reached) | wall to 90 % of own [s] | median final, % of intact tripod | evals to 90 % of intact tripod "
            "(reached) | evals to 100 % of intact tripod (reached) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        ref_name = "map best" if r["reference"] == "intact_map_best" else "tripod"
        ref = r[r["reference"]]
        und = r["damaged_map_best"] if r["reference"] == "intact_map_best" else r["damaged_tripod"]
        und_pct = f" ({100 * und / ref:.0f} %)" if ref > 0 else ""
        lines.append(
            f"| {r['scenario']} | {r['optimizer']} | {r['duration']:g} | {r['seeds']} | {ref_name} {ref:.3f} | "
            f"{und:.3f}{und_pct} | {f(r.get('median_played'))} | {pct(r['median_share'])} | "
            f"{f(r['median_evals_to_90'])} ({r['reached_90']}/{r['seeds']}) | "
            f"{f(r['median_evals_to_100'])} ({r['reached_100']}/{r['seeds']}) | "
            f"{f(r['median_wall_to_90'], '{:.1f}')} | {pct(r['median_share_tripod'])} | "
            f"{f(r.get('median_evals_to_90_tripod'))} ({r.get('reached_90_tripod', '-')}/{r['seeds']}) | "
            f"{f(r['median_evals_to_100_tripod'])} ({r['reached_100_tripod']}/{r['seeds']}) |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------ groups
def loss_group(scenario: str, robot) -> str | None:
    """Cully et al.'s group of a leg-loss scenario on a six-legged robot: ``S1`` (one leg lost), ``S2`` (two
    opposite legs: three apart around the body), ``S3`` (two legs one apart), ``S4`` (two adjacent legs);
    None for any other damage or robot. Legs are ordered around the body by the angle of their mounts."""
    from gaitlab.engine.scenarios import get_scenario

    legs = list(robot.legs)
    specs = [dict(d) for d in get_scenario(scenario).defects]
    if len(legs) != 6 or not specs or any(d.get("name") != "remove-leg" for d in specs) or len(specs) > 2:
        return None
    ring = sorted(range(6), key=lambda i: math.atan2(legs[i].mount[1], legs[i].mount[0]))
    where = {legs[i].name: ring.index(i) for i in range(6)} | {i: ring.index(i) for i in range(6)}
    try:
        pos = [where[d["leg"]] for d in specs]
    except KeyError:
        return None
    if len(pos) == 1:
        return "S1"
    gap = abs(pos[0] - pos[1])
    return {3: "S2", 2: "S3", 1: "S4"}.get(min(gap, 6 - gap))


def group_summary(rows: list[dict], robot, budget: int) -> list[dict]:
    """Per optimizer and group S1-S4 (:func:`loss_group`), over all its scenarios x seeds: the median trials
    played (IT&E: to its stop), the median trials until the best reached 90 % of the intact tripod (a run that
    never did counts as infinite; None when more than half never did), the median share of the own reference
    (the map's best intact gait for a map searcher) and of the intact tripod, the share of runs ending at >= 90 %
    of the tripod, and the runs that hit the trial cap (played the whole budget without the optimizer's own
    stop)."""
    out = []
    for opt in dict.fromkeys(r["optimizer"] for r in rows):
        for group in GROUPS:
            runs = [seed for r in rows if r["optimizer"] == opt and loss_group(r["scenario"], robot) == group
                    for seed in r["per_seed"]]
            if not runs:
                continue
            at90 = [r["share_tripod"] >= 0.9 for r in runs if np.isfinite(r["share_tripod"])]
            out.append({"optimizer": opt, "group": group, "runs": len(runs),
                        "median_trials": _median([r.get("played", r["evaluations"]) for r in runs]),
                        "median_trials_to_90_tripod": _median_evals([r.get("evals_to_90_tripod") for r in runs],
                                                                    budget)[0],
                        "median_share": _median([r["share"] for r in runs]),
                        "median_share_tripod": _median([r["share_tripod"] for r in runs]),
                        "runs_at_90_tripod": int(sum(at90)),
                        "at_cap": int(sum(r.get("played", 0) >= budget and r.get("stop_reason") != "ite_target"
                                          for r in runs))})
    return out


def trials_to_90(value: float | None, budget: int) -> str:
    """A group's median trials to 90 % of the tripod as a table cell: ``> budget`` when more than half of its
    runs never got there."""
    return f"> {budget}" if value is None else f"{value:g}"


def group_markdown(groups: list[dict], budget: int) -> str:
    """The group table (:func:`group_summary`), with the published numbers (:data:`PUBLISHED`) below it."""
    def pct(v):
        return "-" if v is None or not np.isfinite(v) else f"{100 * v:.0f} %"

    lines = ["| optimizer | group | runs | median trials | median trials to 90 % of tripod | median share of own "
             f"reference | median share of intact tripod | runs >= 90 % of tripod | runs at the cap ({budget}) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for g in groups:
        trials = "-" if g["median_trials"] is None else f"{g['median_trials']:g}"
        lines.append(f"| {g['optimizer']} | {g['group']} | {g['runs']} | {trials} | "
                     f"{trials_to_90(g.get('median_trials_to_90_tripod'), budget)} | {pct(g['median_share'])} | "
                     f"{pct(g['median_share_tripod'])} | {g['runs_at_90_tripod']}/{g['runs']} "
                     f"({100 * g['runs_at_90_tripod'] / g['runs']:.0f} %) | {g['at_cap']} |")
    for opt in dict.fromkeys(g["optimizer"] for g in groups):
        mine = [g for g in groups if g["optimizer"] == opt]
        n = sum(g["runs"] for g in mine)
        if len(mine) == len(GROUPS):
            hit = sum(g["runs_at_90_tripod"] for g in mine)
            lines.append(f"| {opt} | all | {n} | | | | | {hit}/{n} ({100 * hit / n:.0f} %) | "
                         f"{sum(g['at_cap'] for g in mine)} |")
    lines.append("")
    lines.append("| published | median trials S1 / S2 / S3 / S4 | share of best intact S1 / S2 / S3 / S4 | share of "
                 "tripod | runs >= 90 % of tripod |")
    lines.append("|---|---|---|---|---|")
    for name, p in PUBLISHED.items():
        best = " / ".join(f"{100 * v:.0f} %" for v in p["share_best"]) if p["share_best"] else "-"
        runs = f"{100 * p['runs_at_90_tripod']:.0f} %" if p["runs_at_90_tripod"] else "-"
        lines.append(f"| {name} | {' / '.join(map(str, p['trials']))} | {best} | {p['share_tripod'] or '-'} | {runs} |")
    return "\n".join(lines) + "\n"


def _write(out: Path, rows: list[dict], budget: int, context: dict | None = None) -> None:
    from gaitlab.formats.gait import write_json_atomic

    context = dict(context or {})
    groups = context.pop("groups", [])
    write_json_atomic(out / "summary.json", {"schema": "gaitlab.bench_adapt/1", "budget": budget, **context,
                                             "groups": groups, "rows": rows})
    text = ""
    if "map_backend" in context:  # the reality gap: where the map's scores and the trials come from
        text = (f"Map {context['map']} scored on {context['map_backend']}; trials on {context['backend']}"
                f"{' (another engine: the reality-gap protocol)' if context['backend'] not in context['map_backend'].split(',') else ''}"
                f"; servo noise {context['noise']:g} rad.\n\n")
    text += markdown_table(rows)
    if groups:
        text += "\n" + group_markdown(groups, budget)
    text += "\n" + reports_section([([r["scenario"], r["optimizer"]],
                                     [(f"seed {p['seed']}", p.get("links")) for p in r["per_seed"]]) for r in rows],
                                   ["scenario", "optimizer"])
    (out / "summary.md").write_text(text, encoding="utf-8")


#: Panels per row of :func:`plot_bench`'s figure.
PLOT_COLUMNS = 6


def plot_bench(rows: list[dict], path: str | Path) -> None:
    """Median and interquartile range over seeds of the best so far (share of the intact reference)
    against evaluations, one panel per scenario, at most ``PLOT_COLUMNS`` panels a row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    n_col = min(len(scen), PLOT_COLUMNS)
    n_row = -(-len(scen) // n_col)
    fig, grid = plt.subplots(n_row, n_col, figsize=(3.6 * n_col, 3.2 * n_row), squeeze=False)
    axes = grid.ravel()
    for ax in axes[len(scen):]:
        ax.set_visible(False)
    for ax, s in zip(axes, scen):
        for r in (r for r in rows if r["scenario"] == s):
            ref = r[r["reference"]]
            curves = [c["curve"] for c in r["per_seed"] if c["curve"]]
            if not curves or ref <= 0:
                continue
            n = min(len(c) for c in curves)  # every curve runs to the budget (see _to_budget)
            arr = np.array([c[:n] for c in curves]) / ref * 100
            arr = np.where(np.isfinite(arr), arr, np.nan)
            x = np.arange(1, n + 1)
            med = np.nanmedian(arr, axis=0)
            lo, hi = np.nanpercentile(arr, 25, axis=0), np.nanpercentile(arr, 75, axis=0)
            line, = ax.plot(x, med, label=r["optimizer"])
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2)
        ax.axhline(90, color="grey", ls=":", lw=1)
        ax.axhline(100, color="grey", ls="--", lw=1)
        ax.set_xscale("log")
        ax.set_title(s)
        ax.set_xlabel("evaluations (trials)")
        ax.set_ylim(-20, 160)
    for row in grid:
        row[0].set_ylabel("best so far, % of intact reference")
    axes[len(scen) - 1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def load_summary(out: str | Path) -> dict:
    """The ``summary.json`` of a benchmark folder (see :func:`run_bench`)."""
    f = Path(out) / "summary.json"
    try:
        return json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{str(f)!r} cannot be read: {exc}") from None
