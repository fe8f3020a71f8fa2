"""PyBullet models of robots imported from a model file (:mod:`gaitlab.robots.imported`).

A URDF is loaded as it is (its meshes found next to it; joints gaitlab keeps rigid turned into fixed joints
in a copy); an MJCF through ``loadMJCF`` (of a copy with its defaults written out,
:mod:`gaitlab.backends.mjcf_flat`) only where PyBullet's loader is faithful to it: the same total mass
(within 1 %) and every leg joint as a revolute joint. Otherwise the build raises a ConfigError that says
why. Servos are gaitlab's PD law with the gains of the import, as for the parametric robots.

Joint armature (a rotor's reflected inertia, MuJoCo's ``armature``), which PyBullet does not model, is
approximated by :func:`add_armature`: added to the child link's rotational inertia about the joint axis.
The joint's own diagonal entry of the mass matrix then gains exactly the armature, as in MuJoCo; what
differs is that the added inertia also turns with the parent link (MuJoCo's armature acts on the joint's
relative speed only), coupling it into the joints above and the base (docs/robot.md). The model says so in
``PybulletModel.approximations``, which validation reports print.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.robots.imported import urdf_with_rigid_joints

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


#: The note a model with approximated armature carries (validation reports print it).
ARMATURE_NOTE = "armature approximated on PyBullet"


def add_armature(p, cid: int, body: int, joints: list[int], armature: list[float]) -> float:
    """Add each joint's armature [kg m^2] to its child link's inertia about the joint axis, in place.

    The term is the rank-one ``armature a a^T`` (``a`` the unit joint axis), added to the first link below
    the joint that has mass (``loadMJCF`` gives a joint a massless link of its own). PyBullet keeps a link's
    inertia as a diagonal in its inertial frame, so the term goes on the diagonal as ``armature a_k^2 /
    sum_k a_k^4``: the inertia about the joint axis, ``a^T I a``, gains exactly ``armature``, as MuJoCo's
    mass-matrix diagonal does (an axis along a principal axis of the link gets the exact term). The tensor
    may then break the triangle inequality of a rigid body (PyBullet's forward dynamics accept it; its
    inverse-dynamics calls such as ``calculateMassMatrix`` do not).

    Returns the largest armature added [kg m^2] (0 if none).
    """
    info = [p.getJointInfo(body, k, physicsClientId=cid) for k in range(p.getNumJoints(body, physicsClientId=cid))]
    added = 0.0
    for j, arm in zip(joints, armature):
        if arm <= 0:
            continue
        target = j
        while p.getDynamicsInfo(body, target, physicsClientId=cid)[0] <= 0:
            below = [i[0] for i in info if i[16] == target and i[2] == p.JOINT_FIXED]
            if len(below) != 1:
                target = j
                break
            target = below[0]
        frame = p.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)[5]
        inertial = p.getLinkState(body, target, computeForwardKinematics=1, physicsClientId=cid)[1]
        axis = np.asarray(info[j][13], dtype=float)
        world = np.asarray(p.getMatrixFromQuaternion(frame), dtype=float).reshape(3, 3) @ (axis / np.linalg.norm(axis))
        a = np.asarray(p.getMatrixFromQuaternion(inertial), dtype=float).reshape(3, 3).T @ world
        extra = arm * a**2 / float(np.sum(a**4))
        dyn = p.getDynamicsInfo(body, target, physicsClientId=cid)
        p.changeDynamics(body, target, localInertiaDiagonal=list(np.asarray(dyn[2], dtype=float) + extra),
                         physicsClientId=cid)
        added = max(added, float(arm))
    return added


def _unnamed_foot(p, cid: int, body: int, info: list, last_joint: int) -> int | None:
    """The PyBullet link of an unnamed MJCF foot body below the leg's last joint (link ``last_joint``):
    ``loadMJCF`` gives a body with a joint a link of its own for the joint and the body's geoms a fixed
    child link, so the foot is the end of the fixed links below the joint's (None if they branch)."""
    link = last_joint
    while True:
        below = [i[0] for i in info if i[16] == link and i[2] == p.JOINT_FIXED]
        if not below:
            return link
        if len(below) > 1:
            return None
        link = below[0]


def _mujoco_masses(p, cid: int, body: int, info: list, robot) -> bool:
    """Set the link masses of an MJCF loaded by ``loadMJCF`` to MuJoCo's compile of the file, in place.

    ``loadMJCF`` ignores the file's ``density`` and ``mass`` attributes of some forms (Gymnasium's ant loads
    200 times too heavy). Each PyBullet link that carries mass is matched to the MuJoCo body it came from
    (by the body's name, else the joint that made the link, else its parent link's), and the links of a
    body are scaled together to that body's mass, their inertias with them (the same shapes at another
    density). Returns False where a link cannot be matched (the load is then left as it is)."""
    from gaitlab.robots.imported import compile_spec, load_spec

    model = compile_spec(load_spec(robot.path), robot.path)
    bodies = {model.body(b).name: b for b in range(model.nbody) if model.body(b).name}
    joints = {model.joint(j).name: int(model.jnt_bodyid[j]) for j in range(model.njnt) if model.joint(j).name}
    of: dict[int, int] = {-1: bodies.get(robot.base, -1)}
    for k, i in enumerate(info):  # parents come before children in PyBullet's link order
        name, jname, parent = i[12].decode(), i[1].decode(), i[16]
        of[k] = bodies.get(name, joints.get(jname, of.get(parent, -1)))
    masses = {k: p.getDynamicsInfo(body, k, physicsClientId=cid)[0] for k in of}
    heavy = [k for k in of if masses[k] > 0]
    if any(of[k] < 0 for k in heavy):
        return False
    for b in {of[k] for k in heavy}:
        links = [k for k in heavy if of[k] == b]
        scale = float(model.body_mass[b]) / sum(masses[k] for k in links)
        for k in links:
            inertia = np.asarray(p.getDynamicsInfo(body, k, physicsClientId=cid)[2], dtype=float)
            p.changeDynamics(body, k, mass=masses[k] * scale, localInertiaDiagonal=list(inertia * scale),
                             physicsClientId=cid)
    return True


