"""One map file holding every elite of several maps of the same episode and grid (a union of repertoires).

    python scripts/merge_maps.py hexapod-sincos-duty hexapod-sincos-safe --out union.npz
    python scripts/merge_maps.py honest images-build --best-per-cell --out symmetric.npz

Each source is a map file, a map-elites run folder or a shipped map's name; they must share controller
and options, robot, episode, engine, fitness and grid (see :func:`gaitlab.optimizers.maps.merge_map_files`).
``ite:map=union.npz`` then runs IT&E over all of their elites (docs/benchmarks.md, "A third map").
``--best-per-cell`` keeps each cell's best elite only, as one map-elites archive would.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitlab.optimizers.maps import merge_map_files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sources", nargs="+", help="two or more maps")
    ap.add_argument("--out", required=True, help="the merged map file to write")
    ap.add_argument("--best-per-cell", action="store_true", help="keep each cell's best elite only")
    args = ap.parse_args(argv)
    n = merge_map_files(args.sources, args.out, best_per_cell=args.best_per_cell)
    print(f"{args.out}: {n} elites from {len(args.sources)} maps, {Path(args.out).stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
