"""Make the shipped map (gaitlab/data/maps/hexapod-sincos-duty.npz) from a map-elites run folder or map file.

    python scripts/ship_map.py RUN_OR_MAP [--min-objective 0.2]

Only the elites that walk at least ``--min-objective`` metres on the intact robot are kept, byte for
byte, in a compressed file, so the package stays a few MB. IT&E picks trials by its prior (the map's
scores) plus a small exploration term, so elites far below the map's top are not played: for each
shipped map of docs/benchmarks.md the pruned file replays the full map's IT&E trials exactly (S1-S4
without servo noise, trial by trial; the 900-generation map was also checked with noise).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitlab.optimizers.maps import default_map_path, prune_map_file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source", help="a map-elites run folder or a map file")
    ap.add_argument("--min-objective", type=float, default=0.2, help="keep elites scoring at least this [m]")
    ap.add_argument("--out", default=None, help="where to write (default: the shipped map's path)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else default_map_path()
    kept, total = prune_map_file(args.source, out, args.min_objective)
    size = out.stat().st_size
    print(f"{out}: {kept} of {total} elites (>= {args.min_objective} m), {size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
