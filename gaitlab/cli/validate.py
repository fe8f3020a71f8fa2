"""``gaitlab validate``: the same gait on several engines, side by side, as an HTML / Markdown report.

Imports only click at module level; the engines, numpy work and matplotlib load inside the command.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import click

from gaitlab.cli.options import _kv


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise click.BadParameter(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise click.BadParameter(f"{what}: give at least one number")
    return values




@click.command()
@click.argument("targets", nargs=-1, type=click.Path(exists=True))
@click.option("--preset", default=None, help="Validate a controller preset (e.g. tripod) instead of a gait file.")
@click.option("--controller", default=None,
              help="Controller of --preset (default: sincos on the parametric robots, sine on any other).")
@click.option("--backends", default=None,
              help="Comma-separated engines; the first is the reference of the differences "
                   "[default: every installed engine: mujoco, pybullet, drake].")
@click.option("--robot", default=None, help="Robot of --preset (default hexapod).")
@click.option("--scenario", default=None, help="Damage scenario (default: the defects the gait was found for).")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...", help="An extra defect, repeatable.")
@click.option("--seeds", type=int, default=1, show_default=True,
              help="Episodes per engine: the nominal one plus N-1 with servo-command noise (--noise-std).")
@click.option("--noise-std", type=float, default=0.02, show_default=True, help="Noise of the extra seeds [rad].")
@click.option("--duration", type=float, default=None, help="Episode length [s] (default: the gait's, or 10).")
@click.option("--no-sweeps", is_flag=True, help="Skip the friction and timestep sweeps.")
@click.option("--frictions", default="0.3,0.5,0.75,1,1.5", show_default=True,
              help="Friction factors of the sweep.")
@click.option("--timesteps", default="0.001,0.002,0.005", show_default=True,
              help="Physics timesteps of the sweep [s] (each must divide the control period).")
@click.option("--top-k", type=int, default=10, show_default=True, help="RUN_DIR: how many of its best gaits.")
@click.option("--backend-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Options for every backend.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Report folder (default: RUN_DIR/report, or reports/<timestamp>_validate-<name>).")
@click.option("--clip/--no-clip", "clip", default=None,
              help="Render the gait on every engine that renders, side by side, into the report "
                   "(side_by_side.mp4) [default: on; GAITLAB_NO_CLIP=1 turns it off].")
@click.option("--clip-duration", type=float, default=None, help="Clip length [s] (default: the episode's).")
@click.option("--quiet", is_flag=True, help="Only the final line.")
def validate(targets, preset, controller, backends, robot, scenario, defects, seeds, noise_std, duration, no_sweeps,
             frictions, timesteps, top_k, backend_opt, out, clip, clip_duration, quiet):
    """Run a gait on several engines and write a comparison report (report.html, report.md).

    TARGETS is one gait file (GAIT.json), or one or more run folders: their top-k gaits are scored on
    every engine (rank correlation; a transfer matrix when the runs were evolved on different engines).
    """
    from gaitlab.engine.registry import get_registry
    from gaitlab.reports import validation as v

    t0 = time.perf_counter()
    if preset is not None and targets:
        raise click.UsageError("give either GAIT.json / RUN_DIR... or --preset NAME, not both")
    if preset is None and not targets:
        raise click.UsageError("give a gait file, one or more run folders, or --preset NAME")
    dirs = [Path(t) for t in targets if Path(t).is_dir()]
    if dirs and len(dirs) != len(targets):
        raise click.UsageError("give either one gait file or run folders, not a mix")
    if not dirs and len(targets) > 1:
        raise click.UsageError("give one gait file at a time")
    if dirs and (scenario or defects or robot):
        raise click.UsageError("--scenario, --defect and --robot apply to a gait file or --preset; "
                               "a run's gaits keep the damage they were evolved for")
    registry = get_registry()
    if backends is None:
        engines = v.installed_backends(registry)
    else:
        engines = tuple(b.strip() for b in backends.split(",") if b.strip())
    options = v.Options(backends=engines, seeds=seeds,
                        noise_std=noise_std, sweeps=not no_sweeps, frictions=_floats(frictions, "--frictions"),
                        timesteps=_floats(timesteps, "--timesteps"), backend_config=dict(backend_opt), top_k=top_k)
    for b in options.backends:
        registry.spec("backend", b)  # unknown name -> one-line error before any work

    def say(msg):
        if not quiet:
            click.echo(f"validate: {msg}", err=True)

    with _Progress(quiet) as progress:
        report, runs, subject, default = _validate(v, registry, options, targets, dirs, preset, controller, robot,
                                                   scenario, defects, duration, progress)
    out_dir = Path(out) if out is not None else default
    if clip is None:
        clip = os.environ.get("GAITLAB_NO_CLIP", "") in ("", "0")
    clip_record = None
    if clip:
        from gaitlab.reports.validation.clip import ClipOptions, render_side_by_side

        say("rendering the side-by-side clip")
        clip_record = render_side_by_side(subject, options.backends, out_dir, registry,
                                          ClipOptions(duration=clip_duration), backend_config=options.backend_config)
        if clip_record["file"] is None:
            say(clip_record["note"])
    say("writing the report")
    title = f"gaitlab validation: {subject.label}" + (" and run folders" if runs else "")
    files = v.write_report(out_dir, gait=report, runs=runs, title=title, command=["gaitlab", *sys.argv[1:]],
                           clip=clip_record)
    if not quiet:
        _summary(report.data, runs)
    click.echo(f"report: {files['report.html']} ({time.perf_counter() - t0:.1f} s)")


class _Progress:
    """The steps of a validation on the terminal: a rich bar (step, done / total, elapsed, time left) on
    stderr when it is a terminal, a plain line per step otherwise, nothing with ``--quiet``. A context
    manager; calling it is the ``progress(what, done, total)`` callback of the validation functions."""

    def __init__(self, quiet: bool):
        from rich.console import Console

        self.quiet = quiet
        self.console = Console(stderr=True, highlight=False)
        self.bar = self.task = None
        self.part = ""

    def __enter__(self):
        if not self.quiet and self.console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn("validate"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                                TextColumn("left"), TimeRemainingColumn(), TextColumn("{task.description}"),
                                console=self.console, transient=True)
            self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)

    def __call__(self, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        if self.bar is None:
            if what != "done":
                click.echo(f"validate: [{done + 1}/{total}] {self.part}{what}", err=True)
            return
        if self.task is None:
            self.task = self.bar.add_task(what, total=total)
        # each part (the run folders, then the gait) counts its own steps
        self.bar.update(self.task, total=total, completed=done, description=f"{self.part}{what}")


def _validate(v, registry, options, targets, dirs, preset, controller, robot, scenario, defects, duration, progress):
    """The validations of the command: (gait report, runs data or None, subject, default out folder)."""
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.damage import damage_specs
    from gaitlab.formats.gait import Gait, load_gait

    runs = None
    if dirs:
        progress.part = "run folders: "
        runs = v.validate_runs(dirs, options, duration=duration, registry=registry, progress=progress)
        progress.part = "best gait: "
        entry = v.load_run(dirs[0], 1)
        subject = v.run_subject(entry, duration)
        subject.label = f"{entry.path.name} best gait"
        subject.params = subject.params[0]
        label = entry.path.name if len(dirs) == 1 else "transfer"
        default = dirs[0] / "report" if len(dirs) == 1 else v.default_out(label)
    else:
        if preset is not None:
            from gaitlab.engine.robots import default_controller

            controller = controller or default_controller(robot, registry)
            gait = Gait(controller=controller, params=None, robot=robot or "hexapod")
            ctrl = registry.get("controller", controller)
            specs = damage_specs([], scenario, defects)
            from gaitlab.engine.damage import build_defects
            from gaitlab.engine.robots import build_robot

            damaged = build_defects(specs, build_robot(gait.robot), registry).robot
            params = ctrl(damaged).preset(preset)
            label, source = f"{controller}-{preset}", {"preset": preset, "controller": controller}
        else:
            gait = load_gait(targets[0])
            if robot is not None:
                gait.robot = robot
            specs = damage_specs(gait.defects, scenario, defects)
            params = gait.params
            label, source = Path(targets[0]).stem, {"file": str(targets[0]), **gait.source}
        subject = v.Subject(label=label, controller=gait.controller, params=params,
                            controller_config=gait.controller_config, robot=gait.robot, defects=specs,
                            duration=duration if duration is not None else gait.duration,
                            control_dt=gait.control_dt, source=source)
        if scenario:
            subject.label += f" ({scenario})"
        default = v.default_out(label)
    if subject.duration <= 0:
        raise ConfigError(f"duration must be > 0 s, got {subject.duration}")
    report = v.validate_gait(subject, options, registry=registry, progress=progress)
    return report, runs, subject, default


def _summary(gait: dict, runs: dict | None) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from gaitlab.reports.html import comparison_rows

    console = Console(highlight=False)
    head, rows, flags, info = comparison_rows(gait)
    table = Table(title=f"{gait['subject']['label']}: metrics per engine")
    for h in head:
        table.add_column(h)
    for cells, flag, is_info in zip(rows, flags, info):
        if is_info:
            continue
        style = {"pass": "green", "warn": "yellow"}.get(flag or "", "")
        table.add_row(*[escape(c) for c in cells], style=style)
    console.print(table)
    if runs:
        for line in runs["verdict"]:
            console.print(f"- {escape(line)}")
    for line in gait["verdict"]:
        console.print(f"- {escape(line)}")
