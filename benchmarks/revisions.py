"""Throughput of this checkout against an earlier commit, measured in one run (issue 11).

    python benchmarks/revisions.py --base fde0db5          # round one's last commit against this tree
    python benchmarks/revisions.py --quick --out -         # small populations (CI runs it)

A change that only moves code (the round-two architecture work) must not cost throughput. The
machines are shared and noisy, so absolute evaluations per second of two separate runs say little;
what is compared is the ratio that ``benchmarks/throughput.py`` measures within one process -- gaitlab's
time for a population against the engine's own limit for the same work (a bare ``mujoco.rollout`` of
the same controls; PyBullet's bare servo loop) -- for each revision, with the revisions' runs
interleaved (base, this, base, this, ...). The base revision is exported with ``git archive`` into a
temporary folder and imported through ``PYTHONPATH``; the same (this checkout's) benchmark script
drives both, so both are measured by the same code.

Writes a Markdown table (``--out``, default: a section of docs/performance.md is printed for pasting;
``-``: stdout only) and the raw numbers (``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks" / "throughput.py"
ROUND_ONE = "fde0db5"  # the last commit of round one (before the issue-11 redesign)

# (label, path in the throughput JSON, the target's tolerance)
MEASURES = [
    ("MuJoCo, `threads` executor, all cores", ("mujoco", "ratio")),
    ("MuJoCo, 1 thread", ("mujoco", "ratio_1")),
    ("PyBullet, `processes` executor, all cores", ("pybullet", "N", "ratio")),
    ("PyBullet, 1 worker", ("pybullet", "1", "ratio")),
]


def export(rev: str, into: Path) -> str:
    """Export ``rev`` of this repository into ``into`` (no .git); return its full hash."""
    found = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", rev + "^{commit}"],
                           capture_output=True, text=True)
    if found.returncode != 0:
        raise SystemExit(f"revision {rev!r} is not in this clone (a shallow clone? 'git fetch --unshallow')")
    sha = found.stdout.strip()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", sha], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return sha


def measure(tree: Path, args, out_json: Path) -> dict:
    """Run this checkout's throughput benchmark with ``tree``'s gaitlab first on the import path."""
    env = {**os.environ, "PYTHONPATH": str(tree) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    check = subprocess.run([sys.executable, "-c", "import gaitlab, os; print(os.path.dirname(gaitlab.__file__))"],
                           env=env, cwd=tree.parent, check=True, capture_output=True, text=True).stdout.strip()
    if Path(check).resolve() != (tree / "gaitlab").resolve():
        raise SystemExit(f"gaitlab imported from {check}, not from {tree}: is an older gaitlab installed "
                         "non-editable in this environment?")
    cmd = [sys.executable, str(BENCH), "--skip", "memory,ga", "--pop", str(args.pop), "--duration",
           str(args.duration), "--repeats", str(args.repeats), "--pb-repeats", str(args.pb_repeats),
           "--json", str(out_json), "--out", "-"]
    proc = subprocess.run(cmd, env=env, cwd=tree.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"throughput benchmark failed on {tree}:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    return json.loads(out_json.read_text())


def pick(d: dict, path: tuple) -> float:
    for key in path:
        if key == "N":
            key = str(max(int(k) for k in d if k.isdigit()))
        d = d[key]
    return float(d)


def table(base_sha: str, head_label: str, runs: dict[str, list[dict]]) -> str:
    rows = ["| of the engine limit (wall time) | base " + base_sha[:7] + " | " + head_label + " | this / base | target |",
            "|---|---|---|---|---|"]
    worst = 1.0
    for label, path in MEASURES:
        b = statistics.median(pick(r, path) for r in runs["base"])
        h = statistics.median(pick(r, path) for r in runs["head"])
        rel = h / b
        worst = min(worst, rel)
        ok = "met" if rel >= 0.95 else "**not met**"
        rows.append(f"| {label} | {b:.0%} | {h:.0%} | {rel:.3f} | >= 0.95: {ok} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None,
                    help=f"the revision to compare with (default: round one's end, {ROUND_ONE}; with --quick: HEAD, "
                         "which a shallow clone also has)")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved runs of each revision")
    ap.add_argument("--pop", type=int, default=32)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pb-repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="tiny populations, one round (checks it runs)")
    ap.add_argument("--json", default=None, help="write the raw numbers here")
    ap.add_argument("--out", default="-", help="write the Markdown table here ('-': stdout)")
    args = ap.parse_args(argv)
    if args.quick:
        args.rounds, args.pop, args.duration, args.repeats, args.pb_repeats = 1, 4, 0.5, 1, 1
    if args.base is None:
        args.base = "HEAD" if args.quick else ROUND_ONE
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "gaitlab"],
                           capture_output=True, text=True).stdout.strip()
    head_sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    head_label = f"this tree ({head_sha[:7]}{', modified' if dirty else ''})"
    runs: dict[str, list[dict]] = {"base": [], "head": []}
    with tempfile.TemporaryDirectory(prefix="gaitlab-rev-") as tmp:
        base_tree = Path(tmp) / "base"
        base_tree.mkdir()
        base_sha = export(args.base, base_tree)
        for r in range(args.rounds):
            order = [("base", base_tree), ("head", ROOT)]
            for name, tree in order if r % 2 == 0 else order[::-1]:
                print(f"round {r + 1}/{args.rounds}: {name}", file=sys.stderr, flush=True)
                runs[name].append(measure(tree, args, Path(tmp) / f"{name}-{r}.json"))
                if args.json:  # what is measured so far survives an interrupted benchmark
                    Path(args.json).write_text(json.dumps({"base": base_sha, "head": head_sha, "dirty": bool(dirty),
                                                           "runs": runs}, indent=1, default=float))
    text = "\n".join([
        f"Command: `python benchmarks/revisions.py --base {args.base} --rounds {args.rounds} --pop {args.pop} "
        f"--duration {args.duration} --repeats {args.repeats} --pb-repeats {args.pb_repeats}`", "",
        table(base_sha, head_label, runs), "",
        f"Each cell: the median over {args.rounds} interleaved runs of `benchmarks/throughput.py` "
        f"(pop {args.pop}, {args.duration:g} s episodes), each the median of its own repeats.",
    ])
    if args.json:
        Path(args.json).write_text(json.dumps({"base": base_sha, "head": head_sha, "dirty": bool(dirty),
                                               "runs": runs}, indent=1, default=float))
    if args.out == "-":
        print(text)
    else:
        Path(args.out).write_text(text + "\n")
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
