"""What can the map's controller walk on a damaged robot? A search on the damage itself, from the map's best gaits there.

    python benchmarks/map_upper_bound.py --scenarios leg-loss:MR+ML --save s2.npz     # every elite on the damage
    python benchmarks/damage_oracle.py --scores s2.npz --out oracle                    # then search from the best
    python benchmarks/damage_oracle.py --quick                                         # CI: 4 elites, 2 generations, 1 s

:mod:`map_upper_bound` bounds what IT&E can recover with a map: the best of its elites on the damaged robot.
This script asks how far that bound is from what the map's controller can do at all. For each scenario it
keeps the ``--top`` elites that walk furthest on the damaged robot (their noise-free scores from
``map_upper_bound.py --save``), and runs gaitlab's ``map-ga`` from them on the damaged robot itself: a
(mu + lambda) GA with Gaussian mutation (``rescore=false``, ``tmax_jitter=false``), noise-free, on the map's
trial engine and episode. Its best gait is then played where the default map's scores are made, MuJoCo at 1,
2 and 5 ms and PyBullet (its worst counts, as the honest maps count it), and under each benchmark seed's servo
noise (``--noise``, seeds 0..S-1).

**An oracle, not a recovery**: the search runs on the very damage it is measured on, with hundreds of
episodes; it says what a map could hold for the damage, never what a damaged robot recovers in a few trials.
One JSON line per scenario, with the shares of the tables' own reference (the map's best gait, intact, no
noise). Each search is an ordinary run folder under ``--out`` (``gaitlab resume`` continues one; a finished
one is read back, not run again).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

#: Where the honest maps score a gait: MuJoCo at its reference (2 ms), fine (1 ms) and draft (5 ms) steps,
#: and PyBullet.
HONEST_ENTRIES = (("mujoco", "reference"), ("mujoco", "fine"), ("mujoco", "draft"), ("pybullet", "reference"))


def oracle_config(bmap, scenario: str, seed_map: str, top: int, pop: int, generations: int, duration: float,
                  seed: int = 0):
    """The RunConfig of the search on ``scenario``: ``map-ga`` from the ``top`` elites of ``seed_map`` (all
    screened), ``pop`` parents, ``generations`` generations of ``duration`` [s] episodes, noise-free."""
    from gaitlab.runs.config import RunConfig

    opts = {"map": seed_map, "screen": top, "pop_size": pop, "rescore": False, "tmax_jitter": False}
    return RunConfig(optimizer="map-ga", optimizer_config=opts, controller=bmap.controller,
                     controller_config=dict(bmap.controller_config), robot=bmap.robot, scenario=scenario,
                     duration=duration, control_dt=bmap.control_dt, backend=bmap.trial_backend,
                     generations=generations, seed=seed, early_stop=True)


def search(cfg, folder: Path) -> tuple[np.ndarray, float, int]:
    """Run ``cfg`` in ``folder`` (continued if it stopped, read back if it finished) -> (P,) best gait, its
    score [m] and the evaluations played."""
    from gaitlab.formats.gait import load_gait
    from gaitlab.runs.lifecycle import resume_run, start_run

    if (folder / "config.json").is_file():
        result = resume_run(folder, generations=cfg.generations)
    else:
        result = start_run(cfg, out=folder)
    gait = load_gait(folder / "best_gait.json")
    return np.asarray(gait.params, dtype=float), float(result.best_score), int(result.evaluations)


def play(bmap, scenario: str, params: np.ndarray, duration: float, backend: str, fidelity: str,
         defects: tuple[dict, ...] = ()) -> float:
    """The score [m] of the gait ``params`` on ``scenario`` (plus ``defects``) on ``backend`` at ``fidelity``."""
    from gaitlab.runs.config import RunConfig
    from gaitlab.studies.adapt import score_params

    cfg = RunConfig(backend=backend, fidelity=fidelity, robot=bmap.robot, scenario=scenario, defects=tuple(defects),
                    controller=bmap.controller, controller_config=dict(bmap.controller_config), duration=duration,
                    control_dt=bmap.control_dt)
    return float(score_params(cfg, params)[0])


def oracle_row(bmap, scenario: str, scores: np.ndarray, top: int, pop: int, generations: int, duration: float,
               noise: float, seeds: int, out: Path) -> dict:
    """The JSON line of one scenario (module docstring), from the map's (N,) noise-free ``scores`` [m] on it."""
    from map_upper_bound import bench_references

    from gaitlab.optimizers.maps import subset_map_file

    rows = np.argsort(-scores)[:top]
    out.mkdir(parents=True, exist_ok=True)
    seed_map = out / f"seed-{scenario.replace(':', '_')}.npz"
    subset_map_file(bmap.source, seed_map, rows)
    cfg = oracle_config(bmap, scenario, str(seed_map), len(rows), pop, generations, duration)
    params, best, evaluations = search(cfg, out / scenario.replace(":", "_"))
    own = bench_references(scenario, bmap, duration)["intact_map_best"]
    honest = {f"{b}@{f}": round(play(bmap, scenario, params, duration, b, f), 4) for b, f in HONEST_ENTRIES}
    noisy = [play(bmap, scenario, params, duration, bmap.trial_backend, "reference",
                  ({"name": "noise", "std": noise, "seed": s},)) for s in range(seeds)] if noise > 0 else []
    worst = min(honest.values())
    row = {"scenario": scenario, "map": bmap.source, "episode_s": duration, "own_reference_m": round(own, 4),
           "seed_elites": int(len(rows)), "seed_best_m": round(float(scores[rows[0]]), 4),
           "seed_best_share_of_own": round(float(scores[rows[0]] / own), 3), "evaluations": evaluations,
           "best_m": round(best, 4), "best_share_of_own": round(best / own, 3), "honest_m": honest,
           "honest_worst_share_of_own": round(worst / own, 3),
           "intact_m": round(play(bmap, "intact", params, duration, bmap.trial_backend, "reference"), 4)}
    if noisy:
        row["noise"] = {"std": noise, "seeds": seeds, "median_share_of_own": round(float(np.median(noisy)) / own, 3),
                        "scores_m": [round(v, 4) for v in noisy]}
    return row


