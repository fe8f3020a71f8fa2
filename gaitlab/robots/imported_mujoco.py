"""The MuJoCo model of an imported robot: its file compiled through ``mujoco.MjSpec``, with the servos,
floor and options gaitlab plays every robot with."""


from __future__ import annotations

from gaitlab.api.errors import ConfigError
from gaitlab.robots.imported import _mujoco, load_spec
from gaitlab.robots.imported_model import ImportedRobot


# -------------------------------------------------------------------------------------- MuJoCo model
def mujoco_spec(robot: ImportedRobot, timestep: float = 0.002, solver_iterations: int = 50):
    """The ``mujoco.MjSpec`` gaitlab simulates for ``robot``: the file's bodies and joints, a free base placed
    at ``spawn_height``, rigid joints removed, the file's actuators, sensors, keyframes and floor replaced
    by gaitlab's (a plane; position servos named like gaitlab's joints; the sensors of
    :func:`gaitlab.robots.mjcf.sensor_layout`); no self-collision (PyBullet's default). A removed leg is
    not supported (ConfigError)."""
    mujoco = _mujoco()
    if not all(robot.present):
        raise ConfigError("removing a leg of an imported robot is not supported")
    spec = load_spec(robot.path)
    for el in list(spec.actuators) + list(spec.sensors) + list(spec.keys):
        spec.delete(el)
    for g in list(spec.worldbody.geoms):  # the file's floor: gaitlab places its own
        spec.delete(g)
    base = spec.body(robot.base)
    if not robot.base_has_freejoint:
        base.add_freejoint()
    rigid = {n for n, _ in robot.rigid}
    for j in list(spec.joints):
        if j.name in rigid:
            spec.delete(j)
    spec.option.timestep = timestep
    spec.option.iterations = solver_iterations
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    for g in spec.geoms:  # collide with the floor only
        if g.contype or g.conaffinity:
            g.contype, g.conaffinity = 1, 0
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            friction=[1.0, 0.005, 0.0001], contype=0, conaffinity=1, condim=3)
    # the base placed upright, its lowest point SPAWN_CLEARANCE above the floor
    base.pos = [0.0, 0.0, robot.spawn_height]
    base.quat = [1.0, 0.0, 0.0, 0.0]
    base.add_site(name="gaitlab.base", pos=[0.0, 0.0, 0.0], size=[0.01])
    for leg in robot.legs:
        _spec_body(spec, leg.foot).add_site(name=f"gaitlab.foot.{leg.name}", pos=list(leg.foot_point),
                                     size=[leg.foot_radius], rgba=[0, 0, 0, 0])
    for j in robot.joints:
        spec.add_actuator(name=j.name, target=j.file_name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[j.kp] + [0] * 9, biasprm=[0, -j.kp, -j.kv] + [0] * 7,
                          ctrlrange=list(j.limits), ctrllimited=1,
                          forcerange=[-j.torque_limit, j.torque_limit], forcelimited=1)
    sens = mujoco.mjtSensor
    obj = mujoco.mjtObj
    spec.add_sensor(name="base_pos", type=sens.mjSENS_FRAMEPOS, objtype=obj.mjOBJ_SITE, objname="gaitlab.base")
    spec.add_sensor(name="base_quat", type=sens.mjSENS_FRAMEQUAT, objtype=obj.mjOBJ_SITE, objname="gaitlab.base")
    for kind, t in (("q", sens.mjSENS_JOINTPOS), ("dq", sens.mjSENS_JOINTVEL)):
        for j in robot.joints:
            spec.add_sensor(name=f"{kind}.{j.name}", type=t, objtype=obj.mjOBJ_JOINT, objname=j.file_name)
    for j in robot.joints:
        spec.add_sensor(name=f"tau.{j.name}", type=sens.mjSENS_ACTUATORFRC, objtype=obj.mjOBJ_ACTUATOR,
                        objname=j.name)
    for kind, t in (("foot_pos", sens.mjSENS_FRAMEPOS), ("foot_vel", sens.mjSENS_FRAMELINVEL)):
        for leg in robot.legs:
            spec.add_sensor(name=f"{kind}.{leg.name}", type=t, objtype=obj.mjOBJ_SITE,
                            objname=f"gaitlab.foot.{leg.name}")
    for leg in robot.legs:
        spec.add_sensor(name=f"touch.{leg.name}", type=sens.mjSENS_TOUCH, objtype=obj.mjOBJ_SITE,
                        objname=f"gaitlab.foot.{leg.name}")
    return spec


def _spec_body(spec, ref: str):
    """The MjSpec body named ``ref``, or ``"#<id>"`` for an unnamed one (its index in the file's tree)."""
    return spec.bodies[int(ref[1:])] if ref.startswith("#") else spec.body(ref)
