"""The new controller families (issue 18) evolve forward-walking gaits: the GA on both engines.

    python benchmarks/controllers.py --seeds 4          # 30 generations of pop 8, 10 s episodes (resumable)
    python benchmarks/controllers.py --seeds 4 --init tripod --controllers reflex   # one start, one family
    python benchmarks/controllers.py --quick            # a smoke run (< 30 s), table on stdout (CI runs it)
    python benchmarks/controllers.py --from-json        # only rewrite the table in docs/controllers.md
    python benchmarks/controllers.py --timing           # CPU time of 8 random 10 s episodes, open vs closed loop

For every controller (``foot-sequence``, ``reflex``), engine (``mujoco``, ``pybullet``), start and seed it
runs gaitlab's GA (:func:`gaitlab.runs.lifecycle.start_run`: the default pop 8, ``--early-stop``, the fitness
``distance``) on the intact hexapod and records the best score of generation 0, the best after the last
generation and their ratio (the issue's bar: at least 2). Two starts (``--init``): ``tripod``, the GA's
default (generation 0 is the controller's tripod preset and its mutants), and ``random`` (generation 0
drawn from the controller's init ranges, so that it is not a hand-made gait). Run folders go under
``--runs-dir`` (default runs/bench-controllers): a run interrupted mid-way is resumed from its checkpoint, finished ones are read from the JSON file
(``--json``, default docs/bench/controllers.json, rewritten after every run; ``--fresh`` starts over).
The table (medians over seeds) is written between markers in docs/controllers.md (``--md``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_JSON = ROOT / "docs" / "bench" / "controllers.json"
DEFAULT_MD = ROOT / "docs" / "controllers.md"
CONTROLLERS = ("foot-sequence", "reflex")
ENGINES = ("mujoco", "pybullet")
INITS = ("tripod", "random")
START, END = "<!-- bench:controllers:start -->", "<!-- bench:controllers:end -->"


def run_one(controller: str, engine: str, seed: int, generations: int, duration: float, pop: int,
            runs_dir: Path, workers: int, init: str = "random") -> dict:
    """One GA run from ``init`` (``tripod`` or ``random``), resumed if its folder holds an unfinished one,
    -> its record."""
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import resume_run, start_run

    out = runs_dir / f"{controller}-{engine}-{init}-s{seed}-g{generations}-d{duration:g}-p{pop}"
    cfg = RunConfig(controller=controller, backend=engine, generations=generations, duration=duration, seed=seed,
                    early_stop=True, optimizer_config={"init": init, "pop_size": pop}, workers=workers,
                    name=out.name)
    t0 = time.perf_counter()
    os.environ.setdefault("GAITLAB_NO_REPORT", "1")
    res = resume_run(out) if (out / "config.json").is_file() else start_run(cfg, out=out)
    wall = time.perf_counter() - t0
    metrics = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    gen0 = float(metrics[0]["best_score"])
    best = float(res.best_score)
    return {"controller": controller, "engine": engine, "init": init, "seed": seed, "generations": generations,
            "duration": duration, "pop": pop, "gen0_best": gen0, "best": best,
            "ratio": best / gen0 if gen0 > 0 else None, "best_by_generation": [m["best_so_far"] for m in metrics],
            "evaluations": res.evaluations, "generation_wall_s": sum(m["wall_s"] for m in metrics),
            "wall_s": wall, "load": os.getloadavg()[0]}


def timing(engines) -> None:
    """CPU seconds of 8 random episodes of 10 s per controller and engine (one thread), stdout."""
    import numpy as np

    from gaitlab.engine.episode import EpisodeSpec, build_episode

    for e in engines:
        for c in ("sincos", "foot-sequence", "reflex"):
            ep = build_episode(EpisodeSpec(controller=c, backend=e, duration=10.0,
                                           backend_config={"threads": 1} if e == "mujoco" else {}))
            try:
                params = ep.controller.space.sample(np.random.default_rng(0), 8)
                wall, cpu = time.perf_counter(), time.process_time()
                ep.evaluator(params, with_rollout=False)
                print(f"{e} {c}: 8 x 10 s episodes, CPU {time.process_time() - cpu:.2f} s, wall "
                      f"{time.perf_counter() - wall:.2f} s, load {os.getloadavg()[0]:.1f}", flush=True)
            finally:
                ep.close()


def med(xs) -> float:
    xs = [x for x in xs if x is not None]
    return float(statistics.median(xs)) if xs else float("nan")


def table(records: list[dict]) -> str:
    """Markdown table, one row per controller x engine: medians over seeds."""
    lines = ["| controller | engine | start | seeds | generations x pop, episode | gen-0 best [m] (median) | "
             "best after last gen [m] (median) | ratio (median; min) | seeds with ratio >= 2 | wall per run [s] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c, e, init in ((c, e, i) for c in CONTROLLERS for i in INITS for e in ENGINES):
        rs = [r for r in records if r["controller"] == c and r["engine"] == e and r.get("init", "random") == init]
        if not rs:
            continue
        ratios = [r["ratio"] for r in rs]
        ok = sum(1 for x in ratios if x is not None and x >= 2)
        setting = sorted({f"{r['generations']} x {r['pop']}, {r['duration']:g} s" for r in rs})
        lines.append(f"| {c} | {e} | {init} | {len(rs)} | {'; '.join(setting)} | {med(r['gen0_best'] for r in rs):.2f} | "
                     f"{med(r['best'] for r in rs):.2f} | {med(ratios):.2f}; "
                     f"{min((x for x in ratios if x is not None), default=float('nan')):.2f} | "
                     f"{ok}/{len(rs)} | {med(r['wall_s'] for r in rs):.0f} |")
    return "\n".join(lines)


def write_md(path: Path, records: list[dict], command: str) -> None:
    text = path.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"{path} has no {START} ... {END} markers")
    commands = sorted({r.get("command", command) for r in records})
    made = " and ".join(f"`{c}`" for c in commands)
    body = (f"{START}\n{table(records)}\n\nMade by {made} on the 2 shared cores (docs/bench/controllers.json holds "
            f"every run's numbers, best by generation and load included).\n{END}")
    head, rest = text.split(START, 1)
    path.write_text(head + body + rest.split(END, 1)[1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 generations of pop 4, 1 s episodes; stdout only")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--pop", type=int, default=8)
    ap.add_argument("--workers", type=int, default=0, help="PyBullet worker processes (0: every core)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--engines", default=",".join(ENGINES))
    ap.add_argument("--init", default=",".join(INITS), help="GA starts: tripod (the default) and/or random")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    ap.add_argument("--md", type=Path, default=DEFAULT_MD)
    ap.add_argument("--runs-dir", type=Path, default=ROOT / "runs" / "bench-controllers")
    ap.add_argument("--fresh", action="store_true")
    ap.add_argument("--from-json", action="store_true", help="only rewrite the table from --json")
    ap.add_argument("--timing", action="store_true", help="only time open- against closed-loop episodes")
    args = ap.parse_args(argv)
    controllers = [c for c in args.controllers.split(",") if c]
    engines = [e for e in args.engines.split(",") if e]
    inits = [i for i in args.init.split(",") if i]
    bad = sorted(set(inits) - set(INITS))
    if bad:
        raise SystemExit(f"--init: unknown start {bad[0]!r}; starts: {', '.join(INITS)}")
    if args.timing:
        timing(engines)
        return 0
    if args.quick:
        import tempfile

        records = []
        with tempfile.TemporaryDirectory() as tmp:
            for c in controllers:
                for e in engines:
                    r = run_one(c, e, 0, 3, 1.0, 4, Path(tmp), 1, "random")
                    records.append(r)
                    print(f"{c} {e} from random: gen-0 best {r['gen0_best']:.3f} m, best {r['best']:.3f} m, "
                          f"{r['wall_s']:.1f} s", flush=True)
        print(table(records))
        # the smoke test fails if a run's GA did not improve on its generation 0 (measured: every one does)
        bad = [r for r in records if not r["best"] > r["gen0_best"]]
        for r in bad:
            print(f"no improvement: {r['controller']} on {r['engine']}", file=sys.stderr)
        return 1 if bad else 0
    data = {} if args.fresh or not args.json.is_file() else json.loads(args.json.read_text())
    runs = data.setdefault("runs", {})
    command = "python benchmarks/controllers.py " + " ".join(a for a in (argv if argv is not None else sys.argv[1:])
                                                             if a != "--from-json")
    if not args.from_json:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            for c, init, e in ((c, i, e) for c in controllers for i in inits for e in engines):
                key = f"{c}/{e}/{init}/{seed}/g{args.generations}/d{args.duration:g}/p{args.pop}"
                if key in runs:
                    continue
                r = run_one(c, e, seed, args.generations, args.duration, args.pop, args.runs_dir, args.workers,
                            init)
                r["command"] = command.strip()
                runs[key] = r
                args.json.parent.mkdir(parents=True, exist_ok=True)
                tmp = args.json.with_name(f".{args.json.name}.tmp")
                tmp.write_text(json.dumps(data, indent=1))
                os.replace(tmp, args.json)
                print(f"{key}: gen-0 best {r['gen0_best']:.3f} m -> {r['best']:.3f} m (x{r['ratio'] or float('nan'):.2f}), "
                      f"{r['wall_s']:.0f} s, load {r['load']:.1f}", flush=True)
    records = list(runs.values())
    print(table(records))
    write_md(args.md, records, command.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
