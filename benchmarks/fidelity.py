"""Fidelity study and early stop (issue 16): how much physics a search can skip without changing its answers.

    python benchmarks/fidelity.py                      # full study (about 2 h on 2 shared cores; resumable)
    python benchmarks/fidelity.py --quick              # a smoke run (< 60 s), tables on stdout (CI runs it)
    python benchmarks/fidelity.py --from-json FILE     # only write the report from a finished study

Four parts, each written to the JSON file (``--json``, default docs/bench/fidelity.json) as its results
arrive, so an interrupted study continues where it stopped (``--fresh`` starts over):

* **agreement**: a mixed set of gaits (random gaits, mutants of the tripod preset at three mutation
  sizes, and elites of the shipped behaviour map, whose controller is ``sincos`` with a shared
  frequency) is scored on the intact and the study-heavy robot at every setting of :data:`SETTINGS`
  (physics timestep, solver iterations, contact model) and compared with the ``reference`` setting (the
  backend's defaults): Spearman rank correlation of the scores (scipy.stats), overlap of the 10 best
  gaits, mean absolute difference of the forward distance [m] of the episodes that are stable on both.
  The set is cut into chunks and every setting plays a chunk before the next chunk starts, so load from
  other processes hits every setting alike; the throughput of a setting is the median over chunks of
  its speed relative to ``reference`` on the same chunk (wall time; CPU time alongside).
* **profile**: the fastest setting whose Spearman >= 0.95 and top-10 overlap >= 8 on both robots is what
  the backend's ``fast`` profile should be; the report says whether the declared profile is it.
* **ga**: the default GA run (``gaitlab run``: pop 8, tripod start, 10 s episodes) at ``--fidelity
  reference`` and ``fast``, interleaved, evaluations per second of each; the fast run's best gait
  re-scored at reference.
* **early stop**: a random-start generation on study-heavy (the study's GA from random gaits), 10 s
  episodes, evaluated without and with early stop, interleaved; the scores must be identical.

Episodes run in ``--workers`` worker processes (default: every core), each building its episodes once.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_JSON = ROOT / "docs" / "bench" / "fidelity.json"
ROBOTS = ("intact", "study-heavy")
SPEARMAN_MIN, TOP_K, TOP_MIN = 0.95, 10, 8

#: engine -> (name, backend options) of every setting studied; the first is the reference (defaults).
#: Timesteps must divide the 10 ms control period (so 2.5 and 5 ms, not 4 ms).
SETTINGS = {
    "mujoco": [
        ("reference", {}),
        ("dt 1 ms", {"timestep": 0.001}),
        ("dt 2.5 ms", {"timestep": 0.0025}),
        ("dt 5 ms", {"timestep": 0.005}),
        ("iterations 10", {"solver_iterations": 10}),
        ("iterations 3", {"solver_iterations": 3}),
        ("pyramidal cones", {"cone": "pyramidal"}),
        ("impratio 1", {"impratio": 1.0}),
        ("contact 4 steps", {"contact_steps": 4.0}),
        ("dt 5 ms, iterations 10", {"timestep": 0.005, "solver_iterations": 10}),
        ("dt 5 ms, pyramidal", {"timestep": 0.005, "cone": "pyramidal"}),
        ("dt 10 ms", {"timestep": 0.01}),
    ],
    "pybullet": [
        ("reference", {}),
        ("dt 2.5 ms", {"timestep": 0.0025}),
        ("dt 5 ms", {"timestep": 0.005}),
        ("iterations 20", {"solver_iterations": 20}),
        ("dt 5 ms, iterations 20", {"timestep": 0.005, "solver_iterations": 20}),
    ],
}
QUICK_SETTINGS = {"mujoco": ["reference", "dt 5 ms"], "pybullet": ["reference", "dt 5 ms"]}


# ------------------------------------------------------------------------------------ helpers
def med(xs) -> float:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(statistics.median(xs)) if xs else float("nan")


def load() -> float:
    return os.getloadavg()[0]


def scenario_defects(name: str) -> tuple:
    from gaitlab.engine.scenarios import get_scenario

    return tuple(dict(d) for d in get_scenario(name).defects)


class Store:
    """The study's JSON file, rewritten (atomically) after every result."""

    def __init__(self, path: Path, fresh: bool):
        self.path = path
        self.data = {} if fresh or not path.is_file() else json.loads(path.read_text())

    def section(self, name: str) -> dict:
        return self.data.setdefault(name, {})

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.write_text(json.dumps(self.data, indent=1, default=float))
        os.replace(tmp, self.path)


