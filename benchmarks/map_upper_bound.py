"""What does a map hold for a damage, and how well does IT&E's prior see it? Every elite played on a damaged robot.

    python benchmarks/map_upper_bound.py --scenarios S1            # the shipped map, every elite, MuJoCo
    python benchmarks/map_upper_bound.py --scenarios S1,S2,S3,S4 --save scores.npz   # keep every score
    python benchmarks/map_upper_bound.py --scores scores.npz       # the statistics again, without playing
    python benchmarks/map_upper_bound.py --quick                   # the best 64 elites, 1 s episodes (CI)
    python benchmarks/map_upper_bound.py --map runs/my-map --scenarios S1,S2   # another map
    python benchmarks/map_upper_bound.py --scores scores.npz --noise 0.02 --seeds 10 --top 200   # under noise

IT&E only ever plays gaits of its map, so the best elite on the damaged robot bounds what it can
recover. The script plays every elite on each scenario (the map's episode: 5 s, its controller, MuJoCo,
no noise, early stop on flips, which changes no score) and prints one JSON line per scenario:

* the bound: the best elite on the damaged robot, as a share of the map's best gait on the intact robot
  (IT&E's "intact performance"), and how many elites reach 90 % of it or 90 % of the intact tripod;
* the prior: how well the intact performance (IT&E's prior mean) ranks the gaits for this damage
  (Spearman's rank correlation), the share of the prior's top 10 and top 50 that reach 90 % of the
  tripod, and the share that flip;
* the GP's assumption: the correlation of the residual (damaged minus intact, what IT&E's GP models)
  between elites at a given descriptor distance, next to IT&E's Matern 5/2 kernel at that distance;
* ``ite_replay``: gaitlab's ``ite`` (the optimizer itself, default settings) run on the table of scores:
  the trials of IT&E without noise, without playing them again (the same trials as ``gaitlab adapt``:
  ``--quick`` checks it, trial for trial, against ``ite`` run on the engine).

* ``noisy_bound`` (``--noise``): the same bound under servo noise, as a benchmark's seeds meet it: the best
  noise-free elites played under each seed's noise realisation (one per seed, the same in every trial of a
  run), the best per seed as a share of the tables' own reference. It is a bound only where no elite beyond
  ``--top`` walks further under the noise: ``--against`` counts the runs of a benchmark that end above their
  seed's bound, which prove it is not.

The numbers in docs/benchmarks.md come from the first two commands and the noisy one. Scores are saved
with numpy's npz (no pickle) with the map's digest; ``--scores`` refuses a file made with another map.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: Descriptor distance bins [descriptor units] for the residual correlation.
DISTANCE_BINS = (0.0, 0.1, 0.2, 0.3, 0.5, 0.8)


def play_elites(scenario: str, bmap, duration: float, rows: np.ndarray | None = None,
                defects: tuple[dict, ...] = ()) -> np.ndarray:
    """(K,) scores [m] of the map's elites ``rows`` (default: all N) on ``scenario`` in ``duration`` [s]
    episodes (the map's controller, on its trial engine ``bmap.trial_backend``), with ``defects`` added to the
    scenario's (default: none, no noise)."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig

    cfg = RunConfig(scenario=scenario, controller=bmap.controller, controller_config=bmap.controller_config,
                    duration=duration, control_dt=bmap.control_dt, backend=bmap.trial_backend, early_stop=True,
                    defects=tuple(defects))
    comps = build_components(cfg, get_registry())
    try:
        return comps.evaluator(bmap.solutions if rows is None else bmap.solutions[rows], with_rollout=False).scores
    finally:
        comps.close()


def noisy_bound(scenario: str, bmap, duration: float, scores: np.ndarray, std: float, seeds: int, top: int,
                own: float, played: np.ndarray | None = None) -> tuple[dict, np.ndarray, np.ndarray]:
    """The bound under servo noise (sampled: see :func:`against`), as a benchmark's runs meet it: the ``top``
    elites of the (N,) noise-free ``scores`` [m] played under each of the ``seeds`` noise realisations a
    benchmark's seeds 0..S-1 play (``noise:std=STD,seed=s``: one fixed realisation per seed, the same in every
    trial of a run). ``own`` [m]: the tables' own reference (the map's best gait, intact, no noise).
    ``played``: their (S, K) scores saved by an earlier call (``--scores``), not played again.

    Returns the JSON part (per seed: the best of the top elites [m] and its share of ``own``, the median of
    those, how the noise-free best elite fares under each realisation, the share of plays that flip; the
    noise-free score of the last elite played, below which none is), the (K,) rows played and their (S, K)
    scores [m]."""
    rows = np.argsort(-scores)[:top]
    noisy = played if played is not None else np.stack(
        [play_elites(scenario, bmap, duration, rows, ({"name": "noise", "std": std, "seed": s},)) for s in range(seeds)])
    best = noisy.max(axis=1)
    part = {"std": std, "seeds": seeds, "top": int(len(rows)), "own_reference_m": round(own, 4),
            "top_cutoff_m": round(float(scores[rows[-1]]), 4),
            "best_m": [round(float(b), 4) for b in best],
            "best_share_of_own": [round(float(b / own), 3) for b in best],
            "median_best_share_of_own": round(float(np.median(best) / own), 3),
            "noise_free_best_m": [round(float(v), 4) for v in noisy[:, 0]],
            "flipped_share": round(float(np.mean(noisy <= -10.0)), 3)}
    return part, rows, noisy


def rank_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation of (N,) ``a`` and ``b``."""
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def residual_correlation(measures: np.ndarray, residual: np.ndarray, length_scale: float,
                         bins=DISTANCE_BINS, chunk: int = 500) -> list[dict]:
    """Pearson correlation of ``residual`` (N,) over every ordered pair of distinct elites whose (N, D)
    descriptors lie a distance in each bin apart (a correlogram), next to the Matern 5/2 correlation of
    IT&E's kernel at the bin's middle. Sums are accumulated ``chunk`` rows at a time (memory O(chunk N))."""
    from gaitlab.optimizers.gp import matern52

    n, r = len(residual), np.asarray(residual, dtype=float)
    sums = np.zeros((len(bins) - 1, 6))  # count, sum x, sum y, sum xy, sum xx, sum yy
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        dist = np.linalg.norm(measures[a:b, None, :] - measures[None, :, :], axis=-1)  # (b - a, N)
        dist[np.arange(b - a), np.arange(a, b)] = np.inf  # not a pair with itself
        x, y = r[a:b, None], r[None, :]
        for k, (lo, hi) in enumerate(zip(bins[:-1], bins[1:])):
            m = (dist >= lo) & (dist < hi)
            sums[k] += [m.sum(), (m * x).sum(), (m * y).sum(), (m * x * y).sum(), (m * x * x).sum(), (m * y * y).sum()]
    out = []
    for k, (lo, hi) in enumerate(zip(bins[:-1], bins[1:])):
        c, sx, sy, sxy, sxx, syy = sums[k]
        denom = np.sqrt(max(c * sxx - sx * sx, 0.0) * max(c * syy - sy * sy, 0.0))
        corr = float((c * sxy - sx * sy) / denom) if c > 2 and denom > 0 else float("nan")
        kernel = float(matern52(np.zeros((1, 1)), np.array([[0.5 * (lo + hi)]]), length_scale, 1.0)[0, 0])
        out.append({"distance": [lo, hi], "pairs": int(c) // 2, "residual_corr": round(corr, 3),
                    "kernel_corr": round(kernel, 3)})
    return out


def ite_replay(bmap, map_path: str, scores: np.ndarray, duration: float, target: float, budget: int = 20,
               **settings) -> dict:
    """gaitlab's ``ite`` on a table of (N,) scores [m in ``duration`` s] of the map's elites on the damaged
    robot instead of episodes: the trials IT&E plays without noise. ``target`` [m]: the first trial whose
    best reaches it is reported.

    Returns ``trials`` (until IT&E stops or ``budget``), ``best`` [m], ``rows`` (the elites played, in the
    map's order), ``first_at_target`` (trial number, or None)."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.ite import IntelligentTrialAndError

    registry = get_registry()
    controller = registry.get("controller", bmap.controller)(build_robot(bmap.robot), bmap.controller_config)
    opt = IntelligentTrialAndError(controller.space, {"map": map_path, **settings}, rng=np.random.default_rng(0))
    rows, best, first = [], -np.inf, None
    for trial in range(1, budget + 1):
        params = opt.ask()
        opt.episode_duration(duration)  # as a run tells it before each trial is scored
        row = int(np.argmin(np.abs(bmap.solutions - params[0]).max(axis=1)))
        rows.append(row)
        best = max(best, float(scores[row]))
        if first is None and best >= target:
            first = trial
        opt.tell(params, scores[row:row + 1], info={"duration": duration})
        if opt.stop():
            break
    return {"trials": len(rows), "best": round(best, 4), "rows": rows, "first_at_target": first}


def played_cells(bmap, scenario: str, duration: float, trials: int, out: Path) -> list[int]:
    """The map cells ``ite`` (default settings) plays on ``scenario`` when it runs for real (a run folder in
    ``out``, ``duration`` [s] trials): what :func:`ite_replay` must reproduce."""
    from gaitlab.runs.lifecycle import start_run
    from gaitlab.studies.adapt import map_run_config

    start_run(map_run_config(bmap, scenario, trials, duration=duration), out=out)
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return [int(r["cell"]) for r in rows]


def statistics(scenario: str, bmap, map_path: str, scores: np.ndarray, duration: float, tripod: float) -> dict:
    """The JSON row of one scenario (module docstring) from the (N,) scores [m in ``duration`` s] of the
    map's elites and the intact tripod's ``tripod`` [m, same episode]."""
    from gaitlab.optimizers.ite import IteConfig

    intact = bmap.objectives
    best_intact = float(np.max(intact))
    order = np.argsort(-scores)
    row = {"scenario": scenario, "map": bmap.source, "elites": int(len(scores)), "episode_s": duration,
           "map_best_intact_m": best_intact, "best_damaged_m": float(scores[order[0]]),
           "share_of_map_best": float(scores[order[0]] / best_intact), "best_elite_intact_m": float(intact[order[0]]),
           "elites_at_90pct": int(np.sum(scores >= 0.9 * best_intact)), "median_damaged_m": float(np.median(scores))}
    walked = np.maximum(scores, 0.0)  # a flip (-10 by the fitness) walked nowhere, as IT&E's floor has it
    prior = np.argsort(-intact)
    good = scores >= 0.9 * tripod
    row.update({"spearman_prior": round(rank_correlation(intact, walked), 3),
                "flipped_share": round(float(np.mean(scores <= -10.0)), 3), "intact_tripod_m": round(tripod, 4),
                "elites_at_90pct_tripod": int(good.sum())})
    for k in (10, 50):
        row[f"top{k}_prior_at_90pct_tripod"] = round(float(good[prior[:k]].mean()), 3)
    speed = walked / duration - intact / bmap.duration  # [m/s], the GP's units
    row["residual_corr"] = residual_correlation(bmap.measures, speed, IteConfig.length_scale)
    replay = ite_replay(bmap, map_path, scores, duration, 0.9 * tripod)
    rank = np.empty(len(prior), dtype=int)
    rank[prior] = np.arange(len(prior))
    row["ite_replay"] = {"trials": replay["trials"], "best": replay["best"],
                         "first_at_90pct_tripod": replay["first_at_target"],
                         "cells": [int(bmap.index[r]) for r in replay["rows"]],
                         "prior_ranks": [int(rank[r]) for r in replay["rows"]]}
    return row


def bench_references(scenario: str, bmap, duration: float) -> dict[str, float]:
    """The bench's references [m] in ``duration`` [s] episodes on the map's trial engine, no noise
    (:func:`gaitlab.studies.adapt.references`): ``intact_tripod`` (the tripod preset, intact) and
    ``intact_map_best`` (the map's best gait, intact: the tables' own reference), among others."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.studies.adapt import references

    return references(scenario, duration, bmap, bmap.trial_backend, get_registry(), {})


def against(summary: dict, scenario: str, bound: np.ndarray, own: float, noise: float) -> dict:
    """A benchmark's runs on ``scenario`` (its ``summary.json``, made with servo noise ``noise`` [rad]) against
    the (S,) per-seed bound [m] of :func:`noisy_bound`: the median over its seeds of the run's best as a share
    of its seed's bound and of the own reference ``own`` [m], and how many runs end above their seed's bound
    (each proves the sampled bound is not one)."""
    if float(summary.get("noise", 0.0)) != noise:
        raise SystemExit(f"map_upper_bound.py: error: a benchmark made with noise {summary.get('noise')} "
                         f"measured against a bound under noise {noise}")
    (row,) = [r for r in summary["rows"] if r["scenario"] == scenario] or [None]
    if row is None:
        raise SystemExit(f"map_upper_bound.py: error: the benchmark has no runs on {scenario!r}")
    final = {int(s["seed"]): float(s["final"]) for s in row["per_seed"] if int(s["seed"]) < len(bound)}
    if not final:
        raise SystemExit(f"map_upper_bound.py: error: none of the benchmark's seeds is below --seeds {len(bound)}")
    of_bound = [round(v / bound[k], 3) for k, v in sorted(final.items())]
    return {"optimizer": row["optimizer"], "runs": len(final), "median_share_of_bound": round(float(np.median(of_bound)), 3),
            "runs_above_bound": int(sum(v > bound[k] for k, v in final.items())),
            "median_share_of_own": round(float(np.median(list(final.values())) / own), 3),
            "shares_of_bound": of_bound, "shares_of_own": [round(v / own, 3) for _, v in sorted(final.items())]}


def group_table(rows: list[dict]) -> str:
    """Markdown: per group S1-S4 of the leg losses among ``rows`` (JSON lines with ``noisy_bound``), the median
    over losses of the noise-free bound, the median over runs (loss x seed) of each seed's bound under noise,
    and per benchmark of ``--against`` the median run's share of the own reference and of its seed's bound, and
    the runs above their seed's bound."""
    from gaitlab.engine.robots import build_robot
    from gaitlab.studies.adapt import GROUPS, loss_group

    robot = build_robot("hexapod")
    benches = list(dict.fromkeys(k for r in rows for k in r["noisy_bound"].get("against", {})))
    head = "| group | losses | best elite, no noise | best elite under the run's noise |" + "".join(
        f" `{b}`: share of own / of the run's bound (runs above it) |" for b in benches)
    lines = [head, "|---|---|---|---|" + "---|" * len(benches)]
    for g in GROUPS:
        mine = [r for r in rows if loss_group(r["scenario"], robot) == g]
        if not mine:
            continue
        own = mine[0]["noisy_bound"]["own_reference_m"]
        cells = [g, str(len(mine)), f"{100 * np.median([r['best_damaged_m'] / own for r in mine]):.0f} %",
                 f"{100 * np.median([v for r in mine for v in r['noisy_bound']['best_share_of_own']]):.0f} %"]
        for b in benches:
            got = [r["noisy_bound"]["against"][b] for r in mine if b in r["noisy_bound"].get("against", {})]
            cells.append(f"{100 * np.median([v for a in got for v in a['shares_of_own']]):.0f} % / "
                         f"{100 * np.median([v for a in got for v in a['shares_of_bound']]):.0f} % "
                         f"({sum(a['runs_above_bound'] for a in got)} runs above)" if got else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import load_map, prune_map_file
    from gaitlab.runs.store import versions

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", default="", help="comma-separated (default: S1, or those of --scores)")
    ap.add_argument("--quick", action="store_true", help="the map's best 64 elites, 1 s episodes")
    ap.add_argument("--map", default="", help="a map file, map-elites run folder or shipped map's name (default: the shipped map)")
    ap.add_argument("--save", default="", help="write every elite's score per scenario to this .npz")
    ap.add_argument("--scores", default="", help="read the scores from this .npz (made by --save) instead of playing")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="also the bound under servo noise of this std [rad] (benchmarks' --noise), per seed")
    ap.add_argument("--seeds", type=int, default=10, help="with --noise: the noise realisations (seeds 0..S-1)")
    ap.add_argument("--top", type=int, default=200, help="with --noise: the best noise-free elites played under noise")
    ap.add_argument("--against", action="append", default=[], metavar="SUMMARY.json",
                    help="with --noise: a benchmark's summary (docs/bench/*.json) measured against each seed's bound")
    ap.add_argument("--groups", action="store_true",
                    help="with --noise: end with a markdown table by group S1-S4 of the leg losses")
    args = ap.parse_args(argv)
    if args.noise and not (0 < args.noise <= 1 and args.seeds >= 1 and args.top >= 1):
        raise SystemExit("map_upper_bound.py: error: --noise in (0, 1] rad, --seeds and --top at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        map_path = args.map
        if args.quick:  # a small map of the best 64 elites, so that every statistic (and the replay) runs
            full = load_map(args.map or None)
            map_path = str(Path(tmp) / "top64.npz")
            prune_map_file(full.source, map_path, float(np.sort(full.objectives)[-min(64, full.size)]))
        bmap = load_map(map_path or None)
        saved = load_npz(args.scores) if args.scores else {}
        if saved and saved.get("map_digest") != bmap.digest():
            raise SystemExit(f"{args.scores}: scores of another map (digest {saved.get('map_digest')!r})")
        duration = float(saved["duration"]) if saved else (1.0 if args.quick else bmap.duration)
        scenarios = [s for s in (args.scenarios or ",".join(saved.get("scenarios", [])) or "S1").split(",") if s]
        out, done = {}, []
        for scen in scenarios:
            t0 = time.perf_counter()
            if saved:
                if f"scores.{scen}" not in saved:
                    raise SystemExit(f"{args.scores} has no scores for {scen!r}; it has {saved.get('scenarios')}")
                scores = np.asarray(saved[f"scores.{scen}"], dtype=float)
            else:
                scores = play_elites(scen, bmap, duration)
            refs = bench_references(scen, bmap, duration)
            row = statistics(scen, bmap, map_path, scores, duration, refs["intact_tripod"])
            row["wall_s"] = round(time.perf_counter() - t0, 1)
            if args.noise:
                own = refs["intact_map_best"]
                top = min(args.top, bmap.size)
                played = saved.get(f"noisy.{scen}") if float(saved.get("noise", 0.0)) == args.noise else None
                played = played if played is not None and np.shape(played) == (args.seeds, top) else None
                row["noisy_bound"], rows, noisy = noisy_bound(scen, bmap, duration, scores, args.noise, args.seeds,
                                                              top, own, played)
                out[f"noisy.{scen}"], out[f"noisy_rows.{scen}"] = noisy, rows
                row["wall_s"] = round(time.perf_counter() - t0, 1)
                for bench in args.against:
                    row["noisy_bound"].setdefault("against", {})[Path(bench).stem] = against(
                        json.loads(Path(bench).read_text()), scen, noisy.max(axis=1), own, args.noise)
            row["backend"], row["versions"] = bmap.trial_backend, versions()
            if args.quick:  # the replay must play what ite plays on the engine, trial for trial
                cells = played_cells(bmap, scen, duration, 20, Path(tmp) / f"ite-{scen}")
                row["replay_matches_ite"] = cells == row["ite_replay"]["cells"]
            print(json.dumps(row), flush=True)
            done.append(row)
            out[f"scores.{scen}"] = scores
            if not np.isfinite(row["best_damaged_m"]) or not row.get("replay_matches_ite", True):
                return 1
        if args.groups and args.noise:
            print(group_table(done), flush=True)
        if args.save:
            Path(args.save).write_bytes(dump_npz({**out, "scenarios": scenarios, "map_digest": bmap.digest(),
                                                  "map": bmap.source, "duration": duration,
                                                  "noise": args.noise}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
