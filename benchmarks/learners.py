"""The learners side by side (issue 18): tabular Q-learning on two state-action spaces and the DQN,
intact and damaged.

    python benchmarks/learners.py --out bench-learners      # 10 seeds x 3 scenarios x 3 learners, MuJoCo (resumable)
    python benchmarks/learners.py --scenarios study-light,study-heavy --seeds 10
    python benchmarks/learners.py --quick                   # 1 seed, 2 generations of 1 s (CI)

Every run: 20 generations of the learner's episodes (``episodes_per_generation``, 10 by default: 200
learning episodes), 10 s episodes, MuJoCo, fitness ``distance``; a generation's score is the open-loop
distance of the greedy gait (docs/optimizers.md). Learners: ``qlearning`` on the ``poses`` gait (the
three leg-tip positions of Shahriari et al.: 9 states x 9 actions), ``qlearning-angles`` on selectable
joint angles (the study's proposed space: 81 states x 12 actions) and ``dqn`` on the same 12 actions
with a 68-number observation (the ``dqn`` extra). Per learner and scenario the medians over seeds of the
generation-0 best and the final best so far, with the interquartile range, and the seeds that doubled
their generation-0 best. Writes
docs/bench/learners.json (every run's numbers; rows of scenarios not re-run are kept) and the table
between the markers in docs/optimizers.md.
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
LEARNERS = ["qlearning", "qlearning-angles", "dqn"]
SCENARIOS = ["intact", "study-light", "study-heavy"]
JSON = ROOT / "docs" / "bench" / "learners.json"
BEGIN, END = "<!-- bench:learners:start -->", "<!-- bench:learners:end -->"


def one(learner: str, scenario: str, seed: int, generations: int, duration: float, out: Path) -> dict:
    """One learner run into ``out/<scenario>/<learner>/seed<seed>`` (resumed if unfinished) -> its row."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.adapt import _run_one

    cls = get_registry().get("optimizer", learner)
    cfg = RunConfig(optimizer=learner, controller=cls.controller_name or "sincos", scenario=scenario, seed=seed,
                    generations=generations, duration=duration)
    path = out / scenario / learner / f"seed{seed}"
    path.parent.mkdir(parents=True, exist_ok=True)
    _run_one(cfg, path)
    metrics = RunStore(path).read_metrics()
    return {"learner": learner, "scenario": scenario, "seed": seed, "gen0_best": metrics[0]["best_score"],
            "final_best": metrics[-1]["best_so_far"], "evaluations": metrics[-1]["evaluations"],
            "wall_s": sum(m["wall_s"] for m in metrics)}


def summarise(rows: list[dict]) -> list[dict]:
    return _tables.summarise(rows, "learner", LEARNERS, SCENARIOS)


def table(summary: list[dict], generations: int = 20) -> str:
    return _tables.table(summary, "learner", generations)


def publish(rows: list[dict], generations: int, command: str) -> None:
    summary = summarise(rows)
    JSON.write_text(json.dumps({"generations": generations, "summary": summary, "rows": rows}, indent=1),
                    encoding="utf-8")
    block = (f"{BEGIN}\n{table(summary, generations)}\nMedians over seeds; made by `{command}` "
             f"(docs/bench/learners.json holds every run).\n{END}")
    _tables.replace_block(ROOT / "docs" / "optimizers.md", BEGIN, END, block)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench-learners", help="folder of the run folders (resumable)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--learners", default=",".join(LEARNERS))
    ap.add_argument("--quick", action="store_true", help="1 seed, 2 generations of 1 s on study-light, stdout only")
    args = ap.parse_args(argv)
    scenarios = _tables.names(args.scenarios, SCENARIOS, "--scenarios", "scenario")
    learners = _tables.names(args.learners, LEARNERS, "--learners", "learner")
    if args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            rows = [one(x, "study-light", 0, 2, 1.0, Path(tmp)) for x in learners]
        print(table(summarise(rows), 2))
        return 0 if all(np.isfinite(r["final_best"]) for r in rows) else 1
    out = Path(args.out)
    rows = _tables.kept_rows(JSON, lambda r: r["scenario"] in scenarios and r["learner"] in learners)
    command = "python benchmarks/learners.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for seed in range(args.seeds):  # seeds outermost: an interrupted benchmark is balanced
        for scen in scenarios:
            for learner in learners:
                rows.append(one(learner, scen, seed, args.generations, 10.0, out))
                print(json.dumps(rows[-1]), flush=True)
        publish(rows, args.generations, command.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
