"""Commands ``run``, ``resume`` and ``runs``: start, continue and list run folders."""

from __future__ import annotations

import json
import os
import sys

import click

from gaitlab.cli.options import _kv, _with_config_file
from gaitlab.cli.progress import _console, _with_progress


@click.command()
@click.option("--backend", default="mujoco", show_default=True,
              help="Physics backend (see 'gaitlab plugins'), or several: 'mujoco,pybullet' scores every gait on each.")
@click.option("--aggregate", default="min", show_default=True, metavar="{min,mean,max,quantile:Q}",
              help="How a gait's scores on several backends / physics draws combine into the one optimized.")
@click.option("--randomize", multiple=True, callback=_kv, metavar="NAME=LO:HI,...",
              help="Randomised physics: ranges of friction, gain, torque, mass (multipliers), latency, timestep [s]; "
                   "each gait is scored on --draws draws, fixed by the seed.")
@click.option("--draws", type=click.IntRange(min=1), default=None,
              help="Physics draws per backend with --randomize (default 4).")
@click.option("--optimizer", default="ga", show_default=True, help="Optimizer.")
@click.option("--controller", default=None,
              help="Gait controller (default: the optimizer's own, e.g. poses for qlearning; else sincos on the "
                   "parametric robots, sine on any other robot).")
@click.option("--fitness", default="distance", show_default=True, help="Fitness function.")
@click.option("--robot", default="hexapod", show_default=True,
              help="Robot: hexapod, quadruped, octopod (sizes as NAME:tibia=0.1,...), or a model file (.xml, .urdf).")
@click.option("--scenario", default="intact", show_default=True, help="Named damage scenario (see 'gaitlab scenarios').")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...",
              help="A defect, repeatable (e.g. lock-joint:leg=0,joint=tibia,angle=0.3).")
@click.option("--measure", "measures", multiple=True, metavar="NAME[:K=V,...]",
              help="Behaviour measures recorded with every evaluation (repeatable; see 'gaitlab plugins').")
@click.option("--generations", type=int, default=30, show_default=True, help="Generations to run.")
@click.option("--pop-size", type=int, default=None, help="Population size (optimizer option pop_size; GA: 8).")
@click.option("--init", "init", type=click.Choice(["tripod", "random"]), default=None,
              help="Initial population (optimizer option init; GA default: tripod).")
@click.option("--seed", type=int, default=0, show_default=True, help="Master seed; fixes the run.")
@click.option("--duration", type=float, default=10.0, show_default=True, help="Episode length t_max [s].")
@click.option("--control-dt", type=float, default=0.01, show_default=True, help="Control period [s].")
@click.option("--timestep", type=float, default=None, help="Physics timestep [s] (backend default: 0.002).")
@click.option("--fidelity", default="reference", show_default=True, metavar="{reference,fast,draft,fine}",
              help="Backend fidelity profile of the search (docs/performance.md); a run at 'fast' or 'draft' "
                   "re-scores its top gaits at 'reference' when it ends. --timestep and --backend-opt go on top.")
@click.option("--early-stop/--no-early-stop", default=False, show_default=True,
              help="Stop episodes once the robot flipped (their score is decided: -10); same scores, less time.")
@click.option("--score-cache/--no-score-cache", default=True, show_default=True,
              help="Play a gait already scored in this run (same episode length) only once: same results, less "
                   "time (a GA's kept parents).")
@click.option("--backend-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Backend options.")
@click.option("--optimizer-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Optimizer options.")
@click.option("--controller-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Controller options.")
@click.option("--fitness-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Fitness options.")
@click.option("--executor", default="auto", show_default=True, metavar="{serial,threads,processes,dask}",
              help="Where episodes run; auto: MuJoCo's batched threads, PyBullet's worker processes.")
@click.option("--workers", type=click.IntRange(min=0), default=0, show_default=True,
              help="Threads or worker processes; 0: one per core.")
