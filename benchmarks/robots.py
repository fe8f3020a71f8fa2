"""Evolution on robots other than the hexapod (issue 15): does the GA find forward-walking gaits?

    python benchmarks/robots.py            # full: 30 generations per robot x engine, writes docs/robot.md's table
    python benchmarks/robots.py --quick    # a small one (< 60 s), table on stdout only (CI runs it)

For each robot and engine one run: the GA from a random population (``--init random``, so that the
first generation holds no preset gait), the ``sincos`` controller on the parametric robots and ``sine``
on the imported ones (whose legs are not coxa-femur-tibia chains), fitness ``distance`` (forward
displacement [m] of the base). The check is the issue's: the best score after the last generation is at
least twice the best of generation 0. Imported robots: the Unitree A1 of pybullet_data (URDF: MuJoCo and
PyBullet) and Gymnasium's ant (MJCF: MuJoCo only; PyBullet refuses it, joint armature); a row whose robot
an engine does not load gives the reason.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "robot.md"
BEGIN, END = "<!-- robots-benchmark:begin -->", "<!-- robots-benchmark:end -->"
DATA = Path(sysconfig.get_paths()["purelib"])
A1 = DATA / "pybullet_data" / "a1" / "a1.urdf"
ANT = DATA / "gymnasium" / "envs" / "mujoco" / "assets" / "ant.xml"

#: (label, --robot, controller)
ROBOTS = [
    ("quadruped", "quadruped", "sincos"),
    ("octopod", "octopod", "sincos"),
    ("A1 (URDF, pybullet_data)", f"{A1}:pose=[0,0.8,-1.6]", "sine"),
    ("ant (MJCF, Gymnasium)", str(ANT), "sine"),
]


def one(robot: str, controller: str, engine: str, generations: int, pop: int, duration: float, seed: int) -> dict:
    from gaitlab.api.errors import ConfigError
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    cfg = RunConfig(robot=robot, controller=controller, backend=engine, generations=generations, duration=duration,
                    seed=seed, optimizer="ga", optimizer_config={"init": "random", "pop_size": pop})
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            start_run(cfg, out=Path(tmp) / "run")
        except ConfigError as exc:
            return {"error": str(exc)}
        rows = [json.loads(line) for line in (Path(tmp) / "run" / "metrics.jsonl").read_text().splitlines()]
    best = [r["best_score"] for r in rows]
    g0, gn = best[0], max(best)
    return {"gen0": g0, "best": gn, "ratio": gn / g0 if g0 > 0 else float("inf"), "ok": gn >= 2 * g0 and gn > 0,
            "wall_s": round(time.perf_counter() - t0, 1)}


def table(rows: list[dict], generations: int) -> str:
    head = (f"| robot | engine | gen-0 best [m] | best after {generations} gen. [m] | ratio | >= 2x | wall [s] |\n"
            "|---|---|---|---|---|---|---|\n")
    out = []
    for r in rows:
        if "error" in r:
            out.append(f"| {r['label']} | {r['engine']} | not loaded: {r['error']} | | | | |")
        else:
            ratio = f"{r['ratio']:.1f}" if math.isfinite(r["ratio"]) else "- (gen-0 best <= 0)"
            out.append(f"| {r['label']} | {r['engine']} | {r['gen0']:.3f} | {r['best']:.3f} | {ratio} | "
                       f"{'yes' if r['ok'] else 'NO'} | {r['wall_s']:.0f} |")
    return head + "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 generations, the quadruped only, no doc update")
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--pop-size", type=int, default=12)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    robots = ROBOTS[:1] if a.quick else ROBOTS
    gens, pop, dur = (3, 8, 1.0) if a.quick else (a.generations, a.pop_size, a.duration)
    rows = []
    for label, robot, controller in robots:
        for engine in ("mujoco", "pybullet"):
            r = one(robot, controller, engine, gens, pop, dur, a.seed)
            rows.append({"label": label, "engine": engine, **r})
            print(json.dumps(rows[-1]), flush=True)
    text = table(rows, gens)
    cmd = (f"python benchmarks/robots.py --generations {gens} --pop-size {pop} --duration {dur:g} --seed {a.seed}"
           f"  # per row: gaitlab run --robot R --controller C --init random --generations {gens} "
           f"--pop-size {pop} --duration {dur:g} --seed {a.seed} --backend E")
    print(text)
    if not a.quick:
        body = f"{BEGIN}\n{text}\nCommand: `{cmd}`\n{END}"
        doc = DOC.read_text()
        if BEGIN in doc:
            doc = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda m: body, doc, flags=re.S)
        else:
            doc += "\n" + body + "\n"
        DOC.write_text(doc)
    failed = [r for r in rows if "error" not in r and not r["ok"]]
    return 1 if failed and not a.quick else 0


if __name__ == "__main__":
    sys.exit(main())
