"""MJCF (MuJoCo) emitter for a :class:`~gaitlab.robots.spec.RobotSpec`, built with ``dm_control.mjcf``.

The model declares as sensors everything a :class:`~gaitlab.api.types.Rollout` needs, so that
``mujoco.rollout`` returns all metrics of a batch with no Python step loop. Sensor layout, in order
(``sensor_layout`` gives the slices):

* ``base_pos`` (3), ``base_quat`` (4): torso frame;
* per present joint: ``jointpos``, then ``jointvel``, then ``actuatorfrc`` (J' each);
* per present foot: ``framepos`` (3), ``framelinvel`` (3), ``touch`` (1).
"""

from __future__ import annotations

import math
import os

from gaitlab.robots.spec import JOINT_KINDS, RobotSpec

# Collision filtering: robot geoms collide with the floor only (no self-collision), as in PyBullet's
# default URDF loading.
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 1, 2
_FLOOR_CONTYPE, _FLOOR_CONAFFINITY = 2, 1
#: Armature of a locked joint [kg m^2] (a leg's own inertia about a joint is about 1e-4 kg m^2).
LOCK_ARMATURE = 0.05


def _import_mjcf():
    import_dm_control()
    from dm_control import mjcf

    return mjcf


def import_dm_control() -> None:
    """Import dm_control (once per process) without its own OpenGL renderer.

    gaitlab draws with ``mujoco.Renderer`` (``MUJOCO_GL``: headless EGL by default), never with dm_control's
    renderer. Left to itself, dm_control opens an EGL display as it is imported, which loads Mesa's LLVM
    into the process; Triton (which torch's default CUDA build imports from its optimizers, e.g. in the
    ``dqn`` optimizer) then loads its own LLVM and the process dies of a segmentation fault. So dm_control is
    imported with ``MUJOCO_GL=disable``, and ``MUJOCO_GL`` is restored for MuJoCo's own renderer.
    """
    import sys

    if "dm_control.mujoco" in sys.modules:
        return
    os.environ.setdefault("MUJOCO_GL", "egl")  # MuJoCo's renderer: headless, never an X display
    import mujoco  # noqa: F401  (first, so that its renderer picks MUJOCO_GL's platform; it opens no display)

    saved = os.environ["MUJOCO_GL"]
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import dm_control.mujoco  # noqa: F401
    finally:
        os.environ["MUJOCO_GL"] = saved


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _friction(mu: float) -> dict:
    """Contact attributes of a robot geom (they win over the floor's, priority 1) with sliding friction mu.

    mu = 0 (a frictionless floor) gets ``condim`` 1, a normal force only: a pyramidal friction cone with
    zero friction is degenerate and makes every MuJoCo step diverge.
    """
    return {"friction": [mu, 0.005, 0.0001], "condim": 3 if mu > 0 else 1}


