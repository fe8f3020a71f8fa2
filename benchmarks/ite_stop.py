"""IT&E's stop rules replayed on finished benchmark runs: how many trials each rule would have played.

    python benchmarks/ite_stop.py bench-results/priors-training-grown --pick     # choose a rule here
    python benchmarks/ite_stop.py bench-results/leg-losses-priors-mean-grown --rules chosen@0.9
    python benchmarks/ite_stop.py --quick                                         # CI: a 3-trial bench

IT&E's stop does not change which trials it plays, only when it ends: a run played to its cap holds every
shorter run. Each run folder of a ``gaitlab bench adapt`` (``BENCH/runs/*/*``) is replayed with gaitlab's own
``ite`` optimizer, built as the run built it (its map, its priors, what it left out): every recorded trial is
asked again, checked to be the very gait the run played, and told its recorded score and descriptor; after each
trial every rule is asked whether it would stop. A rule is ``intact@A`` (stop once the best trial reaches ``A``
of the best performance the intact map's GP predicts: plain IT&E's rule at A = 0.9) or ``chosen@A`` (the GP of
the repertoire in use, ``stop_prior=chosen``). A rule that would go on past a run's last trial (the run stopped
earlier by its own rule) is counted at the cap with the run's best, and reported as *censored*.

The table gives, per rule, the median trials, the runs ending at or above 90 % of the intact tripod and the
median share of it; with ``--groups`` by Cully et al.'s groups S1-S4 (the 21 leg losses), and a line per rule
with the groups side by side (trials, share of the map's best intact gait, share of the tripod). A rule must be
chosen on training damages, never on the damages it is then reported on: ``--pick`` says which rule the runs
pick, the one with the fewest median trials that ends at most 2 % fewer of the runs at 90 % of the tripod than
IT&E's own rule and keeps 95 % of its median share of the tripod.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

#: The rules replayed by default.
RULES = ("intact@0.9", "intact@0.8", "intact@0.7", "chosen@1.0", "chosen@0.95", "chosen@0.9", "chosen@0.8")


def parse_rule(rule: str) -> tuple[str, float]:
    """``"chosen@0.9"`` -> ("chosen", 0.9); refuses anything else in one line."""
    bar, _, alpha = rule.partition("@")
    try:
        value = float(alpha)
    except ValueError:
        value = float("nan")
    if bar not in ("intact", "chosen") or not 0 < value <= 1:
        raise SystemExit(f"ite_stop.py: error: a rule is intact@A or chosen@A with 0 < A <= 1, not {rule!r}")
    return bar, value


def replay(run: Path, rules: list[str], registry) -> dict:
    """One run folder replayed: ``{"scenario", "seed", "played", "stops": rule -> trial or None, "best": (n,)
    best-so-far [m]}`` (None: the rule would not have stopped within the recorded trials)."""
    from gaitlab.engine.robots import build_robot
    from gaitlab.runs.build import make_optimizer
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import RunStore

    store = RunStore(run)
    cfg = RunConfig.from_dict(store.read_config())
    if cfg.optimizer != "ite":
        raise SystemExit(f"ite_stop.py: error: {str(run)!r} is a run of {cfg.optimizer!r}, not of ite")
    controller = registry.get("controller", cfg.controller)(build_robot(cfg.robot, registry), cfg.controller_config)
    opt = make_optimizer(cfg, registry, controller)
    metrics = store.read_metrics()
    # each trial's descriptor as the run measured it (its evaluation's measures; none before the runs measured any)
    observed = {int(e["generation"]): [np.nan if v is None else v for v in e.get("measures") or []]
                for e in store.read_evaluations()}
    stops: dict[str, int | None] = {r: None for r in rules}
    best, measured = [], []
    for t, m in enumerate(metrics, start=1):
        params = opt.ask()
        if opt.generation_metrics().get("cell") != m["cell"]:
            raise SystemExit(f"ite_stop.py: error: the replay of {str(run)!r} asks cell "
                             f"{opt.generation_metrics().get('cell')} at trial {t}, the run played {m['cell']}")
        duration = float(m.get("duration_s", opt.trial_duration))
        opt.episode_duration(duration)
        seen = np.array([observed.get(t - 1, [])], dtype=float)
        opt.tell(params, np.array([m["measured"]]), seen, info={"duration": duration})
        measured.append(float(m["measured"]))
        best.append(max(measured))
        for rule in rules:
            bar, alpha = parse_rule(rule)
            if stops[rule] is None and best[-1] > 0 and best[-1] >= alpha * opt.best_prediction(
                    0 if bar == "intact" else None):
                stops[rule] = t
    return {"scenario": cfg.scenario, "seed": cfg.seed, "played": len(metrics), "stops": stops, "best": best,
            "budget": cfg.generations}


def outcome(run: dict, rule: str) -> tuple[int, float, bool]:
    """(trials, best [m], censored) of ``run`` under ``rule``."""
    stop = run["stops"][rule]
    if stop is not None:
        return stop, run["best"][stop - 1], False
    return run["budget"], run["best"][-1], run["played"] < run["budget"]


def replay_bench(bench: Path, rules: list[str]) -> list[dict]:
    """Every run of the benchmark folder ``bench`` replayed, with its scenario's intact tripod [m]."""
    from gaitlab.engine.registry import get_registry

    summary = json.loads((bench / "summary.json").read_text())
    tripod = {r["scenario"]: r["intact_tripod"] for r in summary["rows"]}
    own = {r["scenario"]: r[r["reference"]] for r in summary["rows"]}
    registry = get_registry()
    runs = []
    for cfg in sorted(bench.glob("runs/*/*/config.json")):
        run = replay(cfg.parent, rules, registry)
        run["tripod"], run["own"] = tripod[run["scenario"]], own[run["scenario"]]
        runs.append(run)
    if not runs:
        raise SystemExit(f"ite_stop.py: error: {str(bench)!r} holds no run folders (runs/*/*)")
    return runs


