"""Commands ``eval``, ``plugins`` and ``scenarios``: score one gait, list the components and the damages."""

from __future__ import annotations

import json

import click

from gaitlab.cli.options import _kv
from gaitlab.cli.progress import _console


# ------------------------------------------------------------------------------------------ eval
@click.command("eval")
@click.argument("gait_file", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", default=None, help="Evaluate a controller preset instead of a gait file (e.g. tripod).")
@click.option("--controller", default=None,
              help="Controller of --preset (default: sincos on the parametric robots, sine on any other).")
@click.option("--backend", default="mujoco", show_default=True, help="Physics backend.")
@click.option("--robot", default=None, help="Robot (default: the gait's, or hexapod).")
@click.option("--scenario", default=None, help="Damage scenario instead of the defects the gait was found for.")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...",
              help="A defect added to the gait's (or the scenario's) damage, repeatable.")
@click.option("--duration", type=float, default=None, help="Episode length [s] (default: the gait's, or 10).")
@click.option("--timestep", type=float, default=None, help="Physics timestep [s].")
@click.option("--fidelity", default="reference", show_default=True, metavar="{reference,fast,draft,fine}",
              help="Backend fidelity profile (docs/performance.md); --timestep and --backend-opt go on top.")
@click.option("--backend-opt", multiple=True, callback=_kv, metavar="K=V,...", help="Backend options.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def eval_cmd(gait_file, preset, controller, backend, robot, scenario, defects, duration, timestep, fidelity,
             backend_opt, as_json):
    """Score a saved gait (GAIT_FILE) or a preset on a backend and print its metrics."""
    from gaitlab.engine.gait_episode import gait_episode, gait_source
    from gaitlab.engine.metrics import basic_metrics
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    src = gait_source(gait_file, preset, controller, robot)
    gait = src.gait
    be_cfg = dict(backend_opt)
    if timestep is not None:
        be_cfg["timestep"] = timestep
    from gaitlab.engine.fidelity import resolve_fidelity

    be_cfg = resolve_fidelity(registry.get("backend", backend), fidelity, be_cfg)
    dur = duration if duration is not None else gait.duration
    ep = gait_episode(gait, backend, registry, robot=robot, scenario=scenario, defects=defects, duration=dur,
                      backend_config=be_cfg)
    try:
        ctrl, damage, robot_spec = ep.controller, ep.defects, ep.robot
        params, source = src.params_of(ctrl), src.label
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
@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list.")
def plugins(as_json):
    """List every registered component, the package that ships it, and whether it is usable."""
    from gaitlab.engine.registry import get_registry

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
@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object.")
def scenarios(as_json):
    """List the named damage scenarios and scenario families."""
    from gaitlab.engine.scenarios import scenarios as registered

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
