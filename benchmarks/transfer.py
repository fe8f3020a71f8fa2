"""Gaits that transfer (issue 17): evolved on MuJoCo, PyBullet, Drake, several engines at once, or under
randomised physics, then played on every installed engine (Drake where pydrake is installed).

    python benchmarks/transfer.py --out bench-transfer            # the full benchmark (resumable), figures to docs/
    python benchmarks/transfer.py --quick                         # a miniature (< 60 s), table on stdout (CI)

The full benchmark is ``gaitlab bench transfer`` over the study's heavy damage with 40 generations (320
gaits per engine; every mode: the evolved-on x played-on matrix of MuJoCo, PyBullet and Drake, both and
randomised), then the intact robot, the study's light damage and S1-S4 with 10 generations (80 gaits per
engine; MuJoCo, PyBullet and both), 10 seeds each, the study's GA (population 8) from a random population,
10 s episodes, early stop on flips (exact: it changes no score). Modes whose engine is not installed are
left out. It copies the summary to docs/bench/transfer.json and the figure to
docs/figures/bench-transfer.png; docs/transfer.md discusses them.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: (scenarios, generations, modes) of the full benchmark, in the order they run. Randomised physics (4 draws,
#: about 5x a MuJoCo run's cost with its 1-2 ms timesteps) only on the heavy damage: what fits a session.
PLAN = [(["study-heavy"], 40, ("mujoco", "pybullet", "drake", "both", "randomized")),
        (["intact", "study-light", "S1", "S2", "S3", "S4"], 10, ("mujoco", "pybullet", "both"))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench-transfer", help="folder of the run folders and summaries (resumable)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--modes", default=None, help="only these modes (default: the plan's)")
    ap.add_argument("--only", default=None, help="one scenario of the plan")
    ap.add_argument("--merge", action="store_true",
                    help="with --only: replace that scenario's runs in docs/bench/transfer.json and the figure")
    ap.add_argument("--quick", action="store_true", help="2 generations of 1 s episodes, 1 seed, on stdout only")
    args = ap.parse_args(argv)

    from gaitlab.studies.transfer import (
        default_modes,
        markdown_table,
        matrix_table,
        played_engines,
        run_transfer,
    )

    installed = default_modes()
    if args.quick:
        modes = args.modes.split(",") if args.modes else installed
        with tempfile.TemporaryDirectory() as tmp:
            data = run_transfer(["study-heavy"], modes, [0], 2, tmp, duration=1.0)
        print(markdown_table(data["summary"]))
        print(matrix_table(data["summary"]))
        rows = data["rows"]
        engines = played_engines()
        bad = [r for r in rows if set(r["played"]) != set(engines)
               or not all(p["failure"] in (None, "flipped") for p in r["played"].values())]
        if len(rows) != len(modes) or bad:
            print(f"transfer benchmark: {len(rows)} rows for {len(modes)} modes, {len(bad)} diverged or not played "
                  f"on every engine ({', '.join(engines)})", file=sys.stderr)
            return 1
        return 0

    out = Path(args.out)
    seeds = list(range(args.seeds))
    parts = []
    for scenarios, generations, modes in PLAN:
        modes = [m for m in modes if m in installed and (args.modes is None or m in args.modes.split(","))]
        if args.only:
            scenarios = [s for s in scenarios if s == args.only]
            if not scenarios:
                continue
        # seeds outermost: an interrupted benchmark has every scenario and mode at the same number of seeds
        data = run_transfer(scenarios, modes, seeds, generations, out / f"g{generations}",
                            progress=lambda r: print(f"{r['scenario']} {r['mode']} seed {r['seed']}: " + " / ".join(
                                f"{p['score']:.3f}" for p in r["played"].values()) + " m", flush=True))
        parts.append(data)
    if not args.only:
        _publish(parts, out)
    elif args.merge:
        _merge(args.only, parts, out)
    return 0


def _merge(scenario: str, parts: list[dict], out: Path) -> None:
    """``scenario``'s new runs in place of its old ones in docs/bench/transfer.json, on the engines that file
    was made with (a newer run also plays Drake: its full rows go to docs/bench/transfer-SCENARIO.json), the
    figure redrawn from the whole; the scenario's rows of the table are printed, to replace its rows in
    docs/transfer.md and docs/bench/transfer.md."""
    import json

    from gaitlab.studies.transfer import markdown_table, plot_transfer, summarise

    path = ROOT / "docs" / "bench" / "transfer.json"
    old = json.loads(path.read_text(encoding="utf-8"))
    new_rows = [r for p in parts for r in p["rows"]]
    (ROOT / "docs" / "bench" / f"transfer-{scenario}.json").write_text(json.dumps(
        {"schema": "gaitlab.bench_transfer/1", "scenario": scenario, "rows": new_rows,
         "summary": [x for p in parts for x in p["summary"]]}, indent=1), encoding="utf-8")
    engines = sorted({e for r in old["rows"] for e in r["played"]})
    kept = [dict(r, played={e: r["played"][e] for e in engines}) for r in new_rows]
    summary = summarise(kept)
    at = next((i for i, r in enumerate(old["rows"]) if r["scenario"] == scenario), len(old["rows"]))
    rows = [r for r in old["rows"] if r["scenario"] != scenario]
    rows[at:at] = kept
    at = next((i for i, x in enumerate(old["summary"]) if x["scenario"] == scenario), len(old["summary"]))
    summ = [x for x in old["summary"] if x["scenario"] != scenario]
    summ[at:at] = summary
    path.write_text(json.dumps(dict(old, rows=rows, summary=summ), indent=1), encoding="utf-8")
    plot_transfer(rows, ROOT / "docs" / "figures" / "bench-transfer.png")
    table = markdown_table(summary)
    (out / f"transfer-{scenario}.md").write_text(table, encoding="utf-8")
    print(table)


def _publish(parts: list[dict], out: Path) -> None:
    """Every scenario's summary in one docs/bench/transfer.json, the figure to docs/figures."""
    import json

    from gaitlab.studies.transfer import markdown_table, matrix_table, plot_transfer

    rows = [r for p in parts for r in p["rows"]]
    summary = [s for p in parts for s in p["summary"]]
    data = {"schema": "gaitlab.bench_transfer/1", "plan": [[s, g, list(m)] for s, g, m in PLAN],
            "randomized": parts[0]["randomized"], "summary": summary, "rows": rows}
    (ROOT / "docs" / "bench" / "transfer.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    plot_transfer(rows, ROOT / "docs" / "figures" / "bench-transfer.png")
    table = markdown_table(summary) + "\n" + matrix_table(summary)
    (out / "transfer.md").write_text(table, encoding="utf-8")
    print(table)
    shutil.copyfile(out / "transfer.md", ROOT / "docs" / "bench" / "transfer.md")


if __name__ == "__main__":
    sys.exit(main())