def table(runs: list[dict], rules: list[str], groups: bool) -> str:
    """The rules side by side (per group S1-S4 with ``groups``)."""
    from gaitlab.engine.robots import build_robot
    from gaitlab.studies.adapt import GROUPS, loss_group

    robot = build_robot("hexapod")
    parts = [("all", runs)]
    if groups:
        parts += [(g, [r for r in runs if loss_group(r["scenario"], robot) == g]) for g in GROUPS]
    lines = ["| rule | runs | median trials | runs >= 90 % of tripod | median share of intact tripod | censored |",
             "|---|---|---|---|---|---|"]
    for rule in rules:
        for name, mine in parts:
            if not mine:
                continue
            out = [outcome(r, rule) for r in mine]
            hit = sum(b >= 0.9 * r["tripod"] for (_, b, _), r in zip(out, mine))
            share = np.median([b / r["tripod"] for (_, b, _), r in zip(out, mine)])
            label = rule if name == "all" else f"{rule}, {name}"
            lines.append(f"| `{label}` | {len(mine)} | {np.median([t for t, _, _ in out]):g} | {hit}/{len(mine)} "
                         f"({100 * hit / len(mine):.0f} %) | {100 * share:.0f} % | {sum(c for _, _, c in out)} |")
    return "\n".join(lines) + "\n"


#: How far a rule may fall below IT&E's own (``intact@0.9``) on the training damages and still be picked
#: (``--pick``): in the share of runs ending at or above 90 % of the intact tripod [fraction of the runs] and,
#: relative to it, in the median share of the tripod.
PICK_RUNS, PICK_SHARE = 0.02, 0.05


def pick(runs: list[dict], rules: list[str], base: str = "intact@0.9") -> tuple[str, list[str]]:
    """The rule that plays the fewest median trials on ``runs`` (the training damages) while ending at most
    ``PICK_RUNS`` fewer of the runs at 90 % of the tripod than ``base`` and keeping ``1 - PICK_SHARE`` of its
    median share of the tripod (ties: the first in ``rules``) -> (rule, one line of reasons per rule)."""
    def stats(rule):
        out = [outcome(r, rule) for r in runs]
        return (float(np.median([t for t, _, _ in out])), sum(b >= 0.9 * r["tripod"] for (_, b, _), r in zip(out, runs)),
                float(np.median([b / r["tripod"] for (_, b, _), r in zip(out, runs)])))

    table = {rule: stats(rule) for rule in dict.fromkeys([base, *rules])}
    _, base_hit, base_share = table[base]
    best, lines = base, []
    for rule, (trials, hit, share) in table.items():
        ok = hit >= base_hit - PICK_RUNS * len(runs) and share >= (1 - PICK_SHARE) * base_share
        lines.append(f"{rule}: {trials:g} trials, {hit}/{len(runs)} runs at 90 % of the tripod, "
                     f"{100 * share:.1f} % of it: {'eligible' if ok else 'out'}")
        if ok and trials < table[best][0]:
            best = rule
    return best, lines


