"""Do shortened legs break the simulation? The map's best elites on stiff, light legs, at several steps.

    python benchmarks/stiff_servos.py --top 300 --pybullet-top 50 --publish      # docs/bench/stiff-servos.json
    python benchmarks/stiff_servos.py --threshold --top 300 --publish            # docs/bench/stiff-servos-threshold.json
    python benchmarks/stiff_servos.py --quick                                        # 4 elites, 2 cases (CI)

A leg cut short keeps its servos (kp 8 N m/rad, kv 0.05 N m s/rad) on a segment with a few per cent of its
inertia: the stiffest servo mode's natural frequency omega climbs from 206 rad/s (intact) to about 1,000 (30 %)
and 3,700 rad/s (10 %). On MuJoCo such a robot diverges at the coarser steps; on PyBullet, whose servo torque
is computed from the state before each step, the light segment chatters and throws the robot over. Both
backends integrate such a robot in sub-steps (MuJoCo: ``servo_step_limit``; PyBullet: ``stable_servos``).
For each damage this script plays the default map's best elites with the sub-steps off and on (the
default): the diverged episodes (flagged unstable, scored as a flip), the flipped ones, the median score,
the sub-steps used and the time taken. With ``--threshold`` it plays, on MuJoCo with the sub-steps off, steps
chosen to put omega h on either side of the limit: where divergence starts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

#: (label, defect specs) of the damages played.
DAMAGES = [
    ("intact", ()),
    ("FR tibia cut to 40 % (study-light)", ({"name": "shorten-leg", "leg": "FR", "fraction": 0.4, "segments": "tibia"},)),
    ("FR cut to 30 %", ({"name": "shorten-leg", "leg": "FR", "fraction": 0.3, "segments": "tibia+femur"},)),
    ("FR+RL cut to 30 %", tuple({"name": "shorten-leg", "leg": leg, "fraction": 0.3, "segments": "tibia+femur"}
                                for leg in ("FR", "RL"))),
    ("FR cut to 20 %", ({"name": "shorten-leg", "leg": "FR", "fraction": 0.2, "segments": "tibia+femur"},)),
    ("FR cut to 10 %", ({"name": "shorten-leg", "leg": "FR", "fraction": 0.1, "segments": "tibia+femur"},)),
]
#: MuJoCo steps played [s] (the fine, reference and draft profiles').
STEPS = (0.001, 0.002, 0.005)
#: ``--threshold``: (damage index in DAMAGES, steps [s], each a whole fraction of the 10 ms control period).
THRESHOLD = [(1, (0.005, 0.0025)), (2, (0.002, 0.00125, 0.001)), (4, (0.001, 0.01 / 12)),
             (5, (0.0005, 0.0004, 0.01 / 36, 0.00025))]


def _config(bmap, backend: str, defects, backend_config: dict):
    from gaitlab.runs.config import RunConfig

    return RunConfig(backend=backend, backend_config=dict(backend_config), controller=bmap.controller,
                     controller_config=dict(bmap.controller_config), fitness=bmap.fitness,
                     fitness_config=dict(bmap.fitness_config), robot=bmap.robot, duration=bmap.duration,
                     control_dt=bmap.control_dt, defects=tuple(defects), executor="auto")


def play(bmap, params: np.ndarray, backend: str, defects, backend_config: dict) -> dict:
    """Play (K, P) ``params`` -> diverged count, seconds, and (MuJoCo) the model's stiffest servo mode and
    sub-steps."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components

    comps = build_components(_config(bmap, backend, defects, backend_config), get_registry())
    try:
        start = time.perf_counter()
        result = comps.evaluator(params, with_rollout=False)
        seconds = time.perf_counter() - start
        model = comps.evaluator.model
        out = {"diverged": int(sum(f == "unstable" for f in result.failures)),
               "flipped": int(sum(f == "flipped" for f in result.failures)), "of": int(len(params)),
               "seconds": round(seconds, 2), "median_score": float(np.median(result.scores)),
               "divide": int(model.divide)}
        if backend == "mujoco":
            out.update(omega=round(float(model.servo_omega), 1), joint=model.servo_joint)
        return out
    finally:
        comps.close()