@click.option("--address", default=None, metavar="tcp://HOST:PORT",
              help="Dask scheduler (implies --executor dask; without it dask starts a LocalCluster).")
@click.option("--executor-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Executor options.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Run folder to create (default: runs/<timestamp>_<name>).")
@click.option("--runs-dir", type=click.Path(file_okay=False), default="runs", show_default=True,
              help="Parent of the default run folder.")
@click.option("--name", default="", help="Label of the run folder.")
@click.option("--quiet", is_flag=True, help="No per-generation lines.")
@click.option("--no-report", is_flag=True,
              help="Do not write the run report (report.html, report.md) at the end (also: GAITLAB_NO_REPORT=1).")
@click.option("--max-memory", default=None, metavar="SIZE",
              help="Memory budget of a generation's batch (e.g. 4GB, 512MB; default 4GB): larger populations are "
                   "evaluated in chunks, an episode that cannot fit is refused before anything is built.")
@click.option("--max-batch-time", default=None, metavar="DURATION",
              help="Time budget of a generation's batch (e.g. 1h, 30min; default 1h), estimated before the run starts.")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None, metavar="FILE.json",
              help="Start from a RunConfig JSON object (or a run folder's config.json); options given here "
                   "override its fields, and '-opt' options its option keys.")
def run(backend, aggregate, randomize, draws, optimizer, controller, fitness, robot, scenario, defects, measures, generations, pop_size, init, seed,
        duration,
        control_dt, timestep, fidelity, early_stop, score_cache, backend_opt, optimizer_opt, controller_opt, fitness_opt, executor,
        workers, address, executor_opt, out, runs_dir, name, quiet, no_report, max_memory, max_batch_time,
        config_file):
    """Run an optimizer on a backend and write a run folder (config, metrics, checkpoint, best gait)."""
    from gaitlab.engine.budget import DEFAULT_MAX_BATCH_TIME, DEFAULT_MAX_MEMORY, parse_bytes, parse_seconds
    from gaitlab.engine.damage import parse_defect
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    if controller is None:
        controller = _default_controller(optimizer, robot)
    opt_cfg = dict(optimizer_opt)
    if pop_size is not None:
        opt_cfg["pop_size"] = pop_size
    if init is not None:
        opt_cfg["init"] = init
    be_cfg = dict(backend_opt)
    if timestep is not None:
        be_cfg["timestep"] = timestep
    ex_cfg = dict(executor_opt)
    if address is not None:
        ex_cfg["address"] = address
        executor = "dask" if executor == "auto" else executor
    cfg = RunConfig(backend=backend, backend_config=be_cfg, controller=controller, controller_config=controller_opt,
                    optimizer=optimizer, optimizer_config=opt_cfg, fitness=fitness, fitness_config=fitness_opt,
                    robot=robot, scenario=scenario, defects=tuple(parse_defect(d) for d in defects),
                    generations=generations, seed=seed, duration=duration, control_dt=control_dt, name=name,
                    executor=executor, workers=workers, executor_config=ex_cfg, measures=tuple(measures),
                    fidelity=fidelity, early_stop=early_stop, score_cache=score_cache, aggregate=aggregate, randomize=dict(randomize),
                    draws=(draws or 4) if randomize else (draws or 1),
                    max_memory=DEFAULT_MAX_MEMORY if max_memory is None else parse_bytes(max_memory),
                    max_batch_time=(DEFAULT_MAX_BATCH_TIME if max_batch_time is None
                                    else parse_seconds(max_batch_time)))
    if config_file is not None:
        cfg = _with_config_file(config_file, cfg, click.get_current_context())
    result = _with_progress(lambda progress, batches: start_run(cfg, out=out, runs_dir=runs_dir, progress=progress,
                                                                batch_progress=batches),
                            cfg.generations, quiet)
    _console().print(f"best score {result.best_score:.4f}{_at_reference(result, cfg)} after {result.generations} "
                     f"generations ({result.evaluations} evaluations); run folder: {result.path}")
    _end_of_run_report(result.path, no_report)


