"""A probe of the hexapod's left-right symmetry: a map plus the mirror images of its elites.

    python benchmarks/map_mirror.py --map map5 --check 900 --out mirrored.npz    # then, e.g.:
    python benchmarks/adaptation.py --only its-exact --seeds 1 --map mirrored.npz --out bench-mirror
    python benchmarks/map_mirror.py --quick        # CI: 8 elites, 1 s; fails if their mirror images score differently

The mirror image of a gait drives each leg with the genes of its mirror leg (FR <-> FL, MR <-> ML,
RR <-> RL; gaitlab's joint conventions make one gait law fit mirrored legs, docs/robot.md). ``--check N``
replays N mirrored elites on the map's (first) engine and prints how far their scores are from their originals'
(a symmetric model gives the same score) and from the mirrored duty factors. ``--out`` writes the map
with the mirror images added, each cell keeping the better elite, the mirrored elites carrying their
originals' scores: a probe, so the check says how far to trust it. ``--images-only`` writes only the
mirror images that would enter the map (a new cell, or one whose elite scores less than the image's
original): the seed of an honest build that re-scores them (``map-elites:seed_map=images.npz`` on the map's
engines), whose map is then merged with the original one (``scripts/merge_maps.py --best-per-cell``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from gaitlab.api.robot import mirror_columns, mirror_legs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default="", help="a map file or map-elites run folder (default: the shipped map)")
    ap.add_argument("--check", type=int, default=0, help="replay this many mirrored elites")
    ap.add_argument("--out", default="", help="write the map with its mirror images here")
    ap.add_argument("--images-only", action="store_true",
                    help="with --out: write only the mirror images that enter the map, not the map's own elites")
    ap.add_argument("--quick", action="store_true", help="check 8 elites in 1 s episodes, write nothing (CI)")
    args = ap.parse_args(argv)

    from gaitlab.engine.registry import get_registry
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import load_map
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig

    bmap = load_map(args.map or None)
    n_check = 8 if args.quick else args.check
    duration = 1.0 if args.quick else bmap.duration
    cfg = RunConfig(controller=bmap.controller, controller_config=bmap.controller_config, duration=duration,
                    control_dt=bmap.control_dt, backend=bmap.trial_backend, robot=bmap.robot)
    comps = build_components(cfg, get_registry())
    try:
        cols = mirror_columns(comps.controller.space.names, comps.controller.robot)
        legs = mirror_legs(comps.controller.robot)
        mirrored = bmap.solutions[:, cols]
        if n_check:
            k = min(n_check, bmap.size)
            both = comps.evaluator(np.concatenate([bmap.solutions[:k], mirrored[:k]]), with_rollout=False).scores
            diff = np.abs(both[:k] - both[k:])
            print(json.dumps({"checked": k, "duration_s": duration, "max_abs_score_diff_m": float(diff.max()),
                              "median_abs_score_diff_m": float(np.median(diff))}))
            if not np.all(np.isfinite(both)):
                return 1
            if args.quick and diff.max() > 1e-6:  # 1 s episodes of a symmetric model agree to rounding
                print("the model is no longer left-right symmetric: mirrored gaits score differently", file=sys.stderr)
                return 1
    finally:
        comps.close()
    if args.out and not args.quick:
        from ribs.archives import GridArchive

        archive = GridArchive(solution_dim=bmap.solutions.shape[1], dims=list(bmap.bins),
                              ranges=[tuple(r) for r in bmap.ranges])
        archive.add(bmap.solutions, bmap.objectives, bmap.measures)
        archive.add(mirrored, bmap.objectives, bmap.measures[:, legs])
        d = archive.data()
        order = np.argsort(d["index"])
        keep = order
        if args.images_only:  # the cells whose elite is now an image (the map's own elites are unique per cell)
            own = {(int(i), bytes(np.asarray(x).tobytes())) for i, x in zip(bmap.index, bmap.solutions)}
            keep = np.asarray([k for k in order if (int(d["index"][k]), bytes(np.asarray(d["solution"][k]).tobytes()))
                               not in own], dtype=np.int64)
        out = dict(load_npz(bmap.source))
        out.update(index=np.asarray(d["index"])[keep].astype(np.int64), solution=np.asarray(d["solution"])[keep],
                   objective=np.asarray(d["objective"])[keep], measures=np.asarray(d["measures"])[keep])
        out.pop("pruned", None)
        Path(args.out).write_bytes(dump_npz(out, compress=True))
        what = "mirror images that enter the map" if args.images_only else f"{bmap.size} and their mirror images"
        print(f"{args.out}: {len(keep)} elites ({what})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