def load_body(p, cid: int, robot, z0: float = 1.0) -> int:
    """Load ``robot``'s model file into PyBullet client ``cid`` as it is (its URDF with the rigid joints
    fixed, or its MJCF through ``loadMJCF``, the other bodies of the file removed) -> the body id."""
    with tempfile.TemporaryDirectory() as tmp:
        if robot.format == "urdf":
            try:
                return p.loadURDF(urdf_with_rigid_joints(robot, tmp), [0, 0, z0], [0, 0, 0, 1],
                                  flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
            except p.error as exc:
                raise ConfigError(f"pybullet cannot load {robot.path}: {exc}") from exc
        from gaitlab.backends.mjcf_flat import flatten_mjcf

        try:  # PyBullet's loader does not apply MJCF defaults: a copy with them written out
            flat = flatten_mjcf(robot.path, os.path.join(tmp, os.path.basename(robot.path)))
            bodies = p.loadMJCF(flat, physicsClientId=cid)
        except (p.error, ET.ParseError) as exc:
            raise ConfigError(f"pybullet cannot load {robot.path}: {exc}") from exc
    named = [b for b in bodies if p.getBodyInfo(b, physicsClientId=cid)[0].decode() == robot.base]
    if not named:
        raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: no body "
                          f"{robot.base!r} among the {len(bodies)} it loaded")
    for other in bodies:
        if other != named[0]:
            p.removeBody(other, physicsClientId=cid)
    return named[0]


def build_imported(backend, robot):
    """Load an imported robot into ``backend`` (a PybulletBackend) -> PybulletModel."""
    from gaitlab.backends.pybullet_model import PybulletModel

    if not all(robot.present):
        raise ConfigError("removing a leg of an imported robot is not supported")
    p = backend._p
    cid = backend._connect()
    plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
    z0 = robot.spawn_height
    body = load_body(p, cid, robot, z0)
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
        if leg.foot.startswith("#") and leg.foot not in link_index:  # an unnamed foot body of an MJCF
            foot = _unnamed_foot(p, cid, body, info, joint_index[leg.joints[-1]])
            if foot is not None:
                link_index[leg.foot] = foot
        if leg.foot not in link_index:
            raise ConfigError(f"pybullet cannot load {os.path.basename(robot.path)} faithfully: no link "
                              f"{leg.foot!r} (foot of {leg.name})")
        feet.append(link_index[leg.foot])
    mass = sum(p.getDynamicsInfo(body, k, physicsClientId=cid)[0] for k in range(-1, n))
    rescaled = False
    if robot.format == "mjcf" and abs(mass - robot.mass) > MASS_TOLERANCE * robot.mass:
        loaded = mass
        if _mujoco_masses(p, cid, body, info, robot):
            mass = sum(p.getDynamicsInfo(body, k, physicsClientId=cid)[0] for k in range(-1, n))
            rescaled = f"link masses set to MuJoCo's (loadMJCF made {loaded:.4g} kg of it), inertias scaled with them"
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
    arm = add_armature(p, cid, body, joints, [j.armature for j in robot.joints])
    approximations = ((f"{ARMATURE_NOTE} (reflected rotor inertia, up to {arm:g} kg m^2, added to the child "
                       "link about the joint axis)",) if arm > 0 else ()) + ((rescaled,) if rescaled else ())
    # the file's passive joint damping, where PyBullet's load dropped it, joins the servo's damping term
    kv = np.array([j.kv + (j.damping if info[k][6] == 0 else 0.0) for j, k in zip(robot.joints, joints)])
    dyn = p.getDynamicsInfo(body, -1, physicsClientId=cid)
    model = PybulletModel(robot=robot, body=body, plane=plane, joints=joints, feet=feet,
                          kp=np.array([j.kp for j in robot.joints]), kv=kv,
                          tau_max=np.array([j.torque_limit for j in robot.joints]), z0=z0, dynamics_of=robot,
                          base_inertial=(tuple(dyn[3]), tuple(dyn[4])),
                          foot_points=np.array([leg.foot_point for leg in robot.legs], dtype=float),
                          approximations=approximations)
    return model


def model_mass(backend, model) -> float:
    """Total mass PyBullet simulates for a loaded robot [kg]."""
    p, cid = backend._p, backend._client
    return float(sum(p.getDynamicsInfo(model.body, k, physicsClientId=cid)[0]
                     for k in range(-1, p.getNumJoints(model.body, physicsClientId=cid))))
