"""How far do a prior set's specialists walk on the damages a benchmark tests? Each one played on each test damage.

    python benchmarks/specialists.py --priors hexapod-sincos-grown-specialists        # the 21 losses, no noise
    python benchmarks/specialists.py --priors hexapod-sincos-grown-specialists --noise 0.02 --seeds 10
    python benchmarks/specialists.py --quick                                           # CI: a tiny set, 1 loss

A prior set's specialists (``gaitlab priors evolve``) were evolved on its training damages (legs shortened,
never lost, for the shipped sets). This script plays every specialist on every test damage (default: the 21
one- and two-leg losses) on the map's trial engine and episode, noise-free or under each benchmark seed's servo
noise (``--noise``, seeds 0..S-1, the median over them), and prints one JSON line per test damage: each
specialist's distance [m], the best of them, and the specialist trained on the same legs (shortened) where the
set has one, as shares of the tables' own reference (the map's best gait, intact, no noise). ``--markdown``
prints the table of docs/benchmarks.md, by group.

It measures what the specialists bring to IT&E's candidates, not a recovery: IT&E has to find them in its trials.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def play_gaits(bmap, scenario: str, gaits: np.ndarray, duration: float, defects: tuple[dict, ...] = ()) -> np.ndarray:
    """(E,) scores [m] of the (E, P) ``gaits`` on ``scenario`` (plus ``defects``) on the map's trial engine, in
    ``duration`` [s] episodes."""
    from gaitlab.runs.config import RunConfig
    from gaitlab.studies.adapt import score_params

    cfg = RunConfig(backend=bmap.trial_backend, robot=bmap.robot, scenario=scenario, defects=tuple(defects),
                    controller=bmap.controller, controller_config=dict(bmap.controller_config), duration=duration,
                    control_dt=bmap.control_dt)
    return np.asarray(score_params(cfg, gaits), dtype=float)


def same_legs(label: str, scenario: str) -> bool:
    """Whether a training damage ``shortened:<legs>`` names exactly the legs a loss ``leg-loss:<legs>`` loses."""
    kind, _, legs = label.partition(":")
    other, _, lost = scenario.partition(":")
    return kind == "shortened" and other == "leg-loss" and set(legs.split("+")) == set(lost.split("+"))


def specialist_row(bmap, priors, scenario: str, duration: float, own: float, noise: float, seeds: int) -> dict:
    """The JSON line of one test damage (module docstring)."""
    labels = specialist_names(priors)
    if noise > 0:
        played = np.array([play_gaits(bmap, scenario, priors.gaits, duration, ({"name": "noise", "std": noise,
                                                                                  "seed": s},)) for s in range(seeds)])
        scores = np.median(played, axis=0)
    else:
        scores = play_gaits(bmap, scenario, priors.gaits, duration)
    best = int(np.argmax(scores))
    row = {"scenario": scenario, "group": None, "episode_s": duration, "own_reference_m": round(own, 4),
           "noise": {"std": noise, "seeds": seeds} if noise > 0 else None,
           "specialists_m": {lab: round(float(v), 4) for lab, v in zip(labels, scores)},
           "best": labels[best], "best_m": round(float(scores[best]), 4),
           "best_share_of_own": round(float(scores[best]) / own, 3)}
    same = [e for e, k in enumerate(priors.gait_damages) if same_legs(priors.labels[int(k)], scenario)]
    if same:
        e = max(same, key=lambda i: scores[i])
        row["same_legs"] = labels[e]
        row["same_legs_share_of_own"] = round(float(scores[e]) / own, 3)
    return row


def specialist_names(priors) -> list[str]:
    """(E,) a name per specialist: the damage it is a specialist of, ``(image)`` added for a mirror image (the
    second gait of a damage and a source, or one whose search ran on another damage)."""
    seen, out = set(), []
    for k, src in zip(priors.gait_damages, priors.gait_sources):
        image = k != src or (int(k), int(src)) in seen
        seen.add((int(k), int(src)))
        out.append(priors.labels[int(k)] + (" (image)" if image else ""))
    return out


def markdown(rows: list[dict]) -> str:
    """The table by group: per test damage the best specialist and the one trained on the same legs."""
    out = ["| group | test damage | best specialist (trained on) | its share of own reference | "
           "the best trained on the same legs shortened: share |", "|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["group"] or "", r["scenario"])):
        same = f"{100 * r['same_legs_share_of_own']:.0f} %" if "same_legs" in r else "-"
        out.append(f"| {r['group'] or '-'} | {r['scenario']} | {r['best']} | {100 * r['best_share_of_own']:.0f} % | "
                   f"{same} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    from map_upper_bound import bench_references

    from gaitlab.engine.robots import build_robot
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.maps import load_map
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.runs.store import versions
    from gaitlab.studies.adapt import loss_group

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--priors", default="hexapod-sincos-grown-specialists", help="a prior set with specialists")
    ap.add_argument("--map", default="", help="the map the prior set was made for (default: the shipped default)")
    ap.add_argument("--scenarios", default="all-leg-loss", help="test damages: scenarios or families, comma-separated")
    ap.add_argument("--noise", type=float, default=0.0, help="servo noise [rad] (0: none)")
    ap.add_argument("--seeds", type=int, default=10, help="noise realisations, seeds 0..S-1")
    ap.add_argument("--markdown", action="store_true", help="print the table by group after the JSON lines")
    ap.add_argument("--quick", action="store_true", help="a set of 1 specialist (4 elites, 1 generation), 1 loss")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        if args.quick:
            from gaitlab.studies.priors import build_priors, training_damages
            from gaitlab.studies.specialists import evolve_specialists

            bmap = load_map("hexapod-sincos-duty")
            small = build_priors(bmap, training_damages(["shortened:FR"]), top=4)
            priors = evolve_specialists(bmap, small, Path(tmp) / "work", generations=1, top=4, pop=4)
            args.scenarios, args.seeds = "leg-loss:FR", min(args.seeds, 2)
        else:
            bmap, priors = load_map(args.map or None), load_priors(args.priors)
            if priors.map_digest != bmap.digest():
                raise SystemExit(f"specialists.py: error: {args.priors!r} was made for another map than {bmap.source!r}")
        if not priors.n_gaits:
            raise SystemExit(f"specialists.py: error: {args.priors!r} holds no specialists (gaitlab priors evolve)")
        robot = build_robot(bmap.robot)
        rows = []
        for scen in [s.name for item in args.scenarios.split(",") if item for s in expand(item)]:
            own = bench_references(scen, bmap, bmap.duration)["intact_map_best"]
            row = specialist_row(bmap, priors, scen, bmap.duration, own, args.noise, args.seeds)
            row["group"], row["versions"] = loss_group(scen, robot), versions()
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.markdown:
        sys.stdout.write(markdown(rows))
    return 0 if rows and all(np.isfinite(r["best_m"]) for r in rows) else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
