"""CLI commands ``gaits``, ``plot`` and ``compare`` (registered in gaitlab/cli/app.py). Heavy imports stay inside."""

from __future__ import annotations

import json

import click


@click.command()
@click.option("--robot", default="hexapod", show_default=True, help="Robot the presets are built for.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object.")
def gaits(robot, as_json):
    """List the preset gaits of every controller ('gaitlab eval --preset NAME --controller C')."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.robots import build_robot

    registry = get_registry()
    spec = build_robot(robot)
    rows = []
    for name in registry.names("controller"):
        try:
            ctrl = registry.get("controller", name)(spec)
        except Exception as exc:  # a broken plugin must not hide the others
            rows.append({"controller": name, "presets": [], "params": None, "error": str(exc)})
            continue
        rows.append({"controller": name, "presets": sorted(ctrl.presets()), "params": ctrl.space.size})
    if as_json:
        click.echo(json.dumps(rows))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"preset gaits for {robot}")
    for col in ("controller", "parameters", "presets"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["controller"], str(r["params"] or "-"), ", ".join(r["presets"]) or r.get("error", "-"))
    Console().print(table)


@click.group()
def plot():
    """Figures: a gait's joint trajectories and gait diagram, a run's learning curve, a behaviour map."""


@plot.command("map")
@click.argument("map_path", required=False, default="")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="PNG file to write.")
def plot_map(map_path, out):
    """A behaviour-performance map (a map file, a map-elites run folder or a shipped map's name; default:
    the shipped map): coverage and QD score against evaluations, and the best elite over pairs of duty
    factors."""
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.maps import load_map
    from gaitlab.reports.plots import map_figure

    bmap = load_map(map_path or None)
    legs = build_robot(bmap.robot).leg_names if bmap.measure == "duty-factor" else ()
    fig = map_figure(bmap, title=f"{bmap.robot} {bmap.controller} map, {bmap.duration:g} s episodes", labels=legs)
    fig.savefig(out, dpi=100)
    click.echo(out)


@plot.command("gait")
@click.argument("gait_file", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", default=None, help="Plot a controller preset instead of a gait file.")
@click.option("--controller", default=None,
              help="Controller of --preset (default: sincos on the parametric robots, sine on any other).")
@click.option("--backend", default="mujoco", show_default=True, help="Engine that plays the gait.")
@click.option("--robot", default=None, help="Robot (default: the gait's, or hexapod).")
@click.option("--scenario", default=None, help="Damage scenario (default: the gait's own defects).")
@click.option("--duration", type=float, default=None, help="Episode length [s].")
@click.option("--window", type=float, default=4.0, show_default=True, help="Seconds shown (from the end).")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="PNG file to write.")
def plot_gait(gait_file, preset, controller, backend, robot, scenario, duration, window, out):
    """Joint trajectories and the foot-contact (gait) diagram of a gait played on a backend."""
    from gaitlab.engine.gait_episode import gait_episode, gait_source
    from gaitlab.engine.registry import get_registry
    from gaitlab.reports.gaitplot import gait_figure

    registry = get_registry()
    src = gait_source(gait_file, preset, controller, robot)
    gait = src.gait
    dur = duration or gait.duration
    ep = gait_episode(gait, backend, registry, robot=robot, scenario=scenario, duration=dur)
    try:
        ctrl, damage, ev = ep.controller, ep.defects, ep.evaluator
        params = src.params_of(ctrl)
        targets = ev.targets(params[None])[0]
        res = ev(params[None])
    finally:
        ep.close()
    ro = res.rollout
    label = f"preset {preset!r}" if preset else str(gait_file)
    fig = gait_figure(ro.t, targets, ro.joint_pos[0], ro.foot_contact[0], damage.robot.leg_names,
                      title=f"{label} ({ctrl.name}) on {backend}, {damage.describe()}: "
                            f"{res.scores[0]:.2f} m in {dur:g} s", window=window)
    fig.savefig(out, dpi=100)
    click.echo(out)


@plot.command("run")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False, exists=True))
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="PNG file to write.")
@click.option("--x", "x", type=click.Choice(["evaluations", "generation"]), default="evaluations", show_default=True)
def plot_run(run_dirs, out, x):
    """Learning curves (best so far, per generation best) of one or more run folders."""
    from gaitlab.api.errors import ConfigError
    from gaitlab.reports.gaitplot import curves_figure
    from gaitlab.runs.store import RunStore

    groups = {}
    for d in run_dirs:
        metrics = RunStore(d).read_metrics()
        if not metrics:
            raise ConfigError(f"run folder {d!r} has no finished generation")
        groups[d] = [metrics]
    curves_figure(groups, x=x, title="best so far").savefig(out, dpi=100)
    click.echo(out)


@click.command()
@click.option("--variant", "variants", multiple=True, metavar="LABEL=OPTIMIZER[:K=V,...]",
              help="An optimizer variant, repeatable (e.g. uniform=ga:crossover=uniform).")
@click.option("--optimizers", default=None, help="Shortcut: comma-separated optimizer names, default options.")
@click.option("--seeds", type=int, default=5, show_default=True, help="Seeds per variant (0..N-1).")
@click.option("--generations", type=int, default=20, show_default=True)
@click.option("--backend", default="mujoco", show_default=True)
@click.option("--controller", default="sincos", show_default=True, help="Controller (qlearning uses poses).")
@click.option("--controller-opt", "controller_opt", multiple=True, metavar="K=V,...",
              help="Controller options for every variant (e.g. shared_frequency=true).")
@click.option("--scenario", default="intact", show_default=True)
@click.option("--duration", type=float, default=10.0, show_default=True)
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Comparison folder.")
@click.option("--no-report", is_flag=True,
              help="Do not write each run's report (linked from summary.md; also: GAITLAB_NO_REPORT=1).")
def compare(variants, optimizers, seeds, generations, backend, controller, controller_opt, scenario, duration, out,
            no_report):
    """Run optimizer variants over several seeds and plot their learning curves (mean and spread)."""
    from rich.console import Console
    from rich.table import Table

    from gaitlab.api.errors import ConfigError
    from gaitlab.cli.options import run_reports
    from gaitlab.cli.progress import study_progress
    from gaitlab.engine.registry import get_registry
    from gaitlab.reports.gaitplot import curves_figure
    from gaitlab.runs.config import RunConfig
    from gaitlab.studies.compare import parse_variant, run_comparison

    parsed = [parse_variant(v) for v in variants]
    if optimizers:
        parsed += [parse_variant(o.strip()) for o in optimizers.split(",") if o.strip()]
    if not parsed:
        raise click.UsageError("give at least one --variant or --optimizers")
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    from gaitlab.api.config import parse_kv

    ctrl_cfg: dict = {}
    for item in controller_opt:
        ctrl_cfg.update(parse_kv(item, "option --controller-opt"))
    base = RunConfig(backend=backend, controller=controller, controller_config=ctrl_cfg, scenario=scenario,
                     generations=generations, duration=duration)
    console = Console(highlight=False)
    with study_progress(len(parsed) * seeds) as note:
        def progress(label, seed, metrics):
            note(f"{label} seed {seed}: best {metrics[-1]['best_so_far']:.3f} after {len(metrics)} generations")

        summary = run_comparison(base, parsed, list(range(seeds)), out, get_registry(), progress=progress,
                                 run_report=run_reports(no_report))
    curves_figure(summary["runs"], title=f"{backend}, {scenario}: best so far over {seeds} seeds").savefig(
        f"{out}/curves.png", dpi=100)
    table = Table(title=f"final best score over {seeds} seeds [m]")
    for col in ("variant", "mean", "std", "min", "max", "evaluations"):
        table.add_column(col)
    for label, s in summary["variants"].items():
        table.add_row(label, *(f"{s[k]:.3f}" for k in ("final_best_mean", "final_best_std", "final_best_min",
                                                        "final_best_max")), str(s["evaluations"]))
    console.print(table)
    console.print(f"curves: {out}/curves.png; summary: {out}/summary.md (each run's report linked), "
                  f"{out}/summary.json")
