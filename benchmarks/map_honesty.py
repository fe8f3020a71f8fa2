"""Does a map's score hold on other engines and step sizes? Its best elites replayed everywhere.

    python benchmarks/map_honesty.py                       # the shipped maps' 10 best elites
    python benchmarks/map_honesty.py --maps hexapod-sincos-honest --top 50 --out docs/bench/map-honesty.json
    python benchmarks/map_honesty.py --seeds 10            # and each elite over 10 episodes with servo noise
    python benchmarks/map_honesty.py --quick               # 2 elites of the default map (CI)

Each elite is played intact, in the map's episode, on MuJoCo at 1, 2 (its default) and 5 ms, on PyBullet and,
where installed, on Drake; the table gives each score as a share of the elite's map score and how many
elites stay within 20 % of it on every variant. A map whose best gaits exploit one engine's contact model
or step size fails here: the map score is an artefact, and IT&E's prior with it.

One nominal episode can mislead on a gait whose heading wanders (its forward distance depends on how far it
turned): with ``--seeds N`` every elite is also played N times on each variant with servo-command noise
(``noise:std=0.02``, seeds 0..N-1), and a second table gives the best elite's mean and spread over them.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

#: The variants every elite is replayed on: (label, backend, fidelity profile).
VARIANTS = [("MuJoCo 1 ms", "mujoco", "fine"), ("MuJoCo 2 ms", "mujoco", "reference"),
            ("MuJoCo 5 ms", "mujoco", "draft"), ("PyBullet", "pybullet", "reference"),
            ("Drake", "drake", "reference")]
TOLERANCE = 0.2
#: Servo-command noise of the ``--seeds`` episodes [rad] (the recovery benchmarks' noise).
NOISE = 0.02


def replay(bmap, rows: np.ndarray, defects: tuple[dict, ...] = ()) -> dict[str, np.ndarray]:
    """Scores [m] of the map's elites ``rows`` (K,) on every installed variant, with ``defects`` (none: the
    intact, noise-free robot) -> label -> (K,)."""
    from gaitlab.runs.config import RunConfig
    from gaitlab.studies.adapt import score_params

    out = {}
    for label, backend, fidelity in VARIANTS:
        if backend == "drake" and importlib.util.find_spec("pydrake") is None:
            continue
        cfg = RunConfig(backend=backend, fidelity=fidelity, controller=bmap.controller,
                        controller_config=dict(bmap.controller_config), robot=bmap.robot, duration=bmap.duration,
                        control_dt=bmap.control_dt, fitness=bmap.fitness, fitness_config=dict(bmap.fitness_config),
                        defects=tuple(defects))
        out[label] = np.asarray(score_params(cfg, bmap.solutions[rows]), dtype=float)
    return out


def study(name: str, top: int, seeds: int = 0) -> dict:
    """The map ``name``'s ``top`` best elites replayed on every variant: nominally and, with ``seeds``, over
    that many episodes with servo noise (``noisy``: label -> (seeds, top) scores [m])."""
    from gaitlab.optimizers.maps import load_map
    from gaitlab.runs.store import versions

    bmap = load_map(name or None)
    rows = np.argsort(-bmap.objectives, kind="stable")[:top]
    scores = replay(bmap, rows)
    ref = bmap.objectives[rows]
    shares = {k: (v / ref).tolist() for k, v in scores.items()}
    within = np.all([np.abs(np.asarray(s) - 1) <= TOLERANCE for s in shares.values()], axis=0)
    out = {"map": name or "default", "engines": bmap.backend, "aggregate": bmap.aggregate, "top": int(len(rows)),
           "map_scores": ref.tolist(), "scores": {k: v.tolist() for k, v in scores.items()}, "shares": shares,
           "within": int(within.sum()), "best_within": bool(within[0]), "versions": versions()}
    if seeds:
        draws = [replay(bmap, rows, ({"name": "noise", "std": NOISE, "seed": s},)) for s in range(seeds)]
        out["noise"] = NOISE
        out["noisy"] = {k: np.array([d[k] for d in draws]).tolist() for k in scores}
    return out


def table(results: list[dict]) -> str:
    labels = [v[0] for v in VARIANTS if any(v[0] in r["scores"] for r in results)]
    head = ("| map (scored on) | elites | best elite's map score [m] | " + " | ".join(f"best on {x}" for x in labels)
            + " | median share over the elites, worst variant | elites within 20 % everywhere |")
    lines = [head, "|" + "---|" * (5 + len(labels))]
    for r in results:
        best = [f"{r['scores'][x][0]:.3f} ({100 * r['shares'][x][0]:.0f} %)" if x in r["scores"] else "-"
                for x in labels]
        worst = np.min([r["shares"][x] for x in r["scores"]], axis=0)
        lines.append(f"| {r['map']} ({r['engines']}{', ' + r['aggregate'] if r['aggregate'] else ''}) | {r['top']} | "
                     f"{r['map_scores'][0]:.3f} | " + " | ".join(best)
                     + f" | {100 * float(np.median(worst)):.0f} % | {r['within']}/{r['top']} |")
    return "\n".join(lines) + "\n"


def noisy_table(results: list[dict]) -> str:
    """The best elite of each map over its noisy episodes: mean +- std [m] and the mean's share of the map
    score, per variant (maps run without ``--seeds`` are left out)."""
    results = [r for r in results if "noisy" in r]
    if not results:
        return ""
    labels = [v[0] for v in VARIANTS if any(v[0] in r["noisy"] for r in results)]
    n = len(next(iter(results[0]["noisy"].values())))
    lines = ["| map | best elite's map score [m] | " + " | ".join(f"{x}, {n} episodes" for x in labels) + " |",
             "|" + "---|" * (2 + len(labels))]
    for r in results:
        cells = []
        for x in labels:
            if x not in r["noisy"]:
                cells.append("-")
                continue
            v = np.asarray(r["noisy"][x])[:, 0]
            cells.append(f"{v.mean():.3f} ± {v.std():.3f} ({100 * v.mean() / r['map_scores'][0]:.0f} %)")
        lines.append(f"| {r['map']} | {r['map_scores'][0]:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--maps", default="", help="maps (names or paths, comma-separated; default: every shipped map)")
    ap.add_argument("--top", type=int, default=10, help="the best elites of each map to replay")
    ap.add_argument("--out", default="", help="write the results as JSON here")
    ap.add_argument("--seeds", type=int, default=0,
                    help=f"also play every elite this many times with servo noise ({NOISE} rad) on each variant")
    ap.add_argument("--quick", action="store_true", help="the default map's 2 best elites (with --seeds 2)")
    args = ap.parse_args(argv)
    from gaitlab.optimizers.maps import shipped_maps

    names = [""] if args.quick else ([m for m in args.maps.split(",") if m] or list(shipped_maps()))
    if args.seeds < 0:
        ap.error("--seeds must be >= 0")
    seeds = 2 if args.quick else args.seeds
    results = [study(n, 2 if args.quick else args.top, seeds) for n in names]
    sys.stdout.write(table(results))
    if seeds:
        sys.stdout.write("\n" + noisy_table(results))
    if args.out:
        Path(args.out).write_text(json.dumps({"schema": "gaitlab.map_honesty/1", "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