# ---------------------------------------------------------------------------------- gait set
def gait_set(n: int, seed: int = 0) -> list[dict]:
    """``n`` gaits of mixed quality, as groups ``{"name", "controller_config", "params" (k, P)}``: 40 % random
    gaits, 40 % tripod mutants (Gaussian, 3 / 10 / 20 % of each gene's range), 20 % elites of the shipped
    map (half drawn from its best 100, half from all of them)."""
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.maps import load_map

    rng = np.random.default_rng(seed)
    robot = build_robot("hexapod")
    ctrl = SinCosController(robot)
    n_rand, n_mut = int(round(0.4 * n)), int(round(0.4 * n))
    n_map = n - n_rand - n_mut
    rand = ctrl.space.sample(rng, n_rand)
    tripod = ctrl.preset("tripod")
    sig = np.resize([0.03, 0.1, 0.2], n_mut)[:, None]
    mut = ctrl.space.clip(tripod + rng.normal(size=(n_mut, tripod.size)) * sig * (ctrl.space.high - ctrl.space.low))
    groups = [{"name": "random", "controller_config": {}, "params": rand},
              {"name": "tripod mutants", "controller_config": {}, "params": mut}]
    if n_map:
        m = load_map()
        best = np.argsort(-m.objectives)[:100]
        top = rng.choice(best, size=n_map // 2, replace=False)
        rest = rng.choice(np.setdiff1d(np.arange(m.size), top), size=n_map - n_map // 2, replace=False)
        groups.append({"name": "map elites", "controller_config": dict(m.controller_config),
                       "params": m.solutions[np.concatenate([top, rest])]})
    return groups


# ---------------------------------------------------------------------------- worker processes
_EPISODES: dict = {}


def _episode(spec_dict: dict):
    from gaitlab.engine.episode import EpisodeSpec, build_episode

    spec = EpisodeSpec(**{**spec_dict, "defects": tuple(spec_dict["defects"]), "measures": ()})
    key = spec.key()
    if key not in _EPISODES:
        _EPISODES[key] = build_episode(spec)
    return _EPISODES[key]


def _evaluate(spec_dict: dict, params: np.ndarray) -> dict:
    """Worker job: scores, forward distances [m], flags and the CPU time [s] of ``params`` in the episode."""
    from gaitlab.engine.metrics import forward_distance

    ep = _episode(spec_dict)
    c0 = time.process_time()
    res = ep.evaluator(params)
    cpu = time.process_time() - c0
    return {"scores": res.scores.tolist(), "distance": forward_distance(res.rollout).tolist(),
            "flipped": [f == "flipped" for f in res.failures], "unstable": [f == "unstable" for f in res.failures],
            "cpu": cpu}


def evaluate(pool, spec_dict: dict, params: np.ndarray, workers: int) -> tuple[dict, float]:
    """(results of ``params`` joined in order, wall seconds), the rows cut into one job per worker."""
    parts = [p for p in np.array_split(params, workers) if len(p)]
    t0 = time.perf_counter()
    outs = list(pool.map(_evaluate, [spec_dict] * len(parts), parts))
    wall = time.perf_counter() - t0
    joined = {k: sum((o[k] for o in outs), []) for k in ("scores", "distance", "flipped", "unstable")}
    joined["cpu"] = sum(o["cpu"] for o in outs)
    return joined, wall


def _warm(_):
    import gaitlab.backends.mujoco  # noqa: F401
    import gaitlab.backends.pybullet  # noqa: F401

    return os.getpid()


# ---------------------------------------------------------------------------------- agreement
def agreement_stats(ref: dict, other: dict) -> dict:
    """Spearman of the scores, top-10 overlap, mean |distance difference| [m] (episodes stable on both)."""
    from scipy.stats import spearmanr

    a, b = np.asarray(ref["scores"]), np.asarray(other["scores"])
    rho = float(spearmanr(a, b).statistic)
    top_a, top_b = set(np.argsort(-a, kind="stable")[:TOP_K]), set(np.argsort(-b, kind="stable")[:TOP_K])
    stable = ~(np.asarray(ref["unstable"]) | np.asarray(other["unstable"]))
    ok = stable & ~(np.asarray(ref["flipped"]) | np.asarray(other["flipped"]))
    dist = np.abs(np.asarray(ref["distance"]) - np.asarray(other["distance"]))
    rho_ok = float(spearmanr(a[ok], b[ok]).statistic) if ok.sum() > 2 else float("nan")
    flips = int(np.sum(np.asarray(ref["flipped"]) != np.asarray(other["flipped"])))
    return {"spearman": rho, "top10": len(top_a & top_b), "mean_abs_distance_m": float(np.mean(dist[stable])),
            "spearman_walkers": rho_ok, "flip_disagreements": flips, "unstable": int(np.sum(other["unstable"])),
            "n": int(a.size)}


def run_agreement(store: Store, engine: str, settings: list, groups: list, duration: float, chunk: int,
                  pool, workers: int) -> None:
    sec = store.section("agreement").setdefault(engine, {})
    n = sum(len(g["params"]) for g in groups)
    order = np.random.default_rng(1).permutation(n)  # chunks mix the groups
    labels = np.concatenate([[i] * len(g["params"]) for i, g in enumerate(groups)])
    rows = np.concatenate([np.arange(len(g["params"])) for g in groups])
    for robot in ROBOTS:
        rsec = sec.setdefault(robot, {})
        for c, start in enumerate(range(0, n, chunk)):
            idx = order[start:start + chunk]
            for name, be_cfg in settings:
                key = f"{c}"
                done = rsec.setdefault(name, {})
                if key in done:
                    continue
                res = {"index": idx.tolist(), "scores": [0.0] * len(idx), "distance": [0.0] * len(idx),
                       "flipped": [False] * len(idx), "unstable": [False] * len(idx), "wall": 0.0, "cpu": 0.0}
                for gi, g in enumerate(groups):
                    sel = np.flatnonzero(labels[idx] == gi)
                    if not sel.size:
                        continue
                    spec = {"robot": "hexapod", "defects": scenario_defects(robot), "controller": "sincos",
                            "controller_config": g["controller_config"], "backend": engine,
                            "backend_config": {**be_cfg, **({"threads": 1} if engine == "mujoco" else {})},
                            "duration": duration}
                    out, wall = evaluate(pool, spec, g["params"][rows[idx[sel]]], workers)
                    for k in ("scores", "distance", "flipped", "unstable"):
                        for j, v in zip(sel, out[k]):
                            res[k][j] = v
                    res["wall"] += wall
                    res["cpu"] += out["cpu"]
                done[key] = res
                store.save()
                print(f"  {engine} {robot} chunk {c} {name}: {res['wall']:.1f} s (load {load():.1f})", flush=True)


def summarize_agreement(sec: dict, settings: list) -> dict:
    """Per robot and setting: the agreement figures and the speed relative to reference (median over chunks)."""
    out: dict = {}
    ref_name = settings[0][0]
    for robot, rsec in sec.items():
        ref_chunks = rsec.get(ref_name, {})
        for name, _ in settings:
            chunks = rsec.get(name, {})
            common = sorted(set(chunks) & set(ref_chunks), key=int)
            if not common:
                continue

            def joined(src, common=common):
                res = {k: [] for k in ("index", "scores", "distance", "flipped", "unstable")}
                for c in common:
                    for k in res:
                        res[k] += src[c][k]
                order = np.argsort(res["index"])
                return {k: [res[k][i] for i in order] for k in res}

            stats = agreement_stats(joined(ref_chunks), joined(chunks))
            stats["speed_wall"] = med([ref_chunks[c]["wall"] / chunks[c]["wall"] for c in common])
            stats["speed_cpu"] = med([ref_chunks[c]["cpu"] / chunks[c]["cpu"] for c in common])
            stats["chunks"] = len(common)
            out.setdefault(name, {})[robot] = stats
    return out


def pick_fast(summary: dict, settings: list) -> str | None:
    """The fastest setting (CPU-time speed, the less load-sensitive measure; the mean over robots) that meets
    the agreement bar on every robot studied."""
    best, best_speed = None, 0.0
    for name, _ in settings[1:]:
        per = summary.get(name, {})
        if set(per) != set(ROBOTS):
            continue
        if all(s["spearman"] >= SPEARMAN_MIN and s["top10"] >= TOP_MIN for s in per.values()):
            speed = float(np.mean([s["speed_cpu"] for s in per.values()]))
            if speed > best_speed:
                best, best_speed = name, speed
    return best


# ----------------------------------------------------------------------------------- GA runs
def run_ga(store: Store, engine: str, generations: int, duration: float, repeats: int,
           fidelities: tuple = ("reference", "fast"), first_seed: int = 0) -> None:
    import tempfile

    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    sec = store.section("ga").setdefault(engine, {})
    for r in range(first_seed, first_seed + repeats):  # a fidelity compared with reference on its own seeds
        for fidelity in fidelities:
            key = f"{fidelity}/{r}"
            if key in sec:
                continue
            cfg = RunConfig(backend=engine, generations=generations, duration=duration, seed=r, fidelity=fidelity)
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                res = start_run(cfg, out=Path(tmp) / "run")
                wall = time.perf_counter() - t0
                metrics = [json.loads(x) for x in (Path(tmp) / "run" / "metrics.jsonl").read_text().splitlines()]
            loop_wall = sum(m["wall_s"] for m in metrics)
            sec[key] = {"evaluations": res.evaluations, "wall": wall, "generation_wall": loop_wall,
                        "evals_per_s": res.evaluations / loop_wall, "best": res.best_score,
                        "best_at_reference": res.reference_score}
            store.save()
            print(f"  GA {engine} {fidelity} seed {r}: {res.evaluations / loop_wall:.2f} evals/s, best "
                  f"{res.best_score:.3f} (at reference {res.reference_score})", flush=True)


# --------------------------------------------------------------------------------- early stop
def run_early_stop(store: Store, engine: str, pop: int, duration: float, repeats: int, robot: str,
                   population: str = "random") -> None:
    """Early stop off and on, interleaved, on a ``random`` generation (the study's GA from random gaits) or
    on ``tripod`` mutants (2 % of each gene's range: they walk, nothing flips: the cost of early stop)."""
    from gaitlab.engine.episode import EpisodeSpec, build_episode

    sec = store.section("early_stop").setdefault(engine, {}).setdefault(f"{robot}, {population}", {})
    be_cfg = {"threads": 0} if engine == "mujoco" else {}
    base = EpisodeSpec(defects=scenario_defects(robot), backend=engine, backend_config=be_cfg, duration=duration)
    eps = {es: build_episode(dataclasses.replace(base, early_stop=es)) for es in (False, True)}
    try:
        space, rng = eps[False].controller.space, np.random.default_rng(0)
        if population == "random":
            params = space.sample(rng, pop)  # a random-start generation
        else:
            tripod = eps[False].controller.preset("tripod")
            params = space.clip(tripod + rng.normal(size=(pop, tripod.size)) * 0.02 * (space.high - space.low))
        eps[True].evaluator(params[:2])  # warm-up
        for r in range(repeats):
            for es in (False, True):
                key = f"{'on' if es else 'off'}/{r}"
                if key in sec:
                    continue
                t0, c0 = time.perf_counter(), time.process_time()
                res = eps[es].evaluator(params)
                sec[key] = {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0,
                            "scores": res.scores.tolist(), "failures": list(res.failures)}
                store.save()
                print(f"  early stop {engine} {robot} {key}: {sec[key]['wall']:.1f} s", flush=True)
    finally:
        for ep in eps.values():
            ep.close()


def summarize_early_stop(sec: dict) -> dict:
    out = {}
    for engine, robots in sec.items():
        for robot, runs in robots.items():
            reps = sorted({k.split("/")[1] for k in runs if f"on/{k.split('/')[1]}" in runs
                           and f"off/{k.split('/')[1]}" in runs}, key=int)
            if not reps:
                continue
            off, on = runs[f"off/{reps[0]}"], runs[f"on/{reps[0]}"]
            flipped = np.array([f == "flipped" for f in off["failures"]])
            same = all(runs[f"off/{r}"]["scores"] == runs[f"on/{r}"]["scores"] for r in reps)
            out.setdefault(engine, {})[robot] = {
                "pop": len(off["scores"]), "flipped": int(flipped.sum()), "scores_identical": same,
                "failures_identical": off["failures"] == on["failures"],
                "saved_wall": 1.0 - med([runs[f"on/{r}"]["wall"] / runs[f"off/{r}"]["wall"] for r in reps]),
                "saved_cpu": 1.0 - med([runs[f"on/{r}"]["cpu"] / runs[f"off/{r}"]["cpu"] for r in reps]),
                "wall_off": med([runs[f"off/{r}"]["wall"] for r in reps]),
                "wall_on": med([runs[f"on/{r}"]["wall"] for r in reps]), "repeats": len(reps)}
    return out


# ------------------------------------------------------------------------------------ report
def declared_profiles() -> dict:
    """Engine -> its declared ``fast`` profile."""
    from gaitlab.backends.mujoco import MujocoBackend
    from gaitlab.backends.pybullet import PybulletBackend

    return {"mujoco": MujocoBackend.fidelity_profiles["fast"], "pybullet": PybulletBackend.fidelity_profiles["fast"]}


def report(data: dict, settings: dict) -> str:
    lines = ["<!-- fidelity:begin (written by benchmarks/fidelity.py) -->", "## Fidelity and early stop (issue 16)", ""]
    meta = data.get("meta", {})
    runs = "; ".join(f"`python benchmarks/fidelity.py {r['args']}` (load {r['load_start']} -> {r.get('load_end', '?')})"
                     for r in meta.get("invocations", []))
    lines += [f"{meta.get('gaits', '?')} gaits of {meta.get('duration', '?')} s ({', '.join(meta.get('groups', []))}) on "
              f"the intact and the study-heavy robot, {meta.get('machine', '?')}; {runs}. The cores are shared with "
              "other work: read the speeds as ratios measured side by side, chunk by chunk.", ""]
    declared = declared_profiles()
    for engine, sec in data.get("agreement", {}).items():
        summ = summarize_agreement(sec, settings[engine])
        lines += [f"### {engine}: agreement with `reference` and speed", "",
                  "| setting | robot | Spearman | top-10 overlap | mean abs. distance diff. [m] | Spearman of walkers "
                  "| flip disagreements | unstable | speed (wall) | speed (CPU) |", "|---|---|---|---|---|---|---|---|---|---|"]
        for name, _ in settings[engine]:
            for robot, s in summ.get(name, {}).items():
                ok = s["spearman"] >= SPEARMAN_MIN and s["top10"] >= TOP_MIN
                mark = "" if name == "reference" else (" (meets the bar)" if ok else "")
                lines.append(f"| {name}{mark} | {robot} | {s['spearman']:.3f} | {s['top10']}/{min(TOP_K, s['n'])} | "
                             f"{s['mean_abs_distance_m']:.3f} | {s['spearman_walkers']:.3f} | {s['flip_disagreements']} | "
                             f"{s['unstable']} | {s['speed_wall']:.2f}x | {s['speed_cpu']:.2f}x |")
        pick = pick_fast(summ, settings[engine])
        want = dict(settings[engine]).get(pick) if pick else None
        have = declared.get(engine)
        same = want == have or (want is None and have == {})
        lines += ["", f"Fastest setting meeting Spearman >= {SPEARMAN_MIN} and top-10 overlap >= {TOP_MIN}/10 on both "
                  f"robots: **{pick or 'none (so `fast` is the reference settings)'}**"
                  f"{' ' + json.dumps(want) if want is not None else ''}; declared `fast` profile: "
                  f"`{json.dumps(have)}` ({'the same' if same else 'differs: see the text'}).", ""]
    ga = data.get("ga", {})
    for engine, runs in ga.items():
        for fid in sorted({k.split("/")[0] for k in runs} - {"reference"}):
            reps = sorted({k.split("/")[1] for k in runs if f"reference/{k.split('/')[1]}" in runs
                           and f"{fid}/{k.split('/')[1]}" in runs}, key=int)
            pairs = [(runs[f"reference/{r}"], runs[f"{fid}/{r}"]) for r in reps]
            if not pairs:
                continue
            ratio = med([f["evals_per_s"] / r["evals_per_s"] for r, f in pairs])
            lines += [f"### {engine}: the default GA run at `--fidelity {fid}`", "",
                      f"| seed | reference: evals/s | {fid}: evals/s | ratio | best at reference | {fid} run's best: "
                      f"at {fid} / re-scored at reference |", "|---|---|---|---|---|---|"]
            for r, (a, b) in zip(reps, pairs):
                lines.append(f"| {r} | {a['evals_per_s']:.2f} | {b['evals_per_s']:.2f} | "
                             f"{b['evals_per_s'] / a['evals_per_s']:.2f}x | {a['best']:.3f} | {b['best']:.3f} / "
                             f"{b['best_at_reference']:.3f} |")
            lines += ["", f"Median ratio: **{ratio:.2f}x** the evaluations per second of `reference` (generation "
                      "wall times from metrics.jsonl, the runs interleaved).", ""]
    es = summarize_early_stop(data.get("early_stop", {}))
    if es:
        lines += ["### Early stop", "", "| engine | robot, gaits | pop | flipped | scores identical | wall off | wall on | "
                  "wall time saved | CPU time saved |", "|---|---|---|---|---|---|---|---|---|"]
        for engine, robots in es.items():
            for robot, s in robots.items():
                lines.append(f"| {engine} | {robot} | {s['pop']} | {s['flipped']} | {s['scores_identical']} | "
                             f"{s['wall_off']:.1f} s | {s['wall_on']:.1f} s | **{100 * s['saved_wall']:.0f} %** | "
                             f"{100 * s['saved_cpu']:.0f} % |")
        lines.append("")
    lines.append("<!-- fidelity:end -->")
    return "\n".join(lines)


def write_report(text: str, path: Path) -> None:
    """Replace the fidelity section of ``path`` (between its markers), or append it."""
    old = path.read_text() if path.is_file() else ""
    begin, end = old.find("<!-- fidelity:begin"), old.find("<!-- fidelity:end -->")
    if begin >= 0 and end > begin:
        new = old[:begin] + text + old[end + len("<!-- fidelity:end -->"):]
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    path.write_text(new)


# -------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run (< 60 s); report on stdout")
    ap.add_argument("--gaits", type=int, default=200)
    ap.add_argument("--duration", type=float, default=5.0, help="episode length of the agreement study [s]")
    ap.add_argument("--chunk", type=int, default=25, help="gaits per interleaved chunk")
    ap.add_argument("--engines", default="mujoco,pybullet")
    ap.add_argument("--only", default="agreement,ga,early_stop", help="parts to run")
    ap.add_argument("--ga-generations", type=int, default=8)
    ap.add_argument("--ga-repeats", type=int, default=2)
    ap.add_argument("--ga-fidelities", default="reference,fast,draft", help="profiles of the GA runs")
    ap.add_argument("--ga-first-seed", type=int, default=0, help="seed of the first GA repeat")
    ap.add_argument("--stop-pop", type=int, default=32)
    ap.add_argument("--stop-repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=0, help="worker processes (0: every core)")
    ap.add_argument("--json", default=str(DEFAULT_JSON))
    ap.add_argument("--fresh", action="store_true", help="start over instead of resuming the JSON file")
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance.md"), help="'-': stdout only")
    ap.add_argument("--from-json", default=None, help="only write the report from these JSON files (comma list, "
                    "merged: e.g. one per engine)")
    args = ap.parse_args(argv)
    engines = [e for e in args.engines.split(",") if e]
    settings = {e: list(SETTINGS[e]) for e in engines}
    if args.from_json:
        data: dict = {}
        for f in args.from_json.split(","):
            for part, value in json.loads(Path(f).read_text()).items():
                if part == "meta":
                    meta = data.setdefault("meta", {})
                    meta.update({k: v for k, v in value.items() if k != "invocations"})
                    meta.setdefault("invocations", []).extend(value.get("invocations", []))
                else:
                    for engine, sec in value.items():
                        data.setdefault(part, {}).setdefault(engine, {}).update(sec)
        text = report(data, settings)
        print(text) if args.out == "-" else write_report(text, Path(args.out))
        return 0
    if args.quick:
        import tempfile

        args.gaits, args.duration, args.chunk = 8, 1.0, 8
        args.ga_generations, args.ga_repeats, args.stop_pop, args.stop_repeats = 2, 1, 8, 1
        args.ga_fidelities = "reference,draft"
        args.json, args.fresh, args.out = str(Path(tempfile.mkdtemp()) / "fidelity.json"), True, "-"
        settings = {e: [s for s in settings[e] if s[0] in QUICK_SETTINGS[e]] for e in engines}
    from gaitlab.engine.executors import available_cores

    workers = args.workers or available_cores()
    store = Store(Path(args.json), args.fresh)
    groups = gait_set(args.gaits)
    parts = set(args.only.split(","))
    meta = store.data.setdefault("meta", {})
    meta.update({"gaits": args.gaits, "duration": args.duration, "machine": f"{workers} cores",
                 "groups": [f"{len(g['params'])} {g['name']}" for g in groups]})
    meta.setdefault("invocations", []).append({"args": " ".join(argv if argv is not None else sys.argv[1:]),
                                                "load_start": round(load(), 1)})
    store.save()
    if "agreement" in parts:
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_warm, range(workers)))
            for engine in engines:
                run_agreement(store, engine, settings[engine], groups, args.duration, args.chunk, pool, workers)
    if "ga" in parts and "mujoco" in engines:
        run_ga(store, "mujoco", args.ga_generations, 10.0 if not args.quick else 1.0, args.ga_repeats,
               tuple(args.ga_fidelities.split(",")), args.ga_first_seed)
    if "early_stop" in parts:
        for engine in engines:
            cases = (("study-heavy", "random"),) if args.quick else (("study-heavy", "random"), ("intact", "tripod"))
            for robot, population in cases:
                run_early_stop(store, engine, args.stop_pop, 10.0 if not args.quick else 2.0, args.stop_repeats,
                               robot, population)
    meta["invocations"][-1]["load_end"] = round(load(), 1)
    store.save()
    text = report(store.data, settings)
    es = summarize_early_stop(store.data.get("early_stop", {}))
    bad = [f"{e}/{r}" for e, rs in es.items() for r, s in rs.items() if not s["scores_identical"]]
    print(text) if args.out == "-" else write_report(text, Path(args.out))
    if bad:
        print(f"early stop changed scores on {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