def group_table(runs: list[dict], rules: list[str]) -> str:
    """One line per rule over the 21 leg losses, by group S1 / S2 / S3 / S4: median trials, median share of the
    run's own reference (the map's best intact gait) and of the intact tripod, and the runs ending at or above
    90 % of the tripod (all groups)."""
    from gaitlab.engine.robots import build_robot
    from gaitlab.studies.adapt import GROUPS, loss_group

    robot = build_robot("hexapod")
    group = {s: loss_group(s, robot) for s in {r["scenario"] for r in runs}}
    lines = ["| rule | S1 / S2 / S3 / S4: median trials | share of the map's best | share of intact tripod "
             "| runs >= 90 % of tripod |", "|---|---|---|---|---|"]
    for rule in rules:
        cells = {"trials": [], "own": [], "tripod": []}
        for g in GROUPS:
            mine = [r for r in runs if group[r["scenario"]] == g]
            out = [outcome(r, rule) for r in mine]
            cells["trials"].append(f"{np.median([t for t, _, _ in out]):g}" if mine else "-")
            cells["own"].append(f"{100 * np.median([b / r['own'] for (_, b, _), r in zip(out, mine)]):.0f} %"
                                if mine else "-")
            cells["tripod"].append(f"{100 * np.median([b / r['tripod'] for (_, b, _), r in zip(out, mine)]):.0f} %"
                                   if mine else "-")
        hit = sum(outcome(r, rule)[1] >= 0.9 * r["tripod"] for r in runs)
        lines.append(f"| `{rule}` | {' / '.join(cells['trials'])} | {' / '.join(cells['own'])} | "
                     f"{' / '.join(cells['tripod'])} | {hit}/{len(runs)} ({100 * hit / len(runs):.0f} %) |")
    return "\n".join(lines) + "\n"


def quick() -> int:
    """A 3-trial IT&E bench on S1 (one seed), replayed: its own rule must stop where the run stopped."""
    from gaitlab.optimizers.maps import load_map
    from gaitlab.studies.adapt import run_bench

    out = Path(tempfile.mkdtemp(prefix="gaitlab-ite-stop-"))
    try:
        run_bench(["S1"], ["ite"], [0], 3, out, load_map(None), noise=0.02)
        runs = replay_bench(out, ["intact@0.9", "chosen@0.9"])
        for run in runs:
            if run["stops"]["intact@0.9"] not in (run["played"], None):
                print(f"ite_stop.py: the replay stops at {run['stops']['intact@0.9']}, the run at {run['played']}",
                      file=sys.stderr)
                return 1
        sys.stdout.write(table(runs, ["intact@0.9", "chosen@0.9"], groups=False))
        sys.stdout.write(group_table(runs, ["intact@0.9"]))
        sys.stdout.write(f"picked: {pick(runs, ['intact@0.9', 'chosen@0.9'])[0]}\n")
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("benches", nargs="*", help="benchmark folders of gaitlab bench adapt (IT&E runs)")
    ap.add_argument("--rules", default=",".join(RULES), help="rules, comma-separated (intact@A, chosen@A)")
    ap.add_argument("--groups", action="store_true", help="also by group S1-S4 (the 21 leg losses)")
    ap.add_argument("--pick", action="store_true",
                    help="say which rule the runs pick: the fewest trials within 2 %% of IT&E's own rule in runs at "
                         "90 %% of the tripod and within 5 %% of its share of the tripod (run it on training damages)")
    ap.add_argument("--out", default="", help="write every run's stops as JSON here")
    ap.add_argument("--quick", action="store_true", help="a 3-trial bench made and replayed (CI)")
    args = ap.parse_args(argv)
    if args.quick:
        return quick()
    if not args.benches:
        ap.error("give benchmark folders, or --quick")
    rules = [r for r in args.rules.split(",") if r]
    for r in rules:
        parse_rule(r)
    runs = [run for bench in args.benches for run in replay_bench(Path(bench), rules)]
    sys.stdout.write(table(runs, rules, args.groups))
    if args.groups:
        sys.stdout.write("\n" + group_table(runs, rules))
    if args.pick:
        rule, lines = pick(runs, rules)
        sys.stdout.write("\n" + "\n".join(lines) + f"\npicked: {rule}\n")
    if args.out:
        Path(args.out).write_text(json.dumps(runs) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
