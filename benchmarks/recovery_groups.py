"""The 21 leg losses by Cully et al.'s groups (S1-S4), several benchmark summaries side by side.

    python benchmarks/recovery_groups.py docs/bench/leg-losses.json docs/bench/leg-losses-honest.json ...
    python benchmarks/recovery_groups.py --quick      # the published MuJoCo summaries (CI)

Each argument is a ``summary.json`` of ``gaitlab bench adapt`` over ``all-leg-loss`` (a ``LABEL=PATH`` names
its rows); the table gives, per summary and group, the median trials (IT&E: to its stop), the median share
of the map's best intact gait and of the intact tripod, the runs ending at or above 90 % of the tripod and
the runs that hit the trial cap, with the published numbers below.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUICK = ["default map (grown), MuJoCo trials=docs/bench/leg-losses-grown.json",
         "symmetric map, MuJoCo trials=docs/bench/leg-losses-symmetric.json",
         "MuJoCo map, MuJoCo trials=docs/bench/leg-losses.json",
         "MuJoCo map, other length scales, MuJoCo trials=docs/bench/leg-losses-ls-sweep.json",
         "MuJoCo map, Cully et al.'s length scale, MuJoCo trials=docs/bench/leg-losses-ls04.json",
         "honest map, MuJoCo trials=docs/bench/leg-losses-honest.json",
         "default map (grown) + priors trained on shortened legs, MuJoCo trials=docs/bench/leg-losses-priors-grown.json",
         "default map (grown) + priors trained on shortened legs, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-priors-mean-grown.json",
         "default map (grown) + priors trained on shortened legs, first trial from the mean, stop by the chosen "
         "repertoire, MuJoCo trials=docs/bench/leg-losses-priors-stop-grown.json",
         "default map (grown) + priors trained on shortened legs, first trial from the mean, alpha 0.5, MuJoCo "
         "trials=docs/bench/leg-losses-priors-mean-grown-a05.json",
         "default map (grown) + mirrored priors (shortened legs, mirror-closed), MuJoCo trials="
         "docs/bench/leg-losses-mirrored-grown.json",
         "default map (grown) + mirrored priors, alpha 0.8 (picked on the training damages), MuJoCo trials="
         "docs/bench/leg-losses-mirrored-grown-a08.json",
         "default map (grown) + mirrored priors, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-mirrored-mean-grown.json",
         "default map (grown) + mirrored priors, first trial from the mean, alpha 0.7 (picked on the training "
         "damages), MuJoCo trials=docs/bench/leg-losses-mirrored-mean-grown-a07.json",
         "default map (grown) + specialists (the mirrored priors and 32 gaits evolved on their shortened legs), "
         "MuJoCo trials=docs/bench/leg-losses-specialists-grown.json",
         "default map (grown) + specialists, alpha 0.7 (picked on the training damages), MuJoCo trials="
         "docs/bench/leg-losses-specialists-grown-a07.json",
         "default map (grown) + specialists, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-specialists-mean-grown.json",
         "default map (grown) + specialists, each trial a new gait, MuJoCo trials="
         "docs/bench/leg-losses-specialists-noretry-grown.json",
         "default map (grown) + specialists, each trial a new gait, alpha 0.8 (picked on the training damages), "
         "MuJoCo trials=docs/bench/leg-losses-specialists-noretry-grown-a08.json",
         "default map (grown) + specialists scored on both engines, each trial a new gait, MuJoCo trials="
         "docs/bench/leg-losses-specialists-both-noretry-grown.json",
         "default map (grown) + specialists, each trial a new gait, repertoires weighted by their posterior, MuJoCo "
         "trials=docs/bench/leg-losses-specialists-mixture-grown.json",
         "default map (grown) + specialists, each trial a new gait, repertoires weighted by their posterior, kernel "
         "variance 0.01, MuJoCo trials=docs/bench/leg-losses-specialists-mixture-v001-grown.json",
         "default map (grown) + specialists, each trial a new gait, repertoires weighted by their posterior, kernel "
         "variance 0.001, MuJoCo trials=docs/bench/leg-losses-specialists-mixture-v0001-grown.json",
         "default map (grown) + specialists, each trial a new gait, judged by the trials' duty factors too (sd 0.1), "
         "alpha 0.8, MuJoCo trials=docs/bench/leg-losses-specialists-desc01-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, judged by the trials' duty factors too (sd 0.2), "
         "alpha 0.8 (picked on the training damages), MuJoCo trials=docs/bench/leg-losses-specialists-desc-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, duty factors (sd 0.2), kernel variance 0.01, alpha "
         "0.8 (picked on the training damages), MuJoCo trials=docs/bench/leg-losses-specialists-desc-v001-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, duty factors (sd 0.2), kernel variance 0.001, alpha "
         "0.8 (picked on the training damages), MuJoCo trials=docs/bench/leg-losses-specialists-desc-v0001-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, duty factors (sd 0.2), repertoires weighted by "
         "their posterior, alpha 0.8, MuJoCo trials=docs/bench/leg-losses-specialists-desc-mixture-grown-a08.json",
         "default map (grown) + lifted-leg specialists (legs held off the floor), each trial a new gait, alpha 0.8, MuJoCo "
         "trials=docs/bench/leg-losses-lifted-noretry-grown-a08.json",
         "default map (grown) + lifted-leg specialists, each trial a new gait, duty factors (sd 0.2), kernel variance 0.01, "
         "alpha 0.8, MuJoCo trials=docs/bench/leg-losses-lifted-desc-v001-grown-a08.json",
         "default map (grown) + shortened- and lifted-leg specialists merged, each trial a new gait, duty factors (sd 0.2), "
         "kernel variance 0.01, alpha 0.8 (picked on the training damages), MuJoCo "
         "trials=docs/bench/leg-losses-union-desc-v001-grown-a08.json",
         "default map (grown) + merged specialists, each scored over 5 servo offsets, each trial a new gait, duty factors "
         "(sd 0.2), kernel variance 0.01, alpha 0.8 (picked on the training damages), MuJoCo "
         "trials=docs/bench/leg-losses-union-robust-desc-v001-grown-a08.json",
         "default map (grown) + merged specialists over servo offsets, each trial a new gait, duty factors (sd 0.2), "
         "kernel variance 0.01, repertoires weighted by their posterior, alpha 0.8, MuJoCo "
         "trials=docs/bench/leg-losses-union-robust-desc-v001-mixture-grown-a08.json",
         "default map (grown) + shortened- and raised-leg specialists merged, each scored over 5 servo offsets, each "
         "trial a new gait, duty factors (sd 0.2), kernel variance 0.01, alpha 0.8 (picked on the training damages), "
         "MuJoCo trials=docs/bench/leg-losses-union-raised-robust-desc-v001-grown-a08.json",
         "default map (grown) + mixed priors (shortened legs, weak motors, seized femurs), MuJoCo trials="
         "docs/bench/leg-losses-mixed-grown.json",
         "default map (grown) + mixed priors, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-mixed-mean-grown.json",
         "symmetric map + leave-one-out priors, MuJoCo trials=docs/bench/leg-losses-loo-symmetric.json",
         "symmetric map + leave-one-out priors, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-loo-mean-symmetric.json",
         "symmetric map + leave-one-out priors, first trial from the mean, stop by the chosen repertoire, MuJoCo trials="
         "docs/bench/leg-losses-loo-stop-symmetric.json",
         "default map (grown) + leave-one-out priors, MuJoCo trials=docs/bench/leg-losses-loo-grown.json",
         "default map (grown) + leave-one-out priors, first trial from the mean, MuJoCo trials="
         "docs/bench/leg-losses-loo-mean-grown.json",
         "default map (grown) + leave-one-out priors, first trial from the mean, stop by the chosen repertoire, "
         "MuJoCo trials=docs/bench/leg-losses-loo-stop-grown.json",
         "default map (grown), PyBullet trials=docs/bench/leg-losses-pybullet-grown.json",
         "default map (grown) + priors trained on shortened legs, first trial from the mean, PyBullet trials="
         "docs/bench/leg-losses-priors-mean-pybullet-grown.json",
         "default map (grown) + mirrored priors, alpha 0.8 (picked on the training damages), PyBullet trials="
         "docs/bench/leg-losses-mirrored-pybullet-grown-a08.json",
         "default map (grown) + specialists, alpha 0.7 (picked on the training damages), PyBullet trials="
         "docs/bench/leg-losses-specialists-pybullet-grown-a07.json",
         "default map (grown) + specialists, each trial a new gait, alpha 0.8 (picked on the training damages), "
         "PyBullet trials=docs/bench/leg-losses-specialists-pybullet-noretry-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, duty factors (sd 0.2), alpha 0.8, PyBullet trials="
         "docs/bench/leg-losses-specialists-pybullet-desc-grown-a08.json",
         "default map (grown) + specialists, each trial a new gait, duty factors (sd 0.2), kernel variance 0.01, alpha "
         "0.8, PyBullet trials=docs/bench/leg-losses-specialists-pybullet-desc-v001-grown-a08.json",
         "default map (grown) + lifted-leg specialists, each trial a new gait, duty factors (sd 0.2), kernel variance 0.01, "
         "alpha 0.8, PyBullet trials=docs/bench/leg-losses-lifted-pybullet-desc-v001-grown-a08.json",
         "default map (grown) + merged specialists over servo offsets, each trial a new gait, duty factors (sd 0.2), "
         "kernel variance 0.01, alpha 0.8, PyBullet trials=docs/bench/leg-losses-union-robust-pybullet-desc-v001-grown-a08.json",
         "default map (grown) + shortened- and raised-leg specialists merged over servo offsets, each trial a new gait, "
         "duty factors (sd 0.2), kernel variance 0.01, alpha 0.8, PyBullet "
         "trials=docs/bench/leg-losses-union-raised-robust-pybullet-desc-v001-grown-a08.json",
         "default map (grown) + specialists scored on both engines, each trial a new gait, PyBullet trials="
         "docs/bench/leg-losses-specialists-both-pybullet-noretry-grown.json",
         "default map (grown) + mirrored priors, first trial from the mean, PyBullet trials="
         "docs/bench/leg-losses-mirrored-mean-pybullet-grown.json",
         "symmetric map, PyBullet trials=docs/bench/leg-losses-pybullet-symmetric.json",
         "MuJoCo map, PyBullet trials=docs/bench/leg-losses-pybullet.json",
         "MuJoCo map, Cully et al.'s length scale, PyBullet trials=docs/bench/leg-losses-pybullet-ls04.json",
         "honest map, PyBullet trials=docs/bench/leg-losses-pybullet-honest.json",
         "default map (grown), Drake trials=docs/bench/leg-losses-drake-grown.json",
         "default map (grown) + mirrored priors, first trial from the mean, Drake trials="
         "docs/bench/leg-losses-mirrored-mean-drake-grown.json",
         "default map (grown) + specialists, alpha 0.7 (picked on the training damages), Drake trials="
         "docs/bench/leg-losses-specialists-drake-grown-a07.json",
         "default map (grown) + specialists, each trial a new gait, alpha 0.8 (picked on the training damages), "
         "Drake trials=docs/bench/leg-losses-specialists-drake-noretry-grown-a08.json",
         "default map (grown) + merged specialists over servo offsets, each trial a new gait, duty factors (sd 0.2), "
         "kernel variance 0.01, alpha 0.8, Drake trials=docs/bench/leg-losses-union-robust-drake-desc-v001-grown-a08.json",
         "default map (grown) + shortened- and raised-leg specialists merged over servo offsets, each trial a new gait, "
         "duty factors (sd 0.2), kernel variance 0.01, alpha 0.8, Drake "
         "trials=docs/bench/leg-losses-union-raised-robust-drake-desc-v001-grown-a08.json",
         "symmetric map, Drake trials=docs/bench/leg-losses-drake-symmetric.json",
         "MuJoCo map, Drake trials=docs/bench/leg-losses-drake.json",
         "honest map, Drake trials=docs/bench/leg-losses-drake-honest.json"]


def table(items: list[tuple[str, dict]]) -> str:
    from gaitlab.engine.robots import build_robot
    from gaitlab.studies.adapt import PUBLISHED, group_summary, trials_to_90

    robot = build_robot("hexapod")

    def pct(v):
        return "-" if v is None else f"{100 * v:.0f} %"

    lines = ["| summary | trials on | S1 / S2 / S3 / S4: median trials | median trials to 90 % of tripod "
             "| share of own reference | share of intact tripod | runs >= 90 % of tripod | runs at the cap |",
             "|---|---|---|---|---|---|---|---|"]
    for label, summary in items:
        budget = int(summary["budget"])
        groups = group_summary(summary["rows"], robot, budget)
        for opt in dict.fromkeys(g["optimizer"] for g in groups):
            mine = [g for g in groups if g["optimizer"] == opt]
            n = sum(g["runs"] for g in mine)
            hit = sum(g["runs_at_90_tripod"] for g in mine)
            lines.append(
                f"| {label} (`{opt}`) | {summary.get('backend', '(not recorded)')} | "
                + " / ".join("-" if g["median_trials"] is None else f"{g['median_trials']:g}" for g in mine) + " | "
                + " / ".join(trials_to_90(g["median_trials_to_90_tripod"], budget) for g in mine) + " | "
                + " / ".join(pct(g["median_share"]) for g in mine) + " | "
                + " / ".join(pct(g["median_share_tripod"]) for g in mine) + " | "
                + f"{hit}/{n} ({100 * hit / n:.0f} %) | {sum(g['at_cap'] for g in mine)}/{n} |")
    for name, p in PUBLISHED.items():
        best = " / ".join(f"{100 * v:.0f} %" for v in p["share_best"]) if p["share_best"] else "-"
        runs = f"{100 * p['runs_at_90_tripod']:.0f} %" if p["runs_at_90_tripod"] else "-"
        lines.append(f"| {name} | {p['engine']} | {' / '.join(map(str, p['trials']))} | - | {best} | "
                     f"{p['share_tripod'] or '-'} | {runs} | - |")
    return "\n".join(lines) + "\n"


def at_trials(items: list[tuple[str, dict]], ks=(1, 3, 5, 10, 20)) -> str:
    """Per summary, after k trials (a run that stopped keeps its best): the median share of the intact tripod
    per group and the share of the runs at or above 90 % of it: searches compared at equal trial counts."""
    from gaitlab.engine.robots import build_robot

    robot = build_robot("hexapod")
    lines = ["| summary | after k trials | median share of intact tripod S1 / S2 / S3 / S4 | runs >= 90 % of tripod |",
             "|---|---|---|---|"]
    for label, summary in items:
        opts = list(dict.fromkeys(row["optimizer"] for row in summary["rows"]))
        for opt in opts:
            name = f"{label} (`{opt}`)" if len(opts) > 1 else label
            for k in ks:
                lines.append(_at(name, k, [r for r in summary["rows"] if r["optimizer"] == opt], robot))
    return "\n".join(lines) + "\n"


def _at(label: str, k: int, rows: list[dict], robot) -> str:
    """One line of :func:`at_trials`: ``rows`` (one optimizer's) after ``k`` trials."""
    import numpy as np

    from gaitlab.studies.adapt import GROUPS, loss_group

    per: dict[str, list[float]] = {g: [] for g in GROUPS}
    for row in rows:
        group = loss_group(row["scenario"], robot)
        if group is None or row["intact_tripod"] <= 0:
            continue
        for seed in row["per_seed"]:
            curve = seed["curve"]
            per[group].append(curve[min(k, len(curve)) - 1] / row["intact_tripod"])
    every = np.concatenate([per[g] for g in GROUPS])
    return (f"| {label} | {k} | " + " / ".join(f"{100 * np.median(per[g]):.0f} %" for g in GROUPS)
            + f" | {100 * np.mean(every >= 0.9):.0f} % |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("summaries", nargs="*", help="LABEL=PATH or PATH of summary.json files")
    ap.add_argument("--quick", action="store_true", help="the published MuJoCo summaries")
    args = ap.parse_args(argv)
    specs = QUICK if args.quick or not args.summaries else args.summaries
    items = []
    for spec in specs:
        label, sep, path = spec.rpartition("=")
        path = path if sep else label
        p = Path(path) if Path(path).is_absolute() else ROOT / path
        if not p.is_file():
            if args.quick:
                continue
            raise SystemExit(f"{path}: no such summary")
        items.append((label if sep else p.stem, json.loads(p.read_text())))
    sys.stdout.write(table(items) + "\n" + at_trials(items))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
