"""URDF (PyBullet) emitter for a :class:`~gaitlab.robots.spec.RobotSpec`.

Plain XML text, no engine import. Link frames coincide with the MJCF body frames of
:mod:`gaitlab.robots.mjcf`, inertias are written explicitly from the same numbers, and each foot is
its own link on a fixed joint so that its state and contacts can be read.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from gaitlab.robots.spec import JOINT_KINDS, RobotSpec


def _v(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _inertial(mass: float, xyz, diag) -> str:
    ixx, iyy, izz = diag
    return (
        f'    <inertial><origin xyz="{_v(xyz)}" rpy="0 0 0"/><mass value="{mass:.10g}"/>'
        f'<inertia ixx="{ixx:.10g}" ixy="0" ixz="0" iyy="{iyy:.10g}" iyz="0" izz="{izz:.10g}"/></inertial>\n'
    )


def urdf_xml(robot: RobotSpec) -> str:
    """The URDF text of ``robot``; the base link is ``torso``; joints are named ``<leg>.<kind>``."""
    body = robot.body
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(robot.name)}>\n']
    parts.append('  <link name="torso">\n')
    parts.append(_inertial(body.mass, (0, 0, 0), body.inertia()))
    parts.append(f'    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="{_v(body.size)}"/></geometry></collision>\n')
    parts.append(f'    <visual><geometry><box size="{_v(body.size)}"/></geometry></visual>\n')
    parts.append("  </link>\n")
    for leg in robot.legs:
        if not leg.present:
            continue
        axes = leg.joint_axes()
        parent = "torso"
        origins = [(leg.mount, (0, 0, leg.yaw)), ((leg.coxa.length, 0, 0), (0, 0, 0)),
                   ((leg.femur.length, 0, 0), (0, 0, 0))]
        for j, (kind, link) in enumerate(zip(JOINT_KINDS, leg.links)):
            name = f"{leg.name}_{kind}"
            axial, trans, _ = link.inertia()
            if kind == "tibia":
                com, diag, rpy = (0, 0, -link.length / 2), (trans, trans, axial), (0, 0, 0)
            else:
                com, diag, rpy = (link.length / 2, 0, 0), (axial, trans, trans), (0, math.pi / 2, 0)
            geom = f'<capsule radius="{link.radius:.10g}" length="{link.length:.10g}"/>'
            parts.append(f'  <link name="{name}">\n')
            parts.append(_inertial(link.mass, com, diag))
            parts.append(f'    <collision><origin xyz="{_v(com)}" rpy="{_v(rpy)}"/><geometry>{geom}</geometry></collision>\n')
            parts.append(f'    <visual><origin xyz="{_v(com)}" rpy="{_v(rpy)}"/><geometry>{geom}</geometry></visual>\n')
            parts.append("  </link>\n")
            lo, hi = leg.effective_limits(j)
            xyz, jrpy = origins[j]
            parts.append(
                f'  <joint name="{leg.name}.{kind}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
                f'<origin xyz="{_v(xyz)}" rpy="{_v(jrpy)}"/><axis xyz="{_v(axes[j])}"/>'
                f'<limit lower="{lo:.10g}" upper="{hi:.10g}" effort="{leg.servos[j].torque_limit:.10g}" velocity="100"/>'
                f'<dynamics damping="0" friction="0"/></joint>\n'
            )
            parent = name
        r = leg.foot_radius
        foot = f"{leg.name}_foot"
        parts.append(f'  <link name="{foot}">\n')
        parts.append(_inertial(leg.foot_mass, (0, 0, 0), [0.4 * leg.foot_mass * r * r] * 3))
        parts.append(f'    <collision><geometry><sphere radius="{r:.10g}"/></geometry></collision>\n')
        parts.append(f'    <visual><geometry><sphere radius="{r:.10g}"/></geometry></visual>\n')
        parts.append("  </link>\n")
        parts.append(
            f'  <joint name="{leg.name}.foot" type="fixed"><parent link="{parent}"/><child link="{foot}"/>'
            f'<origin xyz="0 0 {-leg.tibia.length:.10g}" rpy="0 0 0"/></joint>\n'
        )
    parts.append("</robot>\n")
    text = "".join(parts)
    for model_edit in robot.model_edits:  # engine-level edits a defect attached (a payload)
        text = model_edit.apply_urdf(text)
    return text
