"""The gait families side by side (issue 18): the same GA on each controller, intact and damaged.

    python benchmarks/families.py --out bench-families      # 10 seeds x 3 scenarios x 6 families, MuJoCo (resumable)
    python benchmarks/families.py --quick                   # 1 seed, 2 generations of 1 s (CI)
    python benchmarks/families.py --families reflex         # re-run some families; the others' rows are kept

Every run: the study's GA (population 8, top half kept, uniform crossover, 5 % redraw, t_max jitter),
20 generations (160 gaits), from a random population so that no family starts from a hand-made gait,
10 s episodes, early stop on flips (exact), MuJoCo, fitness ``distance``. Per family and scenario the
medians over seeds of the best after generation 0 and after the last generation (10 s episodes only),
and the share of seeds whose best doubled. Writes docs/bench/families.json and the table between the
markers in docs/controllers.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import _tables
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FAMILIES = ["sine", "sincos", "cpg", "foot-sequence", "reflex", "angles"]
SCENARIOS = ["intact", "study-light", "study-heavy"]
BEGIN, END = "<!-- bench:families:start -->", "<!-- bench:families:end -->"


def one(family: str, scenario: str, seed: int, generations: int, duration: float, out: Path) -> dict:
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.adapt import _run_one

    cfg = RunConfig(controller=family, optimizer="ga", optimizer_config={"init": "random"}, scenario=scenario,
                    seed=seed, generations=generations, duration=duration, early_stop=True)
    path = out / scenario / family / f"seed{seed}"
    path.parent.mkdir(parents=True, exist_ok=True)
    _run_one(cfg, path)
    metrics = RunStore(path).read_metrics()
    full = [m for m in metrics if abs(m["duration_s"] - duration) < 1e-9]  # t_max-jittered generations don't count
    best = max(m["best_score"] for m in full)
    return {"family": family, "scenario": scenario, "seed": seed, "gen0_best": metrics[0]["best_score"],
            "final_best": best, "wall_s": sum(m["wall_s"] for m in metrics)}


def summarise(rows: list[dict]) -> list[dict]:
    return _tables.summarise(rows, "family", FAMILIES, SCENARIOS)


def table(summary: list[dict], generations: int = 20) -> str:
    return _tables.table(summary, "family", generations)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench-families")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--families", default=",".join(FAMILIES),
                    help="families to run; the rows of the others are kept from docs/bench/families.json")
    args = ap.parse_args(argv)
    families = _tables.names(args.families, FAMILIES, "--families", "family")
    if args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            rows = [one(f, "study-light", 0, 2, 1.0, Path(tmp)) for f in FAMILIES]
        print(table(summarise(rows), 2))
        return 0 if all(np.isfinite(r["final_best"]) for r in rows) else 1
    out = Path(args.out)
    rows = _tables.kept_rows(ROOT / "docs" / "bench" / "families.json", lambda r: r["family"] in families)
    for seed in range(args.seeds):  # seeds outermost: an interrupted benchmark is balanced
        for scen in SCENARIOS:
            for fam in families:
                rows.append(one(fam, scen, seed, args.generations, 10.0, out))
                print(json.dumps(rows[-1]), flush=True)
        publish(rows, args.generations)
    return 0


def publish(rows: list[dict], generations: int) -> None:
    summary = summarise(rows)
    (ROOT / "docs" / "bench" / "families.json").write_text(
        json.dumps({"generations": generations, "summary": summary, "rows": rows}, indent=1), encoding="utf-8")
    seeds = min(s["seeds"] for s in summary)
    block = (f"{BEGIN}\n{table(summary, generations)}\n{seeds} seeds per row; made by `python benchmarks/families.py` "
             f"(docs/bench/families.json).\n{END}")
    _tables.replace_block(ROOT / "docs" / "controllers.md", BEGIN, END, block)


if __name__ == "__main__":
    sys.exit(main())
