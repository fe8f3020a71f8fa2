"""CLI commands ``adapt`` (recover a damaged robot from a map) and ``bench adapt`` (registered in gaitlab/cli/app.py)."""

from __future__ import annotations

import contextlib
import json

import click


@contextlib.contextmanager
def _episode_bar(console, total: int | None = None):
    """A progress bar of episodes on ``console`` -> yields callable({"done", "total", "damage"}); on a log file
    (not a terminal) it also prints one line a batch."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("episodes", total=total)

        def progress(rec):
            bar.update(task, completed=rec["done"], total=rec["total"], description=rec["damage"])
            if not console.is_terminal:  # a log file: one line a batch
                console.print(f"{rec['damage']}: {rec['done']}/{rec['total']} episodes", highlight=False)

        yield progress


def _warn_map_versions(map_path: str) -> None:
    """One line on stderr where the installed engines differ from those the map records it was made with
    (its ``__meta__`` ``versions``), for the engines its scores were made on (and numpy); a map that records
    none is not compared."""
    from gaitlab.engine.versions import scoring_dists, version_warning
    from gaitlab.optimizers.maps import load_map, resolve_map_path

    path = resolve_map_path(map_path or None)
    bmap = load_map(path)
    line = version_warning(bmap.versions, f"map {path.name}", dists=scoring_dists(bmap.engines))
    if line:
        click.echo(line, err=True)


def _record_versions(out) -> dict:
    """Add the installed engine versions to a bench folder's ``summary.json`` (``versions``)."""
    from pathlib import Path

    from gaitlab.engine.versions import engine_versions

    f = Path(out) / "summary.json"
    data = json.loads(f.read_text())
    data.setdefault("versions", engine_versions())
    f.write_text(json.dumps(data, indent=1) + "\n")
    return data["versions"]


def _split(values) -> list[str]:
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


@click.command()
@click.option("--scenario", required=True, help="The damage (see 'gaitlab scenarios').")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...", help="Extra defects (repeatable).")
@click.option("--map", "map_path", default="", help="Map file, map-elites run folder or the name of a shipped map (default: hexapod-sincos-grown).")
@click.option("--trials", type=click.IntRange(min=1), default=20, show_default=True, help="Trial budget.")
@click.option("--backend", default=None, help="Backend of the trials (default: the map's).")
@click.option("--duration", type=float, default=None, help="Trial length [s] (default: the map's episode length).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--ite-opt", multiple=True, metavar="K=V,...", help="IT&E options: alpha, kappa, length_scale, ...")
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Run folder (default: runs/<time>_...).")
@click.option("--gait-out", type=click.Path(dir_okay=False), default=None,
              help="Also write the recovered gait here (it is always in the run folder as best_gait.json).")