def study(top: int, damages, steps, pybullet_top: int = 0) -> dict:
    """Every damage on MuJoCo at every step and (``pybullet_top`` > 0: that many elites) on PyBullet at its 2 ms,
    sub-steps off and on."""
    from gaitlab.backends.mujoco import MujocoConfig
    from gaitlab.optimizers.maps import load_map
    from gaitlab.runs.store import versions

    bmap = load_map(None)
    order = np.argsort(-bmap.objectives, kind="stable")
    params = bmap.solutions[order[:top]]
    rows = []
    for label, defects in damages:
        for h in steps:
            off = play(bmap, params, "mujoco", defects, {"timestep": h, "servo_step_limit": 0})
            on = play(bmap, params, "mujoco", defects, {"timestep": h})
            rows.append({"damage": label, "engine": "mujoco", "timestep": h, "omega": on["omega"],
                         "omega_h": round(on["omega"] * h, 3), "joint": on["joint"], "divide": on["divide"],
                         "off": off, "on": on})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        if pybullet_top:
            few = bmap.solutions[order[:pybullet_top]]
            off = play(bmap, few, "pybullet", defects, {"stable_servos": False})
            on = play(bmap, few, "pybullet", defects, {})
            rows.append({"damage": label, "engine": "pybullet", "timestep": 0.002, "divide": on["divide"],
                         "off": off, "on": on})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return {"schema": "gaitlab.stiff_servos/2", "map": "default", "top": int(top), "pybullet_top": int(pybullet_top),
            "servo_step_limit": MujocoConfig().servo_step_limit, "rows": rows, "versions": versions()}


def threshold(top: int) -> dict:
    """Diverged episodes with the sub-steps off at the THRESHOLD steps -> {"rows": [...]}, each with omega h."""
    from gaitlab.optimizers.maps import load_map
    from gaitlab.runs.store import versions

    bmap = load_map(None)
    params = bmap.solutions[np.argsort(-bmap.objectives, kind="stable")[:top]]
    rows = []
    for i, steps in THRESHOLD:
        label, defects = DAMAGES[i]
        for h in steps:
            off = play(bmap, params, "mujoco", defects, {"timestep": h, "servo_step_limit": 0})
            rows.append({"damage": label, "timestep": h, "omega": off["omega"], "omega_h": round(off["omega"] * h, 3),
                         "off": off})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return {"schema": "gaitlab.stiff_servos_threshold/1", "map": "default", "top": int(top), "rows": rows,
            "versions": versions()}


def threshold_table(result: dict) -> str:
    lines = ["| damage | step [ms] | omega h | flagged unstable, sub-steps off |", "|---|---|---|---|"]
    for r in sorted(result["rows"], key=lambda r: r["omega_h"]):
        lines.append(f"| {r['damage']} | {r['timestep'] * 1e3:.3g} | {r['omega_h']:.2f} | "
                     f"{r['off']['diverged']}/{r['off']['of']} |")
    return "\n".join(lines) + "\n"


#: Damages whose remaining failures with the sub-steps on are not the step's: a tibia cut to 10 % (12 mm, 2e-6
#: kg m^2 about its joint) under a saturated 1.5 N m servo spins past gaitlab's joint-speed check
#: (:data:`gaitlab.engine.checks.MAX_JOINT_SPEED`, 1,000 rad/s): the servo model has no rotor inertia.
SPEED_LIMITED = ("FR cut to 10 %",)