def main(argv=None) -> int:
    from gaitlab.formats.artifacts import load_npz
    from gaitlab.optimizers.maps import load_map, prune_map_file
    from gaitlab.runs.store import versions

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scores", default="", help="map_upper_bound.py --save file: every elite's score per scenario")
    ap.add_argument("--scenarios", default="", help="comma-separated (default: those of --scores)")
    ap.add_argument("--map", default="", help="the map of --scores (default: the shipped default map)")
    ap.add_argument("--top", type=int, default=16, help="the elites the search starts from (all screened)")
    ap.add_argument("--pop", type=int, default=8, help="parents of the GA")
    ap.add_argument("--generations", type=int, default=150, help="GA generations (pop children each)")
    ap.add_argument("--noise", type=float, default=0.02, help="servo noise [rad] of the robustness check (0: none)")
    ap.add_argument("--seeds", type=int, default=10, help="noise realisations of the robustness check")
    ap.add_argument("--out", default="oracle", help="folder of the searches' run folders")
    ap.add_argument("--quick", action="store_true", help="the best 4 elites of S1, 2 generations of 1 s episodes")
    args = ap.parse_args(argv)
    if args.top < args.pop or args.top % args.pop or args.generations < 1:
        raise SystemExit("damage_oracle.py: error: --top must be a multiple of --pop, --generations at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        if args.quick:
            full = load_map(args.map or None)
            small = str(Path(tmp) / "top8.npz")
            prune_map_file(full.source, small, float(np.sort(full.objectives)[-min(8, full.size)]))
            bmap, duration, out = load_map(small), 1.0, Path(tmp) / "oracle"
            from map_upper_bound import play_elites

            saved = {"scenarios": ["S1"], "scores.S1": play_elites("S1", bmap, duration)}
            args.top, args.pop, args.generations, args.seeds = 4, 4, 2, 2
        else:
            if not args.scores:
                raise SystemExit("damage_oracle.py: error: give --scores (map_upper_bound.py --save) or --quick")
            bmap = load_map(args.map or None)
            saved = load_npz(args.scores)
            if saved.get("map_digest") != bmap.digest():
                raise SystemExit(f"{args.scores}: scores of another map (digest {saved.get('map_digest')!r})")
            duration, out = float(saved["duration"]), Path(args.out)
        for scen in [s for s in (args.scenarios or ",".join(saved["scenarios"])).split(",") if s]:
            if f"scores.{scen}" not in saved:
                raise SystemExit(f"damage_oracle.py: error: no scores for {scen!r}; there are {list(saved['scenarios'])}")
            row = oracle_row(bmap, scen, np.asarray(saved[f"scores.{scen}"], dtype=float), args.top, args.pop,
                             args.generations, duration, args.noise, args.seeds, out)
            row["versions"] = versions()
            print(json.dumps(row), flush=True)
            if not np.isfinite(row["best_m"]) or row["best_m"] < row["seed_best_m"] - 1e-9:
                return 1  # the search keeps its seeds: it cannot end below the best of them
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