def adapt(scenario, defects, map_path, trials, backend, duration, seed, ite_opt, out, gait_out):
    """Recover a damaged robot in a few trials with Intelligent Trial and Error on a behaviour map.

    Each trial plays the map cell whose upper confidence bound is highest and prints its descriptor,
    the performance the GP predicted and the score measured; the search stops at 90 % of the best
    prediction or after --trials. The recovered gait can be checked on the other engine with
    'gaitlab validate RUN/best_gait.json'.
    """
    import shutil

    from rich.console import Console

    from gaitlab.api.config import parse_kv
    from gaitlab.engine.damage import parse_defect
    from gaitlab.optimizers.maps import load_map, map_label
    from gaitlab.runs.lifecycle import start_run
    from gaitlab.studies.adapt import map_run_config

    bmap = load_map(map_path or None)
    _warn_map_versions(map_path)
    opts = {}
    for item in ite_opt:
        opts.update(parse_kv(item, "--ite-opt"))
    cfg = map_run_config(bmap, scenario, trials, seed, backend, duration, tuple(parse_defect(d) for d in defects), opts,
                         name=f"adapt-{scenario}-s{seed}")
    console = Console(soft_wrap=True)
    console.print(f"map {map_label(bmap.source)}: {bmap.size} gaits in {bmap.cells} cells ({100 * bmap.coverage:.1f} %), "
                  f"best {bmap.objectives.max():.3f} in {bmap.duration:g} s on the intact robot")

    def progress(rec):
        if rec.get("left_out"):
            console.print(f"priors: left out {len(rec['left_out'])} training damage(s) sharing a defect with the "
                          f"run's: {', '.join(rec['left_out'])}", highlight=False)
        prior = f"  prior {rec['prior']}" if rec.get("prior") else ""
        console.print(f"trial {rec['generation'] + 1:>3}  cell {rec.get('cell')}  descriptor {rec.get('descriptor')}  "
                      f"predicted {rec.get('predicted', float('nan')):7.3f}  measured {rec['best_score']:7.3f}  "
                      f"best {rec['best_so_far']:7.3f}{prior}  ({rec['wall_s']:.2f} s)", highlight=False)

    result = start_run(cfg, out=out, progress=progress)
    console.print(f"recovered: {result.best_score:.3f} after {result.evaluations} trial(s) "
                  f"({result.stop_reason}); gait: {result.path / 'best_gait.json'}")
    if gait_out:
        from pathlib import Path

        Path(gait_out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(result.path / "best_gait.json", gait_out)
        console.print(f"gait copied to {gait_out}", highlight=False)


@click.group()
def bench():
    """Benchmarks that run many runs and write tables and plots."""


@bench.command("adapt")
@click.option("--scenarios", multiple=True, default=("S1,S2,S3,S4",), show_default=True,
              help="Scenarios (comma-separated; a family such as all-leg-loss expands).")
@click.option("--optimizers", multiple=True, default=("ite",), show_default=True,
              help="Optimizers NAME[:k=v] (comma-separated between optimizers; use ';' inside options).")
@click.option("--seeds", type=click.IntRange(min=1), default=10, show_default=True, help="Seeds 0..N-1.")
@click.option("--budget", type=click.IntRange(min=1), default=20, show_default=True, help="Evaluations per run.")
@click.option("--map", "map_path", default="", help="Map for ite (default: the shipped map).")
@click.option("--backend", default="mujoco", show_default=True)
@click.option("--fidelity", default="reference", show_default=True, metavar="{reference,fast,draft,fine}",
              help="Backend fidelity profile of the trials and references (docs/performance.md; fine: MuJoCo at "
                   "1 ms).")
@click.option("--duration", type=float, default=None,
              help="Episode length [s] (default: 10 for the study's scenarios, the map's otherwise).")
@click.option("--noise", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Servo-command noise std [rad], seeded per run, so that seeds differ for deterministic searches.")
@click.option("--out", type=click.Path(file_okay=False), default="bench-adapt", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--no-report", is_flag=True,
              help="Do not write each run's report (linked from summary.md; also: GAITLAB_NO_REPORT=1).")
def bench_adapt(scenarios, optimizers, seeds, budget, map_path, backend, fidelity, duration, noise, out, as_json,
                no_report):
    """Recovery benchmark: each scenario x optimizer x seed as a run folder (resumable), then medians.

    Writes OUT/summary.json, OUT/summary.md (each run's report linked) and OUT/curves.png (median and
    interquartile range of the best so far over seeds).
    """
    from pathlib import Path

    from gaitlab.cli.options import run_reports
    from gaitlab.cli.progress import study_progress
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.maps import load_map
    from gaitlab.studies.adapt import plot_bench, run_bench

    names = [s.name for item in _split(scenarios) for s in expand(item)]
    opts = [o.replace(";", ",") for o in _split(optimizers)]
    bmap = load_map(map_path or None)
    _warn_map_versions(map_path)

    with study_progress(len(names) * len(opts) * seeds, err=as_json) as note:
        def progress(rec):
            note(f"[{rec['done']}/{rec['total']}] {rec['scenario']} {rec['optimizer']} seed {rec['seed']}: "
                 f"final {rec['final']:.3f} ({100 * rec['share']:.0f} % of {rec['reference']}), "
                 f"evals to 90 % {rec['evals_to_90']}")

        summary = run_bench(names, opts, list(range(seeds)), budget, out, bmap, backend, duration, noise, progress,
                            run_report=run_reports(no_report), fidelity=fidelity)
    summary = {**summary, "versions": _record_versions(out)}
    try:
        plot_bench(summary["rows"], Path(out) / "curves.png")
    except ImportError:
        click.echo("matplotlib is not installed: no curves.png (pip install 'gaitlab[plots]')", err=True)
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo((Path(out) / "summary.md").read_text())


@bench.command("transfer")
@click.option("--scenarios", multiple=True, default=("study-heavy",), show_default=True,
              help="Scenarios (comma-separated; a family such as all-leg-loss expands).")
@click.option("--modes", multiple=True, default=None,
              help="Training modes: mujoco, pybullet, drake (one engine), both (min over MuJoCo and PyBullet), "
                   "all (min over the three), randomized (MuJoCo) [default: mujoco, pybullet, drake where "
                   "installed, both, randomized].")
@click.option("--seeds", type=click.IntRange(min=1), default=10, show_default=True, help="Seeds 0..N-1.")
@click.option("--generations", type=click.IntRange(min=1), default=40, show_default=True,
              help="GA generations of 8 gaits (40: 320 gaits per engine).")
@click.option("--init", type=click.Choice(["random", "tripod"]), default="random", show_default=True)
@click.option("--duration", type=float, default=10.0, show_default=True, help="Episode length [s].")
@click.option("--out", type=click.Path(file_okay=False), default="bench-transfer", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--no-report", is_flag=True,
              help="Do not write each run's report (linked from transfer.md; also: GAITLAB_NO_REPORT=1).")
def bench_transfer(scenarios, modes, seeds, generations, init, duration, out, as_json, no_report):
    """Transfer benchmark: gaits evolved on MuJoCo, PyBullet, Drake, several engines at once, or under
    randomised physics, each played on every installed engine (every run a resumable run folder).

    Writes OUT/summary.json, OUT/transfer.md (with the evolved-on x played-on matrix and each run's report
    linked) and OUT/transfer.png
    (own-engine against other-engine score).
    """
    from pathlib import Path

    from gaitlab.cli.options import run_reports
    from gaitlab.cli.progress import study_progress
    from gaitlab.engine.scenarios import expand
    from gaitlab.studies.transfer import default_modes, run_transfer

    names = [s.name for item in _split(scenarios) for s in expand(item)]

    chosen = _split(modes) if modes else default_modes()
    with study_progress(len(names) * len(chosen) * seeds, err=as_json) as note:
        def progress(row):
            scores = ", ".join(f"{e} {p['score']:.3f} m" for e, p in row["played"].items())
            ratio = "-" if row["transfer_ratio"] is None else f"{100 * row['transfer_ratio']:.0f} %"
            note(f"{row['scenario']} {row['mode']} seed {row['seed']}: {scores}, transfer {ratio} "
                 f"({row['wall_s']:.0f} s)")

        summary = run_transfer(names, chosen, list(range(seeds)), generations, out, init, duration, progress,
                               run_report=run_reports(no_report))
    summary = {**summary, "versions": _record_versions(out)}
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo((Path(out) / "transfer.md").read_text())


@click.group()
def priors():
    """Damage-aware priors for IT&E: a map's elites scored under training damages (``ite:priors=FILE``)."""


@priors.command("build")
@click.option("--map", "map_path", default="", help="Map file, run folder or shipped map's name (default: the shipped default).")
@click.option("--train", "train", multiple=True, default=("prior-training",), show_default=True,
              help="Training damages: scenarios or families (comma-separated, repeatable). Keep them disjoint "
                   "from the damages you test: a run on one of them is refused, unless ite runs with "
                   "leave_out=true (it then drops those that share a defect with its own).")
@click.option("--top", type=click.IntRange(min=1), default=2000, show_default=True,
              help="How many of the map's best elites to score (the candidates of IT&E with these priors).")
@click.option("--backend", default="mujoco", show_default=True, help="Engine the damages are played on.")
@click.option("--fidelity", default="fine", show_default=True,
              help="Its fidelity profile (fine: MuJoCo at 1 ms). draft (5 ms) is about five times faster for lost "
                   "legs; MuJoCo integrates a shortened leg in sub-steps at any step (docs/robot.md), so draft "
                   "gains little there. A build whose episodes diverge is refused.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The prior-set file to write (.npz).")
def priors_build(map_path, train, top, backend, fidelity, out):
    """Score the map's best elites under each training damage and write a prior set.

    The scores of each finished damage are kept in OUT.partial.npz: a build interrupted and started again with
    the same options goes on from the next damage."""
    from pathlib import Path

    from rich.console import Console

    from gaitlab.optimizers.maps import load_map, map_label
    from gaitlab.studies.priors import build_priors, describe, training_damages, write_priors_file

    bmap = load_map(map_path or None)
    damages = training_damages(_split(train))
    console = Console(soft_wrap=True)
    console.print(f"map {map_label(bmap.source)}: {min(top, bmap.size)} of {bmap.size} elites x {len(damages)} training damages "
                  f"on {backend} at {fidelity}", highlight=False)
    with _episode_bar(console, min(top, bmap.size) * len(damages)) as progress:
        partial = Path(f"{out}.partial.npz")
        ps = build_priors(bmap, damages, top, backend, fidelity, progress, partial=partial)
    path = write_priors_file(ps, out)
    partial.unlink(missing_ok=True)
    for label, row in describe(ps, bmap).items():
        console.print(f"{label:<18} keeps a median {100 * row['median_share']:5.1f} % of the intact score, best "
                      f"{row['best']:.3f} m, rank correlation with intact {row['spearman_intact']:+.2f}", highlight=False)
    console.print(f"prior set: {path}", highlight=False)


@priors.command("descriptors")
@click.argument("prior_set")
@click.option("--map", "map_path", default="", help="The map the prior set was made for (default: the shipped default).")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The prior-set file to write (.npz).")
def priors_descriptors(prior_set, map_path, out):
    """Add to PRIOR_SET the behaviour descriptor of each of its elites and specialists under each training damage
    (``ite:descriptor_sd`` judges the repertoires by them).

    Every candidate is played again under each damage on the engines of its scores, with the same engine versions;
    a replayed score that differs from the record is refused. Each finished damage is kept in OUT.partial.npz.*:
    started again, the command goes on from the next one. A prior set made by 'gaitlab priors build' (and
    'priors evolve' from it) holds its descriptors already."""
    from pathlib import Path

    from rich.console import Console

    from gaitlab.optimizers.maps import load_map
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import write_priors_file
    from gaitlab.studies.specialists import add_descriptors

    bmap, ps = load_map(map_path or None), load_priors(prior_set)
    console = Console(soft_wrap=True)
    n = len(ps.rows) + ps.n_gaits
    console.print(f"prior set {Path(ps.source).name}: {n} gaits x {len(ps.labels)} training damages", highlight=False)
    with _episode_bar(console, n * len(ps.labels)) as progress:
        partial = Path(f"{out}.partial.npz")
        described = add_descriptors(bmap, ps, progress, partial=partial)
    path = write_priors_file(described, out)
    for g in range(2):
        Path(f"{partial}.{g}").unlink(missing_ok=True)
    console.print(f"prior set with descriptors {described.damaged_measures.shape}: {path}", highlight=False)


@priors.command("merge")
@click.argument("prior_sets", nargs=-1, required=True)
@click.option("--map", "map_path", default="", help="The map the prior sets were made for (default: the shipped default).")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The prior-set file to write (.npz).")
def priors_merge(prior_sets, map_path, out):
    """Merge PRIOR_SETS (two or more, made for the same map over the same elites) into one: every training damage
    and every specialist of each.

    Each set's specialists are played under the other sets' damages on the engines of their scores, with the same
    engine versions. Each finished damage is kept in OUT.partial.npz.*: started again, the command goes on from
    the next one."""
    from pathlib import Path

    from rich.console import Console

    from gaitlab.optimizers.maps import load_map
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.merge import check_mergeable, merge_priors
    from gaitlab.studies.priors import write_priors_file

    bmap, sets = load_map(map_path or None), [load_priors(p) for p in prior_sets]
    check_mergeable(bmap, sets)
    console = Console(soft_wrap=True)
    with _episode_bar(console) as progress:
        partial = Path(f"{out}.partial.npz")
        merged = merge_priors(bmap, sets, progress, partial=partial)
    path = write_priors_file(merged, out)
    for i in range(len(sets)):
        Path(f"{partial}.{i}").unlink(missing_ok=True)
    console.print(f"merged prior set: {len(merged.labels)} training damages, {len(merged.rows)} elites and "
                  f"{merged.n_gaits} specialists: {path}", highlight=False)


@priors.command("robust")
@click.argument("prior_set")
@click.option("--map", "map_path", default="", help="The map the prior set was made for (default: the shipped default).")
@click.option("--std", type=click.FloatRange(min=0.0, min_open=True, max=1.0), default=0.02, show_default=True,
              help="Standard deviation of each servo's fixed offset [rad] (the 'noise' defect).")
@click.option("--repeats", type=click.IntRange(min=1), default=5, show_default=True,
              help="Servo offsets each specialist is played with under each damage.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The prior-set file to write (.npz).")
def priors_robust(prior_set, map_path, std, repeats, out):
    """Score PRIOR_SET's specialists by their mean over REPEATS fixed servo offsets under each training damage: a
    specialist that walks only at the exact joint angles it was evolved with is rated as it walks on real servos.

    The map's elites keep their scores. Each finished damage and offset is kept in OUT.partial.npz: started again,
    the command goes on from the next one."""
    from pathlib import Path

    from rich.console import Console

    from gaitlab.optimizers.maps import load_map
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import write_priors_file
    from gaitlab.studies.robust import robust_specialists

    bmap, ps = load_map(map_path or None), load_priors(prior_set)
    console = Console(soft_wrap=True)
    with _episode_bar(console, ps.n_gaits * len(ps.labels) * repeats) as progress:
        partial = Path(f"{out}.partial.npz")
        robust = robust_specialists(bmap, ps, std, repeats, progress, partial=partial)
    path = write_priors_file(robust, out)
    partial.unlink(missing_ok=True)
    m = len(ps.rows)
    for e, k in enumerate(ps.gait_damages):
        console.print(f"{ps.labels[k]:<18} specialist {ps.objectives[k, m + e]:6.3f} m there, "
                      f"{robust.objectives[k, m + e]:6.3f} m over {repeats} servo offsets", highlight=False)
    console.print(f"prior set: {path}", highlight=False)


@priors.command("evolve")
@click.argument("prior_set")
@click.option("--map", "map_path", default="", help="The map the prior set was made for (default: the shipped default).")
@click.option("--generations", type=click.IntRange(min=1), default=150, show_default=True,
              help="Generations of each damage's search (pop children each).")
@click.option("--top", type=click.IntRange(min=1), default=16, show_default=True,
              help="The elites each search starts from: the prior set's best under that damage (a multiple of --pop).")
@click.option("--pop", type=click.IntRange(min=1), default=8, show_default=True, help="Parents of each search.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every search.")
@click.option("--mirror/--no-mirror", default=False, show_default=True,
              help="Also add each specialist's mirror image as a specialist of the mirror damage (where that is a "
                   "training damage too).")
@click.option("--backend", default="",
              help="Engine entries of the searches and of the specialists' damaged scores, each gait at its worst "
                   "over them (e.g. mujoco@fine,pybullet; default: the prior set's engine).")
@click.option("--score-backend", default="",
              help="Engine entries of the specialists' damaged scores alone, at their worst (default: --backend's).")
@click.option("--work", type=click.Path(file_okay=False), required=True,
              help="Folder of the searches' run folders: started again, the build goes on from where it stopped.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The prior-set file to write (.npz).")
def priors_evolve(prior_set, map_path, generations, top, pop, seed, mirror, backend, score_backend, work, out):
    """Add specialists to PRIOR_SET: for each training damage, the best gait of a map-ga search on that damage
    from the prior set's best elites there, scored under every training damage and intact.

    The searches see only the prior set's training damages; ``ite:priors=OUT`` then searches the map's elites
    and the specialists together."""
    from pathlib import Path

    from rich.console import Console

    from gaitlab.optimizers.maps import load_map, map_label
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import write_priors_file
    from gaitlab.studies.specialists import evolve_specialists

    bmap, ps = load_map(map_path or None), load_priors(prior_set)
    console = Console(soft_wrap=True)
    console.print(f"map {map_label(bmap.source)}, prior set {Path(ps.source).name}: {len(ps.labels)} searches of "
                  f"{generations} x {pop} episodes on {backend or ps.backend}", highlight=False)

    def progress(rec):
        console.print(f"{rec['damage']}: searched ({rec['done']}/{rec['total']})", highlight=False)

    evolved = evolve_specialists(bmap, ps, work, generations, top, pop, seed, progress, mirror=mirror,
                                 backend=backend or None, score_backend=score_backend or None)
    path = write_priors_file(evolved, out)
    m = len(evolved.rows)
    for e, (k, src) in enumerate(zip(evolved.gait_damages, evolved.gait_sources)):
        what = "specialist" if e < len(evolved.labels) else f"image of {evolved.labels[src]}'s"  # searches first
        console.print(f"{evolved.labels[k]:<18} {what} {evolved.objectives[k, m + e]:6.3f} m there (the map's best "
                      f"{evolved.objectives[k, :m].max():6.3f} m), intact {evolved.gait_intact[e]:6.3f} m", highlight=False)
    console.print(f"prior set: {path}", highlight=False)
