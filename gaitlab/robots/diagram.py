"""Schematic drawings of a (damaged) robot from its RobotSpec: top and side view, with matplotlib.

Removed legs are drawn as dashed grey outlines, locked joints as red squares, freed joints as open
circles, weak servos in orange, and a slippery foot (or floor) in blue.
"""

from __future__ import annotations

import numpy as np

from gaitlab.robots.spec import RobotSpec

INTACT_COLOR = "#2f4f8f"


def _leg_points(robot: RobotSpec, i: int, q: np.ndarray) -> np.ndarray:
    """(4, 3) points of leg i: mount, femur joint, tibia joint, foot, at joint angles q (J,)."""
    from gaitlab.robots.spec import axis_angle, rot_z

    leg = robot.legs[i]
    axes = leg.joint_axes()
    rot = rot_z(leg.yaw)
    pos = np.asarray(leg.mount, dtype=float)
    pts = [pos]
    for j, off in enumerate((leg.coxa.length, leg.femur.length)):
        rot = rot @ axis_angle(axes[j], q[3 * i + j])
        pos = pos + rot @ np.array([off, 0.0, 0.0])
        pts.append(pos)
    rot = rot @ axis_angle(axes[2], q[3 * i + 2])
    pts.append(pos + rot @ np.array([0.0, 0.0, -leg.tibia.length]))
    return np.array(pts)


def draw_robot(robot: RobotSpec, reference: RobotSpec | None = None, ax_top=None, ax_side=None, title: str = ""):
    """Draw ``robot`` (top view in ``ax_top``, side view in ``ax_side``); ``reference`` (the intact robot)
    supplies the outline of removed legs. Creates a figure if no axes are given; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig = None
    if ax_top is None or ax_side is None:
        fig, (ax_top, ax_side) = plt.subplots(1, 2, figsize=(7.5, 3.2), gridspec_kw={"width_ratios": [1.2, 1]})
    reference = reference or robot
    q = robot.initial_joint_angles()
    bx, by, bz = robot.body.size
    ax_top.add_patch(Rectangle((-bx / 2, -by / 2), bx, by, fc="#c8d3ea", ec=INTACT_COLOR, lw=1.5))
    ax_side.add_patch(Rectangle((-bx / 2, -bz / 2), bx, bz, fc="#c8d3ea", ec=INTACT_COLOR, lw=1.5))
    z0 = robot.spawn_height() - robot.spawn_clearance
    slippery_floor = robot.floor_friction < reference.floor_friction
    ax_side.axhline(-z0, color="#3a7bd5" if slippery_floor else "k", lw=3 if slippery_floor else 1)
    for i, leg in enumerate(robot.legs):
        ref_leg = reference.legs[i]
        if not leg.present:
            pts = _leg_points(reference, i, reference.initial_joint_angles())
            ax_top.plot(pts[:, 0], pts[:, 1], "--", color="0.6", lw=1.5)
            ax_top.text(*(pts[-1, :2] * 1.12), f"{leg.name}\nremoved", ha="center", va="center", fontsize=7,
                        color="0.4")
            continue
        pts = _leg_points(robot, i, q)
        weak = any(not s.passive and s.torque_limit < r.torque_limit for s, r in zip(leg.servos, ref_leg.servos))
        color = "#e08a1e" if weak else INTACT_COLOR
        for ax, (a, b) in ((ax_top, (0, 1)), (ax_side, (0, 2))):
            ax.plot(pts[:, a], pts[:, b], "-", color=color, lw=2.5, solid_capstyle="round")
            foot_color = "#3a7bd5" if leg.foot_friction < ref_leg.foot_friction else color
            ax.plot(pts[-1, a], pts[-1, b], "o", color=foot_color, ms=6)
            for j in range(3):
                if leg.locked[j] is not None:
                    ax.plot(pts[j, a], pts[j, b], "s", color="#d62728", ms=8)
                elif leg.servos[j].passive:
                    ax.plot(pts[j, a], pts[j, b], "o", mfc="white", mec="#d62728", ms=8, mew=2)
        if leg.tibia.length < ref_leg.tibia.length or leg.femur.length < ref_leg.femur.length:
            ax_top.text(*(pts[-1, :2] * 1.15), f"{leg.name}\nshortened", ha="center", va="center", fontsize=7,
                        color="#d62728")
        else:
            ax_top.text(*(pts[-1, :2] * 1.15), leg.name, ha="center", va="center", fontsize=7)
    ax_top.annotate("", xy=(0.17, 0), xytext=(0.09, 0), arrowprops=dict(arrowstyle="->", color="0.3"))
    for ax, label in ((ax_top, "top (x forward, y left) [m]"), (ax_side, "side (x, z) [m]")):
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=8)
        ax.tick_params(labelsize=7)
    ax_top.set_xlim(-0.3, 0.3)
    ax_top.set_ylim(-0.3, 0.3)
    ax_side.set_xlim(-0.3, 0.3)
    ax_side.set_ylim(-z0 - 0.03, 0.12)
    if fig is not None:
        import textwrap

        fig.suptitle("\n".join(textwrap.wrap(title, 90)), fontsize=9)
        fig.tight_layout()
    return fig