def table(result: dict) -> str:
    """Markdown: one line per damage and engine, each step's diverged / flipped episodes without and with the
    sub-steps, and the median score with them."""
    steps = sorted({r["timestep"] for r in result["rows"] if r["engine"] == "mujoco"})
    cols = [("mujoco", h) for h in steps] + ([("pybullet", 0.002)] if any(r["engine"] == "pybullet"
                                                                          for r in result["rows"]) else [])
    names = {"mujoco": "MuJoCo", "pybullet": "PyBullet"}
    head = ("| damage | omega [rad/s] | " + " | ".join(f"{names[e]} {h * 1e3:g} ms" for e, h in cols) + " |")
    lines = [head, "|" + "---|" * (2 + len(cols))]
    for label in dict.fromkeys(r["damage"] for r in result["rows"]):
        mine = {(r["engine"], r["timestep"]): r for r in result["rows"] if r["damage"] == label}
        cells = []
        for key in cols:
            r = mine.get(key)
            if r is None:
                cells.append("-")
                continue
            off, on = r["off"], r["on"]
            cells.append(f"{off['diverged']}+{off['flipped']} / {on['diverged']}+{on['flipped']} (x{r['divide']}), "
                         f"{off['median_score']:.2f} / {on['median_score']:.2f} m")
        omega = next(r["omega"] for r in mine.values() if r["engine"] == "mujoco")
        lines.append(f"| {label} | {omega:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + (f"\n\nEach cell: diverged + flipped episodes with the sub-steps off / on (the sub-steps "
                               f"used), then the median score off / on; of {result['top']} elites on MuJoCo and "
                               f"{result.get('pybullet_top', 0)} on PyBullet.\n")


def check(result: dict) -> list[str]:
    """What the sub-steps must give: no diverged episode with them (but where SPEED_LIMITED), and an untouched
    intact robot."""
    bad = []
    for r in result["rows"]:
        where = f"{r['damage']} on {r['engine']} at {r['timestep']} s"
        if r["on"]["diverged"] and r["damage"] not in SPEED_LIMITED:
            bad.append(f"{where}: {r['on']['diverged']} diverged with the sub-steps")
        if r["damage"] == "intact" and r["divide"] != 1:
            bad.append(f"{where}: the intact robot divided into {r['divide']}")
    return bad


def publish(result: dict, name: str, table_md: str) -> None:
    """``result`` to docs/bench/NAME.json and its table between the ``<!-- NAME:start/end -->`` markers of
    docs/robot.md."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _tables

    (ROOT / "docs" / "bench" / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
    begin, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if not _tables.replace_block(ROOT / "docs" / "robot.md", begin, end, f"{begin}\n{table_md}{end}"):
        print(f"warning: docs/robot.md has no {begin} markers; its table was not written", file=sys.stderr)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--top", type=int, default=300, help="the default map's best elites to play")
    ap.add_argument("--out", default="", help="write the results as JSON here")
    ap.add_argument("--publish", action="store_true", help="write the JSON and the table into docs/")
    ap.add_argument("--pybullet-top", type=int, default=100, help="elites played on PyBullet (0: MuJoCo only)")
    ap.add_argument("--threshold", action="store_true",
                    help="with the sub-steps off, the steps around the limit (where divergence starts)")
    ap.add_argument("--quick", action="store_true",
                    help="4 elites (2 on PyBullet), intact and FR cut to 30 %%, at 2 ms (CI)")
    args = ap.parse_args(argv)
    if args.top < 1:
        ap.error("--top must be >= 1")
    if args.threshold:
        result = threshold(4 if args.quick else args.top)
        sys.stdout.write(threshold_table(result))
        if args.out:
            Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
        if args.publish and not args.quick:
            publish(result, "stiff-servos-threshold", threshold_table(result))
        return 0
    if args.quick:
        result = study(4, [DAMAGES[0], DAMAGES[2]], (0.002,), pybullet_top=2)
    else:
        result = study(args.top, DAMAGES, STEPS, pybullet_top=max(0, args.pybullet_top))
    sys.stdout.write(table(result))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    if args.publish and not args.quick:
        publish(result, "stiff-servos", table(result))
    bad = check(result)
    for line in bad:
        print(f"stiff_servos: {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
