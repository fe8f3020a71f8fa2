"""CLI commands ``robot inspect`` (and its short form ``inspect``): what gaitlab sees of a robot."""

from __future__ import annotations

import json

import click


def robot_summary(robot) -> dict:
    """Plain data: legs, joints (limits, servos), masses, and for an imported robot what was not mapped."""
    from gaitlab.api.robot import leg_joint_indices

    limits = robot.joint_limits
    out = {"name": robot.name, "kind": type(robot).__name__, "mass_kg": float(robot.total_mass),
           "n_legs": robot.n_legs, "n_joints": robot.n_joints, "legs": []}
    servos = robot.joint_servos()
    for leg_name, idx in zip(robot.leg_names, leg_joint_indices(robot)):
        rows = []
        for k in idx:
            row = {"name": robot.joint_names[k], "range_rad": [float(limits[k, 0]), float(limits[k, 1])]}
            row.update(servos[k])
            rows.append(row)
        out["legs"].append({"name": leg_name, "joints": rows})
    for entry, leg in zip(out["legs"], robot.legs):
        entry["mount_m"] = [float(x) for x in leg.mount]
        entry["mass_kg"] = float(leg.mass)
        if robot.path is not None:  # an imported leg: the link its foot is
            entry["foot"] = leg.foot
    if robot.path is not None:
        out.update(path=robot.path, format=robot.format, base=robot.base, spawn_height_m=robot.spawn_height,
                   not_mapped=list(robot.notes))
    return out


@click.command("inspect")
@click.argument("robot")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object.")
def inspect_cmd(robot, as_json):
    """What gaitlab finds in ROBOT: a model file (.xml MJCF, .urdf; options after ':', e.g.
    'a1.urdf:pose=[0,0.8,-1.6]') or a registered robot (e.g. 'quadruped:tibia=0.1'): legs, joints, ranges,
    masses, servos, and what it could not map."""
    from gaitlab.engine.robots import build_robot

    spec = build_robot(robot)
    data = robot_summary(spec)
    if as_json:
        click.echo(json.dumps(data))
        return
    if spec.path is not None:
        from gaitlab.robots.imported import describe

        click.echo(describe(spec))
        return
    click.echo(f"{data['name']}: parametric ({data['kind']}), mass {data['mass_kg']:.3f} kg, "
               f"{data['n_legs']} legs, {data['n_joints']} joints")
    for leg in data["legs"]:
        click.echo(f"  {leg['name']}: mount ({leg['mount_m'][0]:+.3f}, {leg['mount_m'][1]:+.3f}) m, "
                   f"{leg['mass_kg']:.3f} kg")
        for j in leg["joints"]:
            click.echo(f"    {j['name']}: range [{j['range_rad'][0]:+.3f}, {j['range_rad'][1]:+.3f}] rad, "
                       f"kp {j['kp']:.4g} N m/rad, kv {j['kv']:.4g} N m s/rad, torque limit {j['torque_limit']:.4g} N m")


@click.group("robot")
def robot_group():
    """Robots: inspect a registered robot or a model file."""


robot_group.add_command(inspect_cmd)
