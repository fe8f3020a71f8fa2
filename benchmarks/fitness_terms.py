"""Do the distance fitness's terms remove the rocking and curving of evolved gaits? (docs/optimizers.md)

For each weighting of the terms (none, yaw, tilt, yaw + tilt, drift, contact) the study's GA evolves a
``sincos`` gait from the tripod preset on the intact hexapod (MuJoCo, 10 s episodes, no t_max jitter) for
each seed; the best gait of each run is then played once more and described by the terms' own measures,
whatever fitness evolved it: distance [m], final heading error |yaw| [rad], RMS yaw [rad], tilt RMS [rad],
lateral drift [m], foot-contact share. Prints a table of medians over the seeds and writes the raw
numbers as JSON.

    python benchmarks/fitness_terms.py --seeds 5 --generations 20 --out fitness_terms.json
    python benchmarks/fitness_terms.py --quick      # 1 seed, 2 generations, 2 s episodes
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

os.environ.setdefault("GAITLAB_NO_REPORT", "1")

#: variant -> --fitness-opt weights (yaw, tilt [m/rad], drift [m/m], contact [m per share])
VARIANTS = {
    "distance": {},
    "yaw": {"yaw": 1.0},
    "tilt": {"tilt": 5.0},
    "yaw+tilt": {"yaw": 1.0, "tilt": 5.0},
    "drift": {"drift": 1.0},
    "contact": {"contact": 1.0},
}


def describe(params, duration: float, backend: str) -> dict:
    from gaitlab.engine.episode import EpisodeSpec, build_episode
    from gaitlab.fitnesses.terms import final_heading_error, term_values

    ep = build_episode(EpisodeSpec(controller="sincos", backend=backend, duration=duration))
    try:
        ro = ep.evaluator(np.asarray(params)[None], duration, with_rollout=True).rollout
    finally:
        ep.close()
    terms = term_values(ro)
    return {"distance": float(ro.base_pos[0, -1, 0] - ro.base_start[0, 0]),
            "heading": float(final_heading_error(ro)[0]), "yaw_rms": float(terms["yaw"][0]),
            "tilt_rms": float(terms["tilt"][0]), "drift": float(terms["drift"][0]),
            "contact": float(terms["contact"][0]), "flipped": bool(ro.flipped[0])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated variant names")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="-")
    a = ap.parse_args(argv)
    if a.quick:
        a.seeds, a.generations, a.duration = 1, 2, 2.0
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    names = a.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}; known: {', '.join(VARIANTS)}")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            rows[name] = []
            for seed in range(a.seeds):
                cfg = RunConfig(backend=a.backend, controller="sincos", optimizer="ga",
                                optimizer_config={"tmax_jitter": False}, fitness="distance",
                                fitness_config=VARIANTS[name], generations=a.generations, seed=seed,
                                duration=a.duration)
                res = start_run(cfg, out=os.path.join(tmp, f"{name}-{seed}"))
                rows[name].append({"seed": seed, "score": float(res.best_score),
                                   **describe(res.best_params, a.duration, a.backend)})
                print(name, rows[name][-1], file=sys.stderr, flush=True)
    keys = ["distance", "heading", "yaw_rms", "tilt_rms", "drift", "contact"]
    print(f"| fitness (--fitness-opt) | {' | '.join(keys)} |")
    print("|---" * (len(keys) + 1) + "|")
    for name, rs in rows.items():
        med = [float(np.median([r[k] for r in rs])) for k in keys]
        opt = ",".join(f"{k}={v:g}" for k, v in VARIANTS[name].items()) or "none"
        print(f"| {name} ({opt}) | " + " | ".join(f"{m:.3f}" for m in med) + " |")
    text = json.dumps({"args": vars(a), "rows": rows}, indent=1)
    if a.out == "-":
        print(text if not a.quick else "", end="")
    else:
        with open(a.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
