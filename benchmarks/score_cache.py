"""What the run's score cache saves (issue 16): the default GA run with the cache on and off.

    python benchmarks/score_cache.py                       # MuJoCo 30 generations, PyBullet 10, seeds 0-1
    python benchmarks/score_cache.py --quick               # 4 generations of 1 s, stdout only (CI)

The study's GA keeps the top half of its population and scores it again every generation; a gait played
again for the same episode length gives the same score (episodes are deterministic), so the run's
:class:`gaitlab.engine.score_cache.ScoreCache` plays it once. Every run here is ``gaitlab run`` with its
defaults (sincos, tripod start, population 8, 10 s episodes, t_max jitter on odd generations) but the
engine and the generations, once with ``--score-cache`` and once with ``--no-score-cache``, the two
interleaved seed by seed. Reported: the episodes each played (counted at the Evaluator), the evaluations
per second of the generation loop (metrics.jsonl ``wall_s``) and their ratio, and whether the two runs
wrote the same evaluations.jsonl and metrics (all but wall times). Writes docs/bench/score_cache.json
and the section between the markers in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import _tables

ROOT = Path(__file__).resolve().parent.parent
JSON = ROOT / "docs" / "bench" / "score_cache.json"
BEGIN, END = "<!-- score-cache:begin (written by benchmarks/score_cache.py) -->", "<!-- score-cache:end -->"
os.environ.setdefault("GAITLAB_NO_REPORT", "1")


def run_pair(engine: str, seed: int, generations: int, duration: float) -> dict:
    """The default GA run with the cache on and off: episodes played, evals/s, identical records."""
    import numpy as np

    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    played = []
    real = Evaluator.__call__

    def counting(self, params, duration=None, *, with_rollout=True):
        played.append(len(np.atleast_2d(params)))
        return real(self, params, duration, with_rollout=with_rollout)

    out = {"engine": engine, "seed": seed, "generations": generations, "duration": duration}
    records = {}
    Evaluator.__call__ = counting
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for on in (False, True):
                played.clear()
                path = Path(tmp) / ("on" if on else "off")
                t0 = time.perf_counter()
                res = start_run(RunConfig(backend=engine, generations=generations, duration=duration, seed=seed,
                                          score_cache=on), out=path)
                wall = time.perf_counter() - t0
                metrics = [json.loads(x) for x in (path / "metrics.jsonl").read_text().splitlines()]
                loop = sum(m["wall_s"] for m in metrics)
                tag = "on" if on else "off"
                out[tag] = {"episodes_played": int(sum(played)), "evaluations": res.evaluations,
                            "generation_wall_s": loop, "wall_s": wall, "evals_per_s": res.evaluations / loop,
                            "best": res.best_score}
                records[tag] = ((path / "evaluations.jsonl").read_text(),
                                [{k: v for k, v in m.items() if k != "wall_s"} for m in metrics])
    finally:
        Evaluator.__call__ = real
    out["identical"] = records["on"] == records["off"]
    out["ratio"] = out["on"]["evals_per_s"] / out["off"]["evals_per_s"]
    out["load"] = os.getloadavg()[0]
    return out


def table(rows: list[dict]) -> str:
    lines = ["| engine | seed | generations | evaluations | episodes played: off / on | evals/s: off / on | ratio | "
             "identical results |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['engine']} | {r['seed']} | {r['generations']} | {r['on']['evaluations']} | "
                     f"{r['off']['episodes_played']} / {r['on']['episodes_played']} | {r['off']['evals_per_s']:.2f} / "
                     f"{r['on']['evals_per_s']:.2f} | {r['ratio']:.2f}x | {r['identical']} |")
    return "\n".join(lines) + "\n"


def publish(rows: list[dict], command: str) -> None:
    JSON.write_text(json.dumps({"command": command, "rows": rows}, indent=1), encoding="utf-8")
    by_engine = {}
    for r in rows:
        by_engine.setdefault(r["engine"], []).append(r["ratio"])
    meds = "; ".join(f"{e} **{statistics.median(v):.2f}x**" for e, v in by_engine.items())
    block = (f"{BEGIN}\n{table(rows)}\nMedian ratio of evaluations per second, cache on / off: {meds}. Made by "
             f"`{command}` (docs/bench/score_cache.json; the machine's 2 cores were shared with other work, so read "
             f"the ratios, each measured on two runs made one after the other).\n{END}")
    _tables.replace_block(ROOT / "docs" / "performance.md", BEGIN, END, block)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--engines", default="mujoco,pybullet")
    ap.add_argument("--generations", default="mujoco=30,pybullet=10", help="per engine: ENGINE=N,...")
    ap.add_argument("--quick", action="store_true", help="1 seed, 4 generations of 1 s on MuJoCo; stdout only")
    args = ap.parse_args(argv)
    if args.quick:
        rows = [run_pair("mujoco", 0, 4, 1.0)]
        print(table(rows))
        return 0 if rows[0]["identical"] and rows[0]["on"]["episodes_played"] <= rows[0]["off"]["episodes_played"] else 1
    gens = {k: int(v) for k, v in (x.split("=") for x in args.generations.split(","))}
    rows = []
    command = "python benchmarks/score_cache.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for engine in [e for e in args.engines.split(",") if e]:
        for seed in range(args.seeds):
            rows.append(run_pair(engine, seed, gens[engine], 10.0))
            print(json.dumps(rows[-1]), flush=True)
            publish(rows, command.strip())
    print(table(rows))
    return 0 if all(r["identical"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