def build_mjcf(robot: RobotSpec, timestep: float = 0.002, solver_iterations: int = 50, cone: str = "elliptic",
               impratio: float = 10.0, contact_steps: float = 2.0):
    """Build the MJCF model of ``robot``.

    Args:
        robot: the robot description.
        timestep: physics step [s].
        solver_iterations: constraint-solver iterations per step.
        cone: friction cone, ``"elliptic"`` or ``"pyramidal"``.
        impratio: frictional-to-normal impedance ratio of contacts.
        contact_steps: contact time constant of the robot's geoms in timesteps (solref[0] [s] =
            contact_steps x timestep).

    Returns:
        ``dm_control.mjcf.RootElement`` ready for ``mjcf.Physics.from_mjcf_model``.
    """
    mjcf = _import_mjcf()
    root = mjcf.RootElement(model=robot.name)
    root.compiler.angle = "radian"
    root.compiler.inertiafromgeom = "false"
    root.option.timestep = timestep
    root.option.integrator = "implicitfast"
    root.option.iterations = solver_iterations
    # Elliptic friction cones with impratio 10 and stiff foot contacts (time constant two steps): MuJoCo's
    # soft contacts otherwise let loaded feet creep (72 % of stance time above 5 cm/s for the tripod,
    # against 19 % on PyBullet) and sink 3 mm; with these the two engines agree (docs/robot.md).
    root.option.cone = cone
    root.option.impratio = impratio

    root.worldbody.add(
        "geom",
        name="floor",
        type="plane",
        size=[0, 0, 0.05],
        friction=[robot.floor_friction, 0.005, 0.0001],
        contype=_FLOOR_CONTYPE,
        conaffinity=_FLOOR_CONAFFINITY,
        condim=3,
    )
    root.worldbody.add("light", pos=[0, 0, 3], dir=[0, 0, -1])

    body = robot.body
    z0 = robot.spawn_height()
    torso = root.worldbody.add("body", name="torso", pos=[0, 0, z0])
    torso.add("freejoint", name="root")
    torso.add("inertial", pos=[0, 0, 0], mass=body.mass, diaginertia=list(body.inertia()))
    robot_geom = dict(contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFFINITY, priority=1,
                      solref=[contact_steps * timestep, 1.0])
    torso.add(
        "geom",
        name="torso",
        type="box",
        size=[s / 2 for s in body.size],
        rgba=[0.2, 0.3, 0.6, 1],
        **_friction(robot.floor_friction),
        **robot_geom,
    )
    torso.add("site", name="torso", pos=[0, 0, 0], size=[0.01])

    for leg in robot.legs:
        if not leg.present:
            continue
        axes = leg.joint_axes()
        parent = torso.add("body", name=f"{leg.name}_coxa", pos=list(leg.mount), quat=_yaw_quat(leg.yaw))
        offsets = [(0.0, 0.0, 0.0), (leg.coxa.length, 0, 0), (leg.femur.length, 0, 0)]
        for j, (kind, link) in enumerate(zip(JOINT_KINDS, leg.links)):
            if j > 0:
                parent = parent.add("body", name=f"{leg.name}_{kind}", pos=list(offsets[j]))
            lo, hi = leg.effective_limits(j)
            joint_extra = {}
            if leg.locked[j] is not None:  # a seized joint: stiff limit constraint (time constant 2 steps)
                # a seized joint: a stiff limit (time constant two steps) and the reflected inertia of a
                # jammed gearbox (armature), so foot impacts do not turn it by more than 0.01 rad
                joint_extra["solreflimit"] = [2 * timestep, 1.0]
                joint_extra["solimplimit"] = [0.99, 0.999, 0.001]
                joint_extra["armature"] = LOCK_ARMATURE
            joint_extra.setdefault("armature", 0)
            parent.add("joint", name=f"{leg.name}.{kind}", type="hinge", axis=list(axes[j]),
                       range=[lo, hi], limited="true", damping=0, **joint_extra)
            axial, trans, _ = link.inertia()
            if kind == "tibia":
                com, inertia, end = [0, 0, -link.length / 2], [trans, trans, axial], [0, 0, -link.length]
            else:
                com, inertia, end = [link.length / 2, 0, 0], [axial, trans, trans], [link.length, 0, 0]
            parent.add("inertial", pos=com, mass=link.mass, diaginertia=inertia)
            parent.add("geom", name=f"{leg.name}.{kind}", type="capsule", fromto=[0, 0, 0, *end],
                       size=[link.radius], rgba=[0.7, 0.7, 0.7, 1], **_friction(robot.floor_friction),
                       **robot_geom)
            servo = leg.servos[j]
            if servo.passive:  # a freed joint: the actuator exerts nothing
                gains = dict(gainprm=[0.0], biasprm=[0, 0, 0], forcelimited="false")
            else:
                gains = dict(gainprm=[servo.kp], biasprm=[0, -servo.kp, -servo.kv], forcelimited="true",
                             forcerange=[-servo.torque_limit, servo.torque_limit])
            root.actuator.add(
                "general",
                name=f"{leg.name}.{kind}",
                joint=f"{leg.name}.{kind}",
                gaintype="fixed",
                biastype="affine",
                ctrlrange=[lo, hi],
                ctrllimited="true",
                **gains,
            )
        foot = parent.add("body", name=f"{leg.name}_foot", pos=[0, 0, -leg.tibia.length])
        r = leg.foot_radius
        foot.add("inertial", pos=[0, 0, 0], mass=leg.foot_mass, diaginertia=[0.4 * leg.foot_mass * r * r] * 3)
        foot.add("geom", name=f"{leg.name}.foot", type="sphere", size=[r],
                 rgba=[0.9, 0.4, 0.1, 1], **_friction(leg.foot_friction * robot.floor_friction), **robot_geom)
        foot.add("site", name=f"{leg.name}.foot", pos=[0, 0, 0], size=[r * 1.25], rgba=[0, 0, 0, 0])

    # ---- sensors, in the order sensor_layout() documents
    root.sensor.add("framepos", name="base_pos", objtype="site", objname="torso")
    root.sensor.add("framequat", name="base_quat", objtype="site", objname="torso")
    present = [(leg, k) for leg in robot.legs if leg.present for k in JOINT_KINDS]
    for leg, k in present:
        root.sensor.add("jointpos", name=f"q.{leg.name}.{k}", joint=f"{leg.name}.{k}")
    for leg, k in present:
        root.sensor.add("jointvel", name=f"dq.{leg.name}.{k}", joint=f"{leg.name}.{k}")
    for leg, k in present:
        root.sensor.add("actuatorfrc", name=f"tau.{leg.name}.{k}", actuator=f"{leg.name}.{k}")
    for leg in robot.legs:
        if leg.present:
            root.sensor.add("framepos", name=f"foot_pos.{leg.name}", objtype="site", objname=f"{leg.name}.foot")
    for leg in robot.legs:
        if leg.present:
            root.sensor.add("framelinvel", name=f"foot_vel.{leg.name}", objtype="site", objname=f"{leg.name}.foot")
    for leg in robot.legs:
        if leg.present:
            root.sensor.add("touch", name=f"touch.{leg.name}", site=f"{leg.name}.foot")
    for model_edit in robot.model_edits:  # engine-level edits a defect attached (a payload)
        model_edit.apply_mjcf(root)
    return root


def sensor_layout(robot: RobotSpec) -> dict[str, slice]:
    """Slices of the sensordata vector for each Rollout field (see the module docstring)."""
    nj = int(robot.joint_present.sum())
    nl = int(robot.present.sum())
    sizes = [("base_pos", 3), ("base_quat", 4), ("joint_pos", nj), ("joint_vel", nj), ("joint_torque", nj),
             ("foot_pos", 3 * nl), ("foot_vel", 3 * nl), ("touch", nl)]
    out, start = {}, 0
    for name, n in sizes:
        out[name] = slice(start, start + n)
        start += n
    out["total"] = slice(0, start)
    return out


def mjcf_xml(robot: RobotSpec, **kwargs) -> str:
    """The MJCF text of ``robot`` (for inspection and for users of other MuJoCo tools)."""
    return build_mjcf(robot, **kwargs).to_xml_string()


__all__ = ["build_mjcf", "mjcf_xml", "sensor_layout"]
