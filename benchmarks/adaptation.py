"""The damage-recovery benchmark behind docs/benchmarks.md, as one resumable script.

    python benchmarks/adaptation.py                  # every experiment, 10 seeds (hours on 2 cores)
    python benchmarks/adaptation.py --only its       # one experiment (its, leg-losses, light, heavy)
    python benchmarks/adaptation.py --quick          # a smoke run: 1 seed, 2 trials, S1 only, and LOO priors (CI)
    python benchmarks/adaptation.py --only its --publish   # and write its table, JSON and figure into docs/
    python benchmarks/adaptation.py --only its --map hexapod-square-duty --tag square --publish   # another map
    python benchmarks/adaptation.py --only light --optimizers ite --tag square --map hexapod-square-duty
    python benchmarks/adaptation.py --only its --ite-opt length_scale=0.4 --tag ls04   # IT&E with other options

Each experiment is a ``gaitlab bench adapt`` into ``<out>/<experiment>/`` (every run a run folder,
finished runs kept, unfinished ones resumed), so an interrupted benchmark continues where it stopped; a run
folder made under other plugin defaults (an older ``ite`` length scale) is refused in one line, exit 2.
The summaries (``summary.json``, ``summary.md``, ``curves.png``) are what docs/benchmarks.md quotes;
``--publish`` copies them to docs/bench/<experiment>.json, docs/figures/bench-<experiment>.png and the
table between the ``<!-- bench:<experiment>:start -->`` / ``end`` markers of docs/benchmarks.md. With
``--tag T`` an experiment is stored and published as ``<experiment>-T`` (the same experiment on another map).
Without ``--map`` the experiments search ``hexapod-sincos-duty``, the map scored on MuJoCo alone, whose
tables docs/benchmarks.md publishes untagged; gaitlab's default map has them under the tag ``grown``
(``--map hexapod-sincos-grown --tag grown``), the symmetric map under ``symmetric``.

Experiments (medians over the seeds; ``noise`` = a fixed servo-command offset pattern of 0.02 rad
std per seed, so that seeds differ for IT&E, which is deterministic on a deterministic simulator):

* ``its``: IT&E on S1-S4 (Cully et al. 2015: 2 / 3 / 8 / ~20 trials), 20 trials, map episode length.
* ``its-optimizers``: S1-S4 with every optimizer at IT&E's budget of 20 evaluations, servo noise as ``its``:
  the study's GA from the tripod and from random, random search, CMA-ES, ``map-ga`` (8 screened elites) and IT&E.
* ``its-exact``: the same without servo noise: IT&E on a deterministic simulator is deterministic, so every
  seed gives the same trials (the median is that run).
* ``its-pybullet``: the same with the trials on PyBullet (the map is MuJoCo's): the map as a simulator's prior
  and the other engine as the "real" robot, which is how IT&E is meant to be used.
* ``leg-losses``: IT&E on the 21 one- and two-leg losses, 20 trials.
* ``leg-losses-pybullet``: the same with the trials on PyBullet (the MuJoCo map as the prior), with the
  one-line summary over the losses above the per-loss table.
* ``leg-losses-drake``: the same with the trials on Drake, an engine no shipped map was scored on (the
  reality-gap protocol for a map scored on MuJoCo and PyBullet); 45-50 min a map here, beside other work.
* ``leg-losses-priors`` / ``leg-losses-priors-mean`` / ``leg-losses-priors-stop``: the 21 losses with IT&E's
  damage-aware priors (the default map's prior set over the 12 ``prior-training`` damages, legs shortened to
  30 % and scored on MuJoCo at 1 ms: no leg loss informs its own prior), trials on MuJoCo; the first trial from
  the intact map / from the mean repertoire / from the mean and stopped by the chosen repertoire's GP; run with
  ``--map hexapod-sincos-grown --tag grown`` (``TRAIN_PRIORS``). ``leg-losses-priors-mean-pybullet``: from the
  mean, trials on PyBullet (``benchmarks/ite_stop.py`` replays any stop rule on its runs).
* ``leg-losses-loo`` / ``leg-losses-loo-mean`` / ``leg-losses-loo-stop``: the 21 losses with leave-one-out
  priors (the map's prior set over the 21 losses, ``leave_out=true``: each run drops every repertoire
  in which one of its lost legs is lost), trials on MuJoCo; the first trial from the intact map / from the mean
  repertoire (``first_prior=mean``) / from the mean and stopped by the chosen repertoire's GP
  (``stop_prior=chosen``); run with ``--map hexapod-sincos-grown --tag grown`` or ``--map
  hexapod-sincos-symmetric --tag symmetric`` (the maps with such a prior set: ``LOSS_PRIORS``).
* ``priors-training``: the damage-aware priors on their own training damages, leave-one-out
  (``leave_out=true``: a run drops every training damage that shares its shortened leg), trials on MuJoCo at
  1 ms: the runs on which ``benchmarks/ite_stop.py`` chooses the priors' stop rule; run with ``--map
  hexapod-sincos-grown --tag grown``.
* ``leg-losses-NAME`` (``-pybullet``) / ``leg-losses-NAME-mean`` / ``leg-losses-NAME-mean-pybullet``
  (``-drake``) / ``priors-training-NAME`` for each NAME of ``OTHER_PRIORS`` (``mirrored``, ``mixed``,
  ``specialists``, ``lifted``, ``union``, ``union-robust``, ``raised``, ``union-raised``,
  ``union-raised-robust``): the same with the default map's
  prior set over another training set (scored on MuJoCo at 1 ms): ``mirrored``, the 16
  ``prior-training-mirrored`` damages (the 12 shortened legs and the mirror images of their pairs); ``mixed``,
  the 30 ``prior-training-mixed`` damages (the 12 shortened legs, the same legs and pairs with every servo at
  20 % torque, each femur seized at 0 rad). From the intact map (with the trials on PyBullet) / from the mean
  repertoire / from the mean with the trials on PyBullet (on Drake) / on the set's own damages from the mean and
  (``-intact``) from the intact map, leave-one-out (a run drops every training damage that shares one of its
  defects). Run with ``--map hexapod-sincos-grown --tag grown``.
* ``ite-settings``: the same with Cully et al.'s GP length scale (0.4), with 0.8, and with UCB kappa and
  observation noise each changed from Cully et al.'s values (at length scale 0.4): how much the trials and the
  recovered speed depend on them.
* ``ite-length-scale``: IT&E with length scales 0.1 to 0.4 on the 12 ``prior-training`` damages (legs shortened
  to 30 %, never lost), where IT&E's default length scale was chosen: no leg loss informs it. The trials run on
  MuJoCo at 1 ms (``fidelity="fine"``): at 2 ms a quarter of them diverge.
* ``light``: the study's light damage from the tripod, 32 evaluations, 10 s: GA (the study's, uniform and
  single-point crossover), random search, CMA-ES, IT&E.
* ``light-pybullet``: the study's GA and IT&E on the light damage with PyBullet as the engine.
* ``heavy``: the study's heavy damage, 320 evaluations, 10 s: the GA from random (the study's) and
  IT&E with the shipped map (it stops at 90 % of its best prediction, usually long before the budget).
* ``heavy-map``: the same damage and budget for ``map-ga``: 64, 128 or 256 of the shipped map's elites spread over
  behaviour space screened on the damaged robot, then the study's GA from the best 8 (or a (mu + lambda) GA that
  does not re-score its parents, with redraw or Gaussian mutation).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import _tables

ROOT = Path(__file__).resolve().parent.parent

#: The map of the experiments published without a tag: the map scored on MuJoCo alone. The default map
#: (``hexapod-sincos-grown``) has its tables under the tag ``grown`` (``--map hexapod-sincos-grown --tag grown``).
MUJOCO_MAP = "hexapod-sincos-duty"
#: The default map's prior set over the training damages (``prior-training``: legs shortened, never lost): the
#: ``{train_priors}`` of the ``leg-losses-priors*`` experiments.
TRAIN_PRIORS = {"hexapod-sincos-grown": "hexapod-sincos-grown-training"}
#: The default map's prior sets over other training sets (never a leg lost): ``mirrored`` over
#: ``prior-training-mirrored`` (the shortened legs closed under the mirror image), ``mixed`` over
#: ``prior-training-mixed`` (with weak motors and seized femurs), ``specialists`` the mirrored set with a gait
#: evolved on each of its damages and its mirror image (``gaitlab priors evolve --mirror``), ``lifted`` the same
#: over ``prior-training-lifted`` (the mirrored set's legs held off the floor by seized servos), ``union`` the
#: specialists' and the lifted sets merged (``gaitlab priors merge``: both training sets, both sets' specialists),
#: ``union-robust`` the union with each specialist scored by its mean over 5 servo offsets (``gaitlab priors
#: robust``); ``raised``, ``union-raised`` and ``union-raised-robust`` the same three over
#: ``prior-training-raised`` (the same legs pointing straight up, out of the floor's reach). The ``{<name>_priors}`` of the ``leg-losses-<name>*`` and ``priors-training-<name>`` experiments;
#: a family of several scenario families is comma-separated.
OTHER_PRIORS = {"mirrored": ("prior-training-mirrored", {"hexapod-sincos-grown": "hexapod-sincos-grown-mirrored"}),
                "mixed": ("prior-training-mixed", {"hexapod-sincos-grown": "hexapod-sincos-grown-mixed"}),
                "specialists": ("prior-training-mirrored",
                                {"hexapod-sincos-grown": "hexapod-sincos-grown-specialists"}),
                "lifted": ("prior-training-lifted", {"hexapod-sincos-grown": "hexapod-sincos-grown-lifted"}),
                "union": ("prior-training-mirrored,prior-training-lifted",
                          {"hexapod-sincos-grown": "hexapod-sincos-grown-union"}),
                "union-robust": ("prior-training-mirrored,prior-training-lifted",
                                 {"hexapod-sincos-grown": "hexapod-sincos-grown-union-robust"}),
                "raised": ("prior-training-raised", {"hexapod-sincos-grown": "hexapod-sincos-grown-raised"}),
                "union-raised": ("prior-training-mirrored,prior-training-raised",
                                 {"hexapod-sincos-grown": "hexapod-sincos-grown-union-raised"}),
                "union-raised-robust": ("prior-training-mirrored,prior-training-raised",
                                        {"hexapod-sincos-grown": "hexapod-sincos-grown-union-raised-robust"})}
#: Each shipped map's prior set over the 21 leg losses, for leave-one-out priors (``leave_out=true``): the
#: ``{loss_priors}`` of the ``leg-losses-loo*`` experiments.
LOSS_PRIORS = {"hexapod-sincos-symmetric": "hexapod-sincos-symmetric-losses",
               "hexapod-sincos-grown": "hexapod-sincos-grown-losses"}

EXPERIMENTS = {
    "its": dict(scenarios=["S1", "S2", "S3", "S4"], optimizers=["ite"], budget=20, noise=0.02),
    "its-optimizers": dict(scenarios=["S1", "S2", "S3", "S4"], optimizers=[
        "ga", "ga:init=random", "random:pop_size=8", "cmaes:pop_size=8", "map-ga:screen=8", "ite"], budget=20, noise=0.02),
    "its-exact": dict(scenarios=["S1", "S2", "S3", "S4"], optimizers=["ite"], budget=20, noise=0.0),
    "its-pybullet": dict(scenarios=["S1", "S2", "S3", "S4"], optimizers=["ite"], budget=20, noise=0.02,
                         backend="pybullet"),
    "leg-losses": dict(scenarios=["all-leg-loss"], optimizers=["ite"], budget=20, noise=0.02),
    "leg-losses-pybullet": dict(scenarios=["all-leg-loss"], optimizers=["ite"], budget=20, noise=0.02,
                                backend="pybullet", table="settings+rows"),
    "leg-losses-drake": dict(scenarios=["all-leg-loss"], optimizers=["ite"], budget=20, noise=0.02, backend="drake"),
    "leg-losses-priors": dict(scenarios=["all-leg-loss"], optimizers=["ite:priors={train_priors}"], budget=20,
                              noise=0.02),
    "leg-losses-priors-mean": dict(scenarios=["all-leg-loss"], optimizers=["ite:priors={train_priors},first_prior=mean"],
                                   budget=20, noise=0.02),
    "leg-losses-priors-stop": dict(scenarios=["all-leg-loss"], optimizers=[
        "ite:priors={train_priors},first_prior=mean,stop_prior=chosen"], budget=20, noise=0.02),
    "leg-losses-priors-mean-pybullet": dict(scenarios=["all-leg-loss"],
                                            optimizers=["ite:priors={train_priors},first_prior=mean"], budget=20,
                                            noise=0.02, backend="pybullet"),
    "leg-losses-loo": dict(scenarios=["all-leg-loss"], optimizers=["ite:priors={loss_priors},leave_out=true"],
                           budget=20, noise=0.02),
    "leg-losses-loo-mean": dict(scenarios=["all-leg-loss"],
                                optimizers=["ite:priors={loss_priors},leave_out=true,first_prior=mean"], budget=20,
                                noise=0.02),
    "leg-losses-loo-stop": dict(scenarios=["all-leg-loss"], optimizers=[
        "ite:priors={loss_priors},leave_out=true,first_prior=mean,stop_prior=chosen"], budget=20, noise=0.02),
    "priors-training": dict(scenarios=["prior-training"], optimizers=[
        "ite:priors={train_priors},leave_out=true,first_prior=mean"], budget=20, noise=0.02, table="training",
        fidelity="fine"),
    "ite-settings": dict(scenarios=["all-leg-loss"], optimizers=[
        "ite:length_scale=0.4", "ite:length_scale=0.2", "ite:length_scale=0.8", "ite:length_scale=0.4,kappa=0.3",
        "ite:length_scale=0.4,noise=0.01"], budget=20, noise=0.02, table="settings"),
    "ite-length-scale": dict(scenarios=["prior-training"], optimizers=[
        f"ite:length_scale={v}" for v in ("0.1", "0.2", "0.3", "0.4")], budget=20, noise=0.02, table="training",
        fidelity="fine"),
    "light": dict(scenarios=["study-light"], optimizers=["ga", "ga:crossover=single-point", "random:pop_size=8",
                                                        "cmaes:pop_size=8", "ite"],
                  budget=32, noise=0.0),
    "light-pybullet": dict(scenarios=["study-light"], optimizers=["ga", "ite"], budget=32, noise=0.0,
                           backend="pybullet"),
    "heavy": dict(scenarios=["study-heavy"], optimizers=["ite", "ga:init=random"], budget=320, noise=0.0),
    "heavy-map": dict(scenarios=["study-heavy"], optimizers=[
        "map-ga", "map-ga:screen=128", "map-ga:screen=256", "map-ga:screen=128,rescore=false,tmax_jitter=false",
        "map-ga:screen=128,rescore=false,tmax_jitter=false,mutation=gaussian,mutation_sigma=0.05"],
        budget=320, noise=0.0),
}

for _name, (_family, _sets) in OTHER_PRIORS.items():
    _slot = f"{{{_name}_priors}}"
    EXPERIMENTS.update({
        f"leg-losses-{_name}": dict(scenarios=["all-leg-loss"], optimizers=[f"ite:priors={_slot}"], budget=20,
                                    noise=0.02),
        f"leg-losses-{_name}-mean": dict(scenarios=["all-leg-loss"], optimizers=[f"ite:priors={_slot},first_prior=mean"],
                                         budget=20, noise=0.02),
        f"leg-losses-{_name}-pybullet": dict(scenarios=["all-leg-loss"], optimizers=[f"ite:priors={_slot}"],
                                             budget=20, noise=0.02, backend="pybullet"),
        f"leg-losses-{_name}-mean-pybullet": dict(scenarios=["all-leg-loss"], optimizers=[
            f"ite:priors={_slot},first_prior=mean"], budget=20, noise=0.02, backend="pybullet"),
        f"leg-losses-{_name}-drake": dict(scenarios=["all-leg-loss"], optimizers=[f"ite:priors={_slot}"], budget=20,
                                          noise=0.02, backend="drake"),
        f"leg-losses-{_name}-mean-drake": dict(scenarios=["all-leg-loss"], optimizers=[
            f"ite:priors={_slot},first_prior=mean"], budget=20, noise=0.02, backend="drake"),
        f"priors-training-{_name}": dict(scenarios=_family.split(","), optimizers=[
            f"ite:priors={_slot},leave_out=true,first_prior=mean"], budget=20, noise=0.02, table="training",
            fidelity="fine"),
        f"priors-training-{_name}-intact": dict(scenarios=_family.split(","), optimizers=[
            f"ite:priors={_slot},leave_out=true"], budget=20, noise=0.02, table="training", fidelity="fine")})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench-results", help="folder of the experiments' bench folders")
    ap.add_argument("--only", action="append", choices=sorted(EXPERIMENTS), help="run only these experiments")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--map", default=MUJOCO_MAP,
                    help=f"map: a file, run folder or shipped map's name (default: {MUJOCO_MAP}, the map of the untagged tables)")
    ap.add_argument("--optimizers", default="", help="run only these of an experiment's optimizers (comma-separated)")
    ap.add_argument("--ite-opt", action="append", default=[], metavar="K=V",
                    help="add this option to every IT&E optimizer of the experiments (e.g. length_scale=0.4)")
    ap.add_argument("--tag", default="", help="published and stored as EXPERIMENT-TAG (results with another map)")
    ap.add_argument("--quick", action="store_true",
                    help="1 seed, 2 trials of IT&E on S1 in a temporary folder: plain, with the specialists (and "
                         "their union with the lifted set) and with the leave-one-out priors")
    ap.add_argument("--publish", action="store_true", help="write each experiment's table, JSON and figure into docs/")
    args = ap.parse_args(argv)

    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.maps import load_map
    from gaitlab.studies.adapt import plot_bench, run_bench

    bmap = load_map(args.map)
    if args.quick:
        out = Path(tempfile.mkdtemp(prefix="gaitlab-bench-adapt-"))
        try:
            summary = run_bench(["S1"], ["ite"], [0], 2, out / "plain", bmap)
            from gaitlab.studies.adapt import markdown_table

            sys.stdout.write(markdown_table(summary["rows"]))
            # the default map's prior set with specialists, and each shipped leave-one-out prior set with its map
            spec = run_bench(["S1"], ["ite:priors=hexapod-sincos-grown-specialists,alpha=0.7",
                                      "ite:priors=hexapod-sincos-grown-specialists,retry=false,descriptor_sd=0.2",
                                      "ite:priors=hexapod-sincos-grown-union-robust,retry=false,descriptor_sd=0.2,"
                                      "variance=0.01"], [0], 2,
                             out / "specialists", load_map("hexapod-sincos-grown"))
            sys.stdout.write(markdown_table(spec["rows"]))
            for name, priors in LOSS_PRIORS.items():
                loo = run_bench(["S1"], [f"ite:priors={priors},leave_out=true"], [0], 2, out / f"loo-{name}",
                                load_map(name))
                sys.stdout.write(markdown_table(loo["rows"]))
        finally:
            shutil.rmtree(out, ignore_errors=True)
        return 0
    for name in args.only or list(EXPERIMENTS):
        exp = EXPERIMENTS[name]
        optimizers = exp["optimizers"]
        if args.optimizers:
            optimizers = _tables.names(args.optimizers, optimizers, "--optimizers", f"optimizer of {name!r}")
        for slot, sets, what in (("{loss_priors}", LOSS_PRIORS, "over the 21 leg losses"),
                                 ("{train_priors}", TRAIN_PRIORS, "over the training damages"),
                                 *((f"{{{n}_priors}}", sets, f"over {family}")
                                   for n, (family, sets) in OTHER_PRIORS.items())):
            if not any(slot in o for o in optimizers):
                continue
            if args.map not in sets:
                print(f"adaptation.py: error: {name!r} needs a map with a prior set {what} "
                      f"(--map {' or '.join(sets)}), not {args.map!r}", file=sys.stderr)
                return 2
            optimizers = [o.replace(slot, sets[args.map]) for o in optimizers]
        optimizers = [with_options(o, args.ite_opt) for o in optimizers]
        scenarios = [s.name for item in exp["scenarios"] for s in expand(item)]
        label = f"{name}-{args.tag}" if args.tag else name
        target = Path(args.out) / label
        print(f"== {label}: {', '.join(optimizers)} on {len(scenarios)} scenario(s), {args.seeds} seeds, "
              f"budget {exp['budget']}", flush=True)

        def progress(rec):
            print(f"[{rec['done']}/{rec['total']}] {rec['scenario']} {rec['optimizer']} seed {rec['seed']}: "
                  f"final {rec['final']:.3f} ({100 * rec['share']:.0f} % of {rec['reference']})", flush=True)

        try:
            summary = run_bench(scenarios, optimizers, list(range(args.seeds)), exp["budget"], target, bmap,
                                backend=exp.get("backend", "mujoco"), noise=exp["noise"], progress=progress,
                                fidelity=exp.get("fidelity", "reference"))
        except ConfigError as exc:  # a run folder it cannot reuse (other settings, other plugin defaults)
            print(f"adaptation.py: error: {exc}", file=sys.stderr)
            return 2
        plot_bench(summary["rows"], target / "curves.png")
        print((target / "summary.md").read_text(), flush=True)
        table = None
        if exp.get("table") == "settings":
            table = settings_table(summary["rows"])
        elif exp.get("table") == "training":
            table = training_table(summary["rows"], exp["budget"])
        elif exp.get("table") == "settings+rows":
            table = settings_table(summary["rows"]) + "\n" + (target / "summary.md").read_text(encoding="utf-8")
        if table:
            print(table, flush=True)
        if args.publish:
            publish(label, target, table)
    return 0


def with_options(optimizer: str, options: list[str]) -> str:
    """``optimizer`` (``NAME[:k=v,...]``) with the ``k=v`` ``options`` added when it is IT&E (``ite``), each
    replacing the same key: ``with_options("ite", ["length_scale=0.4"]) == "ite:length_scale=0.4"``. Both are
    read as the CLI reads options (:func:`gaitlab.api.config.parse_kv`); a malformed one is refused."""
    import json

    from gaitlab.api.config import parse_kv
    from gaitlab.api.errors import ConfigError

    name, _, rest = optimizer.partition(":")
    if name != "ite" or not options:
        return optimizer
    try:
        opts = parse_kv(rest, f"optimizer {optimizer!r}")
        for kv in options:
            opts.update(parse_kv(kv, "--ite-opt"))
    except ConfigError as exc:
        raise SystemExit(str(exc)) from None
    return f"{name}:" + ",".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in opts.items())


def training_table(rows: list[dict], budget: int) -> str:
    """One line per optimizer over all its scenarios (the training damages): the runs ending at or above 90 %
    of the intact tripod, the median trials played (a run that never stops counts the budget), the median
    final share of the intact tripod and the runs that played the whole ``budget``."""
    import numpy as np

    lines = ["| IT&E setting | runs >= 90 % of the intact tripod | median trials | median share of the intact tripod "
             "| runs at the cap |", "|---|---|---|---|---|"]
    for opt in dict.fromkeys(r["optimizer"] for r in rows):
        seeds = [(p, r["intact_tripod"]) for r in rows if r["optimizer"] == opt for p in r["per_seed"]]
        n = len(seeds)
        hit = sum(p["final"] >= 0.9 * tri for p, tri in seeds)
        played = np.median([p["played"] for p, _ in seeds])
        share = np.median([p["final"] / tri for p, tri in seeds])
        cap = sum(p["played"] >= budget and p.get("stop_reason") != "ite_target" for p, _ in seeds)
        lines.append(f"| `{opt}` | {hit}/{n} ({100 * hit / n:.0f} %) | {played:g} | {100 * share:.0f} % | {cap}/{n} |")
    return "\n".join(lines) + "\n"


def settings_table(rows: list[dict]) -> str:
    """One line per optimizer over many scenarios (the leg losses): trials played and recovered share of the
    intact tripod, as medians over the scenarios of the per-scenario medians over seeds, for the front-right
    loss (S1), the one-leg and the two-leg losses and all of them."""
    import numpy as np

    def med(group, key, scale=1.0):
        vals = [r[key] for r in group if r.get(key) is not None]
        return scale * float(np.median(vals)) if vals else float("nan")

    lines = ["| IT&E setting | S1 (FR lost): trials, % of the intact tripod | one-leg losses: trials, % | "
             "two-leg losses: trials, % | all: trials, % | losses recovered to 90 % of the tripod within 3 trials |",
             "|---|---|---|---|---|---|"]
    for opt in dict.fromkeys(r["optimizer"] for r in rows):
        mine = [r for r in rows if r["optimizer"] == opt]
        groups = ([r for r in mine if r["scenario"] == "leg-loss:FR"], [r for r in mine if "+" not in r["scenario"]],
                  [r for r in mine if "+" in r["scenario"]], mine)
        cells = [f"{med(g, 'median_played'):g}, {med(g, 'median_share_tripod', 100):.0f} %" for g in groups]
        quick = sum(1 for r in mine if (r.get("median_evals_to_90_tripod") or np.inf) <= 3)
        lines.append(f"| `{opt}` | " + " | ".join(cells) + f" | {quick}/{len(mine)} |")
    return "\n".join(lines) + "\n"


def publish(name: str, target: Path, table: str | None = None) -> None:
    """Copy experiment ``name``'s summary (in ``target``) into docs/: its JSON, its figure, and its table
    (``table``, or the summary's Markdown table) between the markers of docs/benchmarks.md (a warning when
    the markers are missing)."""
    shutil.copyfile(target / "summary.json", ROOT / "docs" / "bench" / f"{name}.json")
    shutil.copyfile(target / "curves.png", ROOT / "docs" / "figures" / f"bench-{name}.png")
    begin, end = f"<!-- bench:{name}:start -->", f"<!-- bench:{name}:end -->"
    block = f"{begin}\n{table or (target / 'summary.md').read_text(encoding='utf-8')}{end}"
    if not _tables.replace_block(ROOT / "docs" / "benchmarks.md", begin, end, block):
        print(f"warning: docs/benchmarks.md has no {begin} markers; its table was not written", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