def _at_reference(result, cfg) -> str:
    """' at fast (1.2345 at reference)' for a run searched at another fidelity, else ''."""
    if result.reference_score is None:
        return ""
    return f" at {cfg.fidelity} ({result.reference_score:.4f} re-scored at reference)"


def _end_of_run_report(path, no_report: bool) -> None:
    """The run report at the end of 'run' / 'resume', unless --no-report or GAITLAB_NO_REPORT=1; a report
    that cannot be made is a warning (the run itself is complete)."""
    if no_report or os.environ.get("GAITLAB_NO_REPORT", "") not in ("", "0"):
        return
    from gaitlab.reports.run_report import report_or_warning

    page, why = report_or_warning(path)
    if page is not None:
        _console().print(f"report: {page}")
    else:
        print(f"gaitlab: warning: {why}", file=sys.stderr)


@click.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--quiet", is_flag=True, help="No per-generation lines.")
@click.option("--no-report", is_flag=True, help="Do not write the run report at the end (also: GAITLAB_NO_REPORT=1).")
@click.option("--generations", type=int, default=None,
              help="A new total of generations (extends a run, as if it had been started with it).")
@click.option("--max-memory", default=None, metavar="SIZE", help="Memory budget of a batch, for this resume only.")
@click.option("--max-batch-time", default=None, metavar="DURATION", help="Time budget of a batch, for this resume only.")
def resume(run_dir, quiet, no_report, generations, max_memory, max_batch_time):
    """Continue an interrupted run from its last checkpoint."""
    from gaitlab.engine.budget import parse_bytes, parse_seconds
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import resume_run
    from gaitlab.runs.store import RunStore

    cfg = RunConfig.from_dict(RunStore(run_dir).read_config())
    budgets = {"max_memory": None if max_memory is None else parse_bytes(max_memory),
               "max_batch_time": None if max_batch_time is None else parse_seconds(max_batch_time)}
    result = _with_progress(lambda progress, batches: resume_run(run_dir, progress=progress, batch_progress=batches,
                                                                 generations=generations, **budgets),
                            generations or cfg.generations, quiet)
    if result.already_complete:
        _console().print(f"run {str(result.path)!r} is already complete ({result.generations} generations, "
                         f"stopped by {result.stop_reason}); best score {result.best_score:.4f}; nothing to resume")
        return
    _console().print(f"best score {result.best_score:.4f} after {result.generations} generations; "
                     f"run folder: {result.path}")
    _end_of_run_report(result.path, no_report)


@click.command()
@click.argument("runs_dir", required=False, default="runs", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list.")
def runs(runs_dir, as_json):
    """List the runs in RUNS_DIR (default: runs): state (complete, interrupted, failed, running),
    generations and best score."""
    from gaitlab.runs.store import list_runs

    rows = list_runs(runs_dir)
    if as_json:
        click.echo(json.dumps(rows))
        return
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"runs in {escape(str(runs_dir))}")
    for col in ("run", "state", "generations", "best score", "optimizer", "backend"):
        table.add_column(col)
    for r in rows:
        gens = f"{r['generations']}/{r['total']}" if r["total"] is not None else str(r["generations"])
        best = "-" if r["best_score"] is None else f"{r['best_score']:.4f}"
        table.add_row(escape(os.path.basename(r["run"])), r["state"], gens, best, escape(r["optimizer"]),
                      escape(r["backend"]))
    _console().print(table)


def _default_controller(optimizer: str, robot: str) -> str:
    """The controller of a run given no ``--controller``: the one the optimizer's vectors belong to, else
    ``sincos`` for a robot whose legs are the parametric coxa-femur-tibia chain, else ``sine`` (one sine per
    joint, started from a phase pattern of the detected legs: it drives any legged robot, imported too)."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.robots import default_controller

    registry = get_registry()
    own = registry.get("optimizer", optimizer).controller_name
    if own:
        return own
    return default_controller(robot, registry)
