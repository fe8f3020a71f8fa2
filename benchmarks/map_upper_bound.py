"""How far can any map-based adaptation get? Every elite of a map played on a damaged robot.

    python benchmarks/map_upper_bound.py --scenarios S1            # the shipped map, every elite, MuJoCo
    python benchmarks/map_upper_bound.py --quick                   # 64 elites, 1 s episodes (CI)
    python benchmarks/map_upper_bound.py --map runs/my-map --scenarios S1,S2   # another map

IT&E only ever plays gaits of its map, so the best elite on the damaged robot bounds what it can
recover. The script plays every elite on each scenario (the map's episode: 5 s, its controller, MuJoCo,
no noise, early stop on flips, which changes no score) and prints the best, as a share of the map's best
gait on the intact robot (IT&E's "intact performance"), and how many elites reach 90 % of it. The
numbers in docs/benchmarks.md come from the first command.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def upper_bound(scenario: str, limit: int | None = None, duration: float | None = None, map_path: str = "") -> dict:
    """Every (or the first ``limit``) elite of a map (default: the shipped one) on ``scenario``."""
    from gaitlab.core.plugins import get_registry
    from gaitlab.core.runner import RunConfig, build_components
    from gaitlab.optimizers.maps import load_map

    bmap = load_map(map_path or None)
    elites = bmap.solutions if limit is None else bmap.solutions[:limit]
    intact = bmap.objectives if limit is None else bmap.objectives[:limit]
    cfg = RunConfig(scenario=scenario, controller=bmap.controller, controller_config=bmap.controller_config,
                    duration=duration or bmap.duration, control_dt=bmap.control_dt, backend=bmap.backend,
                    early_stop=True)
    comps = build_components(cfg, get_registry())
    t0 = time.perf_counter()
    try:
        scores = comps.evaluator(elites, with_rollout=False).scores
    finally:
        comps.close()
    best_intact = float(np.max(bmap.objectives))
    order = np.argsort(-scores)
    return {"scenario": scenario, "map": bmap.source, "elites": int(len(scores)), "map_best_intact_m": best_intact,
            "best_damaged_m": float(scores[order[0]]), "share_of_map_best": float(scores[order[0]] / best_intact),
            "best_elite_intact_m": float(intact[order[0]]),
            "elites_at_90pct": int(np.sum(scores >= 0.9 * best_intact)),
            "median_damaged_m": float(np.median(scores)), "wall_s": round(time.perf_counter() - t0, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", default="S1")
    ap.add_argument("--quick", action="store_true", help="64 elites, 1 s episodes")
    ap.add_argument("--map", default="", help="a map file or map-elites run folder (default: the shipped map)")
    args = ap.parse_args(argv)
    for scen in args.scenarios.split(","):
        row = upper_bound(scen, 64 if args.quick else None, 1.0 if args.quick else None, args.map)
        print(json.dumps(row))
        if not np.isfinite(row["best_damaged_m"]):
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
