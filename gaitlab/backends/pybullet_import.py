"""PyBullet models of robots imported from a model file (:mod:`gaitlab.robots.imported`).

A URDF is loaded as it is (its meshes found next to it; joints gaitlab keeps rigid turned into fixed joints
in a copy); an MJCF through ``loadMJCF`` only where PyBullet's loader is faithful to it: the same total mass
(within 1 %) and every leg joint as a revolute joint, and no joint armature (PyBullet has no rotor
inertia). Otherwise the build raises a ConfigError that says why. Servos are gaitlab's PD law with the
gains of the import, as for the parametric robots.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from gaitlab.api.errors import ConfigError

#: Largest relative difference of total mass between PyBullet's load of an MJCF and MuJoCo's.
MASS_TOLERANCE = 0.01


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 4) products of (w, x, y, z) quaternions."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors v turned by (..., 4) unit quaternions q (w, x, y, z)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def link_frames(model, rec: dict, done: int, foot_orn: list | None) -> None:
    """Turn an episode record's base pose from PyBullet's inertial frame to the base link frame, and the feet
    from their link frames to their foot points, in place (``done`` control steps recorded)."""
    com, orn = model.base_inertial
    local = np.array([orn[3], orn[0], orn[1], orn[2]])  # (w, x, y, z) of the inertial frame in the link frame
    conj = local * np.array([1.0, -1.0, -1.0, -1.0])
    q_com = rec["base_quat"][:done]
    q_link = _quat_mul(q_com, conj)
    rec["base_quat"][:done] = q_link
    rec["base_pos"][:done] = rec["base_pos"][:done] - _rotate(q_link, np.broadcast_to(np.asarray(com, float),
                                                                                        q_link.shape[:-1] + (3,)))
    if foot_orn is not None and np.any(model.foot_points):
        o = np.reshape(foot_orn, (done, -1, 4))[..., [3, 0, 1, 2]]
        pts = np.broadcast_to(model.foot_points, o.shape[:-1] + (3,))
        rec["foot_pos"][:done] = rec["foot_pos"][:done] + _rotate(o, pts)


def _urdf_copy(robot, tmp: str) -> str:
    """The robot's URDF, or a copy with its rigid joints fixed and its mesh paths absolute."""
    rigid = {n for n, _ in robot.rigid}
    if not rigid:
        return robot.path
    tree = ET.parse(robot.path)
    here = os.path.dirname(robot.path)
    for joint in tree.getroot().iter("joint"):
        if joint.get("name") in rigid and joint.get("type") in ("revolute", "continuous", "prismatic"):
            joint.set("type", "fixed")
    for mesh in tree.getroot().iter("mesh"):
        f = mesh.get("filename", "")
        if f and "://" not in f and not os.path.isabs(f):
            mesh.set("filename", os.path.join(here, f))
    out = os.path.join(tmp, os.path.basename(robot.path))
    tree.write(out)
    return out


def build_imported(backend, robot):
    """Load an imported robot into ``backend`` (a PybulletBackend) -> PybulletModel."""
    from gaitlab.backends.pybullet_model import PybulletModel

    if not all(robot.present):
        raise ConfigError("removing a leg of an imported robot is not supported")
    p = backend._p
    if robot.format == "mjcf" and robot.armature > 0:
        raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: its leg joints have "
                          f"armature (rotor inertia, up to {robot.armature:g} kg m^2), which PyBullet does not "
                          "model; simulate it on mujoco")
    cid = backend._connect()
    plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
    z0 = robot.spawn_height
    with tempfile.TemporaryDirectory() as tmp:
        if robot.format == "urdf":
            try:
                body = p.loadURDF(_urdf_copy(robot, tmp), [0, 0, z0], [0, 0, 0, 1],
                                  flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
            except p.error as exc:
                raise ConfigError(f"pybullet cannot load {robot.path}: {exc}") from exc
        else:
            try:
                bodies = p.loadMJCF(robot.path, physicsClientId=cid)
            except p.error as exc:
                raise ConfigError(f"pybullet cannot load {robot.path}: {exc}") from exc
            named = [b for b in bodies if p.getBodyInfo(b, physicsClientId=cid)[0].decode() == robot.base]
            if not named:
                raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: no body "
                                  f"{robot.base!r} among the {len(bodies)} it loaded")
            body = named[0]
            for other in bodies:
                if other != body:
                    p.removeBody(other, physicsClientId=cid)
    n = p.getNumJoints(body, physicsClientId=cid)
    info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(n)]
    joint_index = {i[1].decode(): i[0] for i in info}
    link_index = {i[12].decode(): i[0] for i in info}
    missing = [j for j in robot.file_joint_names if j not in joint_index]
    if missing or any(info[joint_index[j]][2] != p.JOINT_REVOLUTE for j in robot.file_joint_names):
        bad = missing or [j for j in robot.file_joint_names if info[joint_index[j]][2] != p.JOINT_REVOLUTE]
        raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: joint(s) "
                          f"{', '.join(bad[:4])} missing or not revolute in its load")
    feet = []
    for leg in robot.legs:
        if leg.foot not in link_index:
            raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: no link "
                              f"{leg.foot!r} (foot of {leg.name})")
        feet.append(link_index[leg.foot])
    mass = sum(p.getDynamicsInfo(body, k, physicsClientId=cid)[0] for k in range(-1, n))
    if abs(mass - robot.mass) > MASS_TOLERANCE * robot.mass:
        raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: it loads "
                          f"{mass:.4g} kg, mujoco {robot.mass:.4g} kg")
    joints = [joint_index[j] for j in robot.file_joint_names]
    for link in range(-1, n):
        p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, lateralFriction=1.0,
                         spinningFriction=0.0, rollingFriction=0.0, restitution=0.0, physicsClientId=cid)
    p.changeDynamics(plane, -1, lateralFriction=1.0, restitution=0.0, physicsClientId=cid)
    for j, spec in zip(joints, robot.joints):
        p.changeDynamics(body, j, jointLowerLimit=spec.limits[0], jointUpperLimit=spec.limits[1], physicsClientId=cid)
    p.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints), physicsClientId=cid)
    dyn = p.getDynamicsInfo(body, -1, physicsClientId=cid)
    model = PybulletModel(robot=robot, body=body, plane=plane, joints=joints, feet=feet,
                          kp=np.array([j.kp for j in robot.joints]), kv=np.array([j.kv for j in robot.joints]),
                          tau_max=np.array([j.torque_limit for j in robot.joints]), z0=z0, dynamics_of=robot,
                          base_inertial=(tuple(dyn[3]), tuple(dyn[4])),
                          foot_points=np.array([leg.foot_point for leg in robot.legs], dtype=float))
    return model


def model_mass(backend, model) -> float:
    """Total mass PyBullet simulates for a loaded robot [kg]."""
    p, cid = backend._p, backend._client
    return float(sum(p.getDynamicsInfo(model.body, k, physicsClientId=cid)[0]
                     for k in range(-1, p.getNumJoints(model.body, physicsClientId=cid))))
