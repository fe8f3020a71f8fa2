"""The ``gaitlab`` command line. Thin: parses options, builds configs, calls :mod:`gaitlab.core`.

Every error ends in one line on stderr; ``gaitlab --debug ...`` (or GAITLAB_DEBUG=1) shows the traceback
instead. Exit status:

* 0: done;
* 1: internal error (a bug in gaitlab itself);
* 2: user error: a bad option, file, run folder or plugin name, a missing engine, a budget exceeded;
* 3: worker processes died twice on the same batch (the run folder can be resumed);
* 4: a plugin raised, or returned a value of the wrong kind: ``<kind> '<name>' (package <dist>) raised
  <Type>: <message>`` (:mod:`gaitlab.core.faults`);
* 130: interrupted (Ctrl-C).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import traceback
import warnings

import click

from gaitlab import __version__
from gaitlab.core.errors import ConfigError, GaitlabError

EXIT_USAGE = 2


def _kv(ctx, param, value):
    """click callback: ``"a=1,b=x"`` -> dict, merged over repeated options."""
    from gaitlab.core.config import parse_kv

    out: dict = {}
    for item in value or ():
        out.update(parse_kv(item, f"option {param.opts[0]}"))
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gaitlab")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
def cli(debug: bool) -> None:
    """gaitlab: evolve and learn gaits for (damaged) legged robots on MuJoCo and PyBullet."""


def _console():
    from rich.console import Console

    return Console(highlight=False)


# ------------------------------------------------------------------------------------------- run
@cli.command()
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
@click.option("--controller", default=None, help="Gait controller (default: sincos; poses for qlearning).")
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
@click.option("--fidelity", default="reference", show_default=True, metavar="{reference,fast,draft}",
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
    from gaitlab.core.budget import DEFAULT_MAX_BATCH_TIME, DEFAULT_MAX_MEMORY, parse_bytes, parse_seconds
    from gaitlab.core.defects import parse_defect
    from gaitlab.core.runner import RunConfig, start_run

    if controller is None:
        from gaitlab.core.plugins import get_registry

        controller = get_registry().get("optimizer", optimizer).controller_name or "sincos"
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


@cli.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--quiet", is_flag=True, help="No per-generation lines.")
@click.option("--no-report", is_flag=True, help="Do not write the run report at the end (also: GAITLAB_NO_REPORT=1).")
@click.option("--generations", type=int, default=None,
              help="A new total of generations (extends a run, as if it had been started with it).")
@click.option("--max-memory", default=None, metavar="SIZE", help="Memory budget of a batch, for this resume only.")
@click.option("--max-batch-time", default=None, metavar="DURATION", help="Time budget of a batch, for this resume only.")
def resume(run_dir, quiet, no_report, generations, max_memory, max_batch_time):
    """Continue an interrupted run from its last checkpoint."""
    from gaitlab.core.budget import parse_bytes, parse_seconds
    from gaitlab.core.runner import RunConfig, resume_run
    from gaitlab.core.runstore import RunStore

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


@cli.command()
@click.argument("runs_dir", required=False, default="runs", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list.")
def runs(runs_dir, as_json):
    """List the runs in RUNS_DIR (default: runs): state (complete, interrupted, failed, running),
    generations and best score."""
    from gaitlab.core.runstore import list_runs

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


#: RunConfig dict fields -> the 'run' options that fill them (CLI keys override the file's keys).
_CONFIG_DICT_OPTIONS = {
    "backend_config": ("backend_opt", "timestep"),
    "optimizer_config": ("optimizer_opt", "pop_size", "init"),
    "controller_config": ("controller_opt",),
    "fitness_config": ("fitness_opt",),
    "executor_config": ("executor_opt", "address"),
}


def _with_config_file(path, cfg, ctx):
    """``cfg`` (built from the command line) laid over the RunConfig in the JSON file ``path``: a field
    comes from the command line only if one of its options was given there."""
    import dataclasses

    from click.core import ParameterSource

    from gaitlab.core.config import build_config, load_json_file

    data = load_json_file(path, "config file")
    if isinstance(data, dict) and isinstance(data.get("config"), dict) and "versions" in data:
        data = data["config"]  # a run folder's config.json
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r}: expected a JSON object, got {type(data).__name__}")
    given = {k for k in ctx.params if ctx.get_parameter_source(k) not in (ParameterSource.DEFAULT, None)}
    if "address" in given:
        given.add("executor")
    merged = dict(data)
    cli_values = cfg.to_dict()
    for f in dataclasses.fields(cfg):
        opts = _CONFIG_DICT_OPTIONS.get(f.name)
        if opts is None:
            if f.name in given:
                merged[f.name] = cli_values[f.name]
        elif given & set(opts):
            base = data.get(f.name, {})
            merged[f.name] = {**base, **cli_values[f.name]} if isinstance(base, dict) else cli_values[f.name]
    return build_config(type(cfg), merged, f"config file {str(path)!r}")


class _Pace:
    """Evaluations per second and the time left, from the records seen since the command started [s]."""

    def __init__(self, total: int):
        import time

        self.total, self.clock = total, time.perf_counter
        self.t0, self.first = self.clock(), None  # the first record seen: (generation, evaluations)

    def update(self, rec) -> tuple[float, float | None]:
        """(evaluations / s, seconds left or None) after ``rec``."""
        now = self.clock()
        if self.first is None:  # a resumed run starts counting at its first new generation
            self.first = (rec["generation"], rec["evaluations"])
        gens = rec["generation"] - self.first[0] + 1
        elapsed = max(now - self.t0, 1e-9)
        # a resumed run counts the evaluations after its first new generation (the total includes the old ones)
        evals = rec["evaluations"] if self.first[0] == 0 else rec["evaluations"] - self.first[1]
        rate = evals / elapsed
        left = self.total - rec["generation"] - 1
        return rate, (elapsed / gens * left if gens > 0 else None)


def _fmt_eta(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _with_progress(fn, total: int, quiet: bool):
    """Call ``fn(progress_callback, batch_progress_callback)``: a rich bar (generation, evaluations per
    second, best so far, ETA) on a terminal, plain lines with the same numbers otherwise. The batch callback
    reports the chunks of a generation too large to evaluate at once."""
    console = _console()
    pace = _Pace(total)

    def chunk_line(generation, done, n):
        return f"gen {generation + 1:>4}/{total}  episodes {done}/{n}"

    def line(rec, rate, eta):
        return (f"gen {rec['generation'] + 1:>4}/{total}  best {rec['best_score']:8.4f}  "
                f"mean {rec['mean_score']:8.4f}  best so far {rec['best_so_far']:8.4f}  "
                f"evals {rec['evaluations']:>6}  flipped {rec['flipped']}  unstable {rec.get('unstable', 0)}  "
                f"{rec['wall_s']:.2f} s  {rate:.1f} evals/s  ETA {_fmt_eta(eta)}")

    if quiet:
        return fn(None, None)
    if not console.is_terminal:
        def plain(rec):
            print(line(rec, *pace.update(rec)), flush=True)

        return fn(plain, lambda g, d, n: print(chunk_line(g, d, n), flush=True))
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("generation"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("ETA {task.fields[eta]}"), TextColumn("{task.fields[rate]}"),
                  TextColumn("{task.fields[best]}"), console=console) as bar:
        task = bar.add_task("run", total=total, best="", rate="", eta="-")

        def progress(rec):
            rate, eta = pace.update(rec)
            bar.console.print(line(rec, rate, eta))
            bar.update(task, completed=rec["generation"] + 1, best=f"best so far {rec['best_so_far']:.4f}",
                       rate=f"{rate:.1f} evals/s", eta=_fmt_eta(eta))

        def batches(generation, done, n):
            bar.update(task, best=chunk_line(generation, done, n))

        return fn(progress, batches)


# ------------------------------------------------------------------------------------------ eval
@cli.command("eval")
@click.argument("gait_file", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", default=None, help="Evaluate a controller preset instead of a gait file (e.g. tripod).")
@click.option("--controller", default="sincos", show_default=True, help="Controller of --preset.")
@click.option("--backend", default="mujoco", show_default=True, help="Physics backend.")
@click.option("--robot", default=None, help="Robot (default: the gait's, or hexapod).")
@click.option("--scenario", default=None, help="Damage scenario instead of the defects the gait was found for.")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...",
              help="A defect added to the gait's (or the scenario's) damage, repeatable.")
@click.option("--duration", type=float, default=None, help="Episode length [s] (default: the gait's, or 10).")
@click.option("--timestep", type=float, default=None, help="Physics timestep [s].")
@click.option("--fidelity", default="reference", show_default=True, metavar="{reference,fast,draft}",
              help="Backend fidelity profile (docs/performance.md); --timestep and --backend-opt go on top.")
@click.option("--backend-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Backend options.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def eval_cmd(gait_file, preset, controller, backend, robot, scenario, defects, duration, timestep, fidelity,
             backend_opt, as_json):
    """Score a saved gait (GAIT_FILE) or a preset on a backend and print its metrics."""
    from gaitlab.core.defects import damage_specs
    from gaitlab.core.episode import EpisodeSpec, build_episode
    from gaitlab.core.gait import Gait, check_params, load_gait
    from gaitlab.core.metrics import basic_metrics
    from gaitlab.core.plugins import get_registry

    if (gait_file is None) == (preset is None):
        raise click.UsageError("give either a GAIT_FILE or --preset NAME")
    registry = get_registry()
    if gait_file is not None:
        gait = load_gait(gait_file)
    else:
        gait = Gait(controller=controller, params=None)
    be_cfg = dict(backend_opt)
    if timestep is not None:
        be_cfg["timestep"] = timestep
    from gaitlab.core.fidelity import resolve_fidelity

    be_cfg = resolve_fidelity(registry.get("backend", backend), fidelity, be_cfg)
    dur = duration if duration is not None else gait.duration
    spec = EpisodeSpec(robot=robot or gait.robot, defects=tuple(damage_specs(gait.defects, scenario, defects)),
                       controller=gait.controller, controller_config=dict(gait.controller_config), backend=backend,
                       backend_config=be_cfg, duration=dur, control_dt=gait.control_dt)
    ep = build_episode(spec, registry)
    try:
        ctrl, damage, robot_spec = ep.controller, ep.defects, ep.robot
        if preset is not None:
            params = ctrl.preset(preset)
            source = f"preset {preset!r} of {ctrl.name!r}"
        else:
            params = check_params(gait, ctrl, where=f"gait file {gait_file!r}")
            source = f"gait file {gait_file}"
        result = ep.evaluator(params)
    finally:
        ep.close()
    out = {"source": source, "backend": backend, "controller": ctrl.name, "robot": robot_spec.name,
           "defects": damage.describe(), "duration_s": dur, "score": float(result.scores[0]),
           **basic_metrics(result.rollout, 0, mass=robot_spec.total_mass)}
    if as_json:
        click.echo(json.dumps(out))
        return
    from rich.table import Table

    table = Table(title=f"{source} on {backend}", show_header=False)
    for k, v in out.items():
        table.add_row(k, f"{v:.4f}" if isinstance(v, float) else ", ".join(f"{x:.2f}" for x in v)
                      if isinstance(v, list) else str(v))
    _console().print(table)


# --------------------------------------------------------------------------------------- plugins
@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list.")
def plugins(as_json):
    """List every registered component, the package that ships it, and whether it is usable."""
    from gaitlab.core.plugins import get_registry

    registry = get_registry()
    rows = []
    for spec in registry.all():
        ok, reason = spec.status()
        rows.append({"kind": spec.kind, "name": spec.name, "plugin": spec.plugin, "package": spec.package,
                     "usable": ok, "reason": reason, "description": spec.description})
    broken = [{"plugin": f.plugin, "package": f.package, "stage": f.stage, "error": f.error}
              for f in registry.failures]
    if as_json:
        click.echo(json.dumps({"components": rows, "failed_plugins": broken}))
        return
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="gaitlab components")
    for col in ("kind", "name", "package", "usable", "description"):
        table.add_column(col)
    for r in rows:
        usable = "[green]yes[/green]" if r["usable"] else f"[red]no[/red]: {escape(r['reason'])}"
        table.add_row(r["kind"], r["name"], f"{r['package']} ({r['plugin']})", usable, escape(r["description"]))
    console = _console()
    console.print(table)
    for f in broken:
        console.print(f"[red]plugin {escape(repr(f['plugin']))} ({escape(f['package'] or 'unknown package')}) "
                      f"failed at {f['stage']}[/red]: {escape(f['error'])}")


# ------------------------------------------------------------------------------------- scenarios
@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object.")
def scenarios(as_json):
    """List the named damage scenarios and scenario families."""
    from gaitlab.core.scenarios import scenarios as registered

    SCENARIOS, FAMILIES = registered()
    if as_json:
        click.echo(json.dumps({
            "scenarios": {n: {"description": s.description, "defects": list(s.defects)} for n, s in SCENARIOS.items()},
            "families": {n: [s.name for s in members] for n, members in FAMILIES.items()},
        }))
        return
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="damage scenarios (--scenario NAME)")
    table.add_column("name")
    table.add_column("description")
    table.add_column("defects")
    for s in SCENARIOS.values():
        table.add_row(s.name, escape(s.description), escape("; ".join(
            d["name"] + ":" + ",".join(f"{k}={v}" for k, v in d.items() if k != "name") for d in s.defects)) or "-")
    for name, members in FAMILIES.items():
        table.add_row(name, f"family of {len(members)}: " + ", ".join(m.name for m in members[:3]) + ", ...", "")
    _console().print(table)


# ------------------------------------------------------------------------ commands in other modules
# Each module defines one click command; import only click and the core at module level (engines and
# matplotlib inside the command), so 'gaitlab --help' stays fast. One line per module:
from gaitlab.reports.cli import validate; cli.add_command(validate)  # noqa: E402, E702, I001
from gaitlab.cli_tools import compare, gaits, plot; [cli.add_command(c) for c in (gaits, plot, compare)]  # noqa: E402, E702, I001
from gaitlab.cli_adapt import adapt, bench; [cli.add_command(c) for c in (adapt, bench)]  # noqa: E402, E702, I001
from gaitlab.cli_render import render, report, view; [cli.add_command(c) for c in (render, report, view)]  # noqa: E402, E702, I001
from gaitlab.cli_robot import inspect_cmd, robot_group; cli.add_command(robot_group); cli.add_command(inspect_cmd)  # noqa: E402, E702, I001


# ------------------------------------------------------------------------------------------ main
def _load_plugin_commands() -> None:
    """Let plugins add commands (``gaitlab_register_commands``); a failing plugin is skipped."""
    if os.environ.get("GAITLAB_NO_PLUGIN_COMMANDS"):
        return
    try:
        from gaitlab.core.plugins import call_lifecycle, get_plugin_manager

        pm, _ = get_plugin_manager()
        for err in call_lifecycle(pm, "gaitlab_register_commands", cli=cli):
            print(f"gaitlab: warning: {err}", file=sys.stderr)
    except Exception as exc:  # never let a plugin break the CLI
        print(f"gaitlab: warning: plugin commands not loaded: {exc}", file=sys.stderr)


class _StderrHandler(logging.Handler):
    """Records of the ``gaitlab`` logger as ``gaitlab: warning: ...`` lines on the current stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(f"gaitlab: {record.levelname.lower()}: {record.getMessage()}", file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never break a run
            self.handleError(record)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.warn`` from any code (plugins' hooks included): one prefixed line on stderr."""
    print(f"gaitlab: warning: {category.__name__}: {message}", file=sys.stderr)


def _setup_warnings() -> None:
    logger = logging.getLogger("gaitlab")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler(logging.WARNING))
    logger.propagate = False
    warnings.showwarning = _show_warning


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script: one-line errors, exit status 2 for user errors."""
    args = list(sys.argv[1:] if argv is None else argv)
    _setup_warnings()
    # --debug is an option of the group: only the words before the subcommand count
    head = args[: next((i for i, a in enumerate(args) if not a.startswith("-")), len(args))]
    debug = "--debug" in head or bool(os.environ.get("GAITLAB_DEBUG"))
    _load_plugin_commands()
    try:
        rv = cli.main(args=args, prog_name="gaitlab", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except click.exceptions.Abort:
        print("gaitlab: aborted", file=sys.stderr)
        return 130
    except click.ClickException as exc:
        if debug:
            traceback.print_exc()
        print(f"gaitlab: error: {exc.format_message()}", file=sys.stderr)
        return exc.exit_code
    except GaitlabError as exc:
        if debug:
            traceback.print_exc()
        print(f"gaitlab: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_USAGE)
    except KeyboardInterrupt:
        print("gaitlab: interrupted; the run folder holds the last finished generation "
              "('gaitlab resume RUN_DIR' continues it)", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        print(f"gaitlab: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return 1


__all__ = ["ConfigError", "cli", "main"]

if __name__ == "__main__":
    sys.exit(main())
