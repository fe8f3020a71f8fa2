"""Legged robots that gaitlab did not write: import of an MJCF or URDF model file.

:func:`import_robot` reads a model through MuJoCo's compiler (``mujoco.MjSpec``, which reads MJCF and URDF
alike) and finds, engine-neutrally described in an :class:`ImportedRobot`:

* the **floating base**: the body with a free joint, else the root body of the tree (URDF's root link);
* the **legs**: every subtree of the base that holds hinge joints and ends in a body that reaches the
  floor (its lowest point, at the initial pose, within a quarter of the body height of the robot's
  lowest point). In each subtree the foot is the end body reached through the most hinges (ties: the
  lowest); the leg's joints are the hinges on the path base -> foot, base outwards, any number of them;
* the **servos**: a position actuator of the file (MJCF ``position`` / ``general`` with an affine bias)
  gives kp, kv and the torque limit; else the torque limit is the file's (``effort`` of a URDF joint,
  ``gear x ctrlrange`` of an MJCF motor, a joint's ``actuatorfrcrange``), else ``g m reach`` (the torque
  that holds the whole robot on one leg at full reach), and kp = torque_limit / 0.2 rad, kv = 0.00625 s
  kp (the ratios of gaitlab's hexapod servos). ``kp``, ``kv``, ``torque_limit`` options override them;
* hinges off the leg chains and slide or ball joints are made rigid (reported by ``gaitlab robot inspect``).

Legs are named from their hip position (the first hinge's anchor, base frame, +x forward, +y left):
two per side ``FR RR RL FL``, three ``FR MR RR RL ML FL``, else ``R1 .. Rn, Ln .. L1`` (front to rear on
the right, rear to front on the left), and ordered around the body that way, as the parametric robots
(so the alternating leg groups of gaitlab's gaits are its diagonal pairs). A TOML leg map (option
``legs=FILE``) names the legs and their joints where the guess is wrong or ambiguous::

    [legs]
    FR = ["FR_hip_joint", "FR_upper_joint", "FR_lower_joint"]   # hinges, base outwards
    FL = ["FL_hip_joint", "FL_upper_joint", "FL_lower_joint"]
    [feet]           # optional: the foot body of a leg (default: the deepest body below its last joint)
    FR = "FR_toe"

The engines build their models from the file itself (``gaitlab.backends``): MuJoCo compiles MJCF and
URDF; PyBullet loads URDF, and MJCF through ``loadMJCF`` only where that is faithful (same mass, same
joints), else it refuses in one line; a joint's armature, which PyBullet does not model, it approximates
(the reflected rotor inertia added to the child link about the joint axis, flagged in validation reports).

Units: metres, kilograms, radians, newton-metres, seconds.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.robots.imported_model import (  # noqa: F401  (re-exported)
    DAMPING_RATIO,
    GRAVITY,
    SATURATION_ERROR,
    SPAWN_CLEARANCE,
    ImportedJoint,
    ImportedLeg,
    ImportedRobot,
    describe,
)


# ---------------------------------------------------------------------------------------------- reading
def _mujoco():
    # the GL platform is chosen when mujoco is first imported: headless EGL, as the MuJoCo backend sets it, so
    # that a model imported before the backend is loaded can still be rendered
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:  # the importer reads models through MuJoCo's compiler
        raise ConfigError(f"importing a model file needs mujoco (pip install 'gaitlab[mujoco]'): {exc}") from exc
    return mujoco


def model_format(path: str | os.PathLike) -> str:
    """``urdf`` or ``mjcf`` from the file name (``.urdf``; ``.xml`` / ``.mjcf``)."""
    return "urdf" if str(path).lower().endswith(".urdf") else "mjcf"


def load_spec(path: str | os.PathLike):
    """``mujoco.MjSpec`` of the file (static links kept as bodies: a URDF foot on a fixed joint stays a
    body); ConfigError in one line if MuJoCo cannot read it."""
    mujoco = _mujoco()
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:
        raise ConfigError(f"mujoco cannot read {path}: {_one_line(exc)}") from exc
    spec.compiler.fusestatic = False
    return spec


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def compile_spec(spec, path) -> object:
    try:
        return spec.compile()
    except Exception as exc:
        raise ConfigError(f"mujoco cannot compile {path}: {_one_line(exc)}") from exc


def find_base(spec, model) -> tuple[str, bool]:
    """(base body name, whether it has a free joint already)."""
    mujoco = _mujoco()
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            return model.body(int(model.jnt_bodyid[j])).name, True
    roots = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    roots = [b for b in roots if any(model.body_parentid[c] == b for c in range(model.nbody))] or roots
    if not roots:
        raise ConfigError("the model has no body")
    heaviest = max(roots, key=lambda b: model.body_subtreemass[b])
    return model.body(heaviest).name, False


def _geom_lowest(model, data, g: int) -> float:
    """Lowest world z of geom ``g`` [m] (its bounding box in the geom frame, turned to the world)."""
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    rot = data.geom_xmat[g].reshape(3, 3)
    return float(data.geom_xpos[g, 2] + rot[2] @ c - np.abs(rot[2]) @ h)


def _collides(model, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _leg_names(mounts: np.ndarray) -> tuple[list[int], list[str]]:
    """Order around the body and names of legs with (L, 3) hip positions (see the module docstring)."""
    right = [i for i in range(len(mounts)) if mounts[i, 1] < 0]
    left = [i for i in range(len(mounts)) if mounts[i, 1] > 0]
    right.sort(key=lambda i: -mounts[i, 0])  # front to rear
    left.sort(key=lambda i: -mounts[i, 0])
    names: dict[int, str] = {}
    for side, legs in (("R", right), ("L", left)):
        n = len(legs)
        letters = {1: ["F"], 2: ["F", "R"], 3: ["F", "M", "R"]}.get(n)
        for k, i in enumerate(legs):
            names[i] = f"{letters[k]}{side}" if letters else f"{side}{k + 1}"
    order = right + left[::-1]
    return order, [names[i] for i in order]


def _read_leg_map(path: str) -> tuple[dict[str, list[str]], dict[str, str]]:
    import tomllib

    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"leg map {path}: {_one_line(exc)}") from exc
    legs, feet = data.get("legs"), data.get("feet", {})
    if not isinstance(legs, dict) or not legs or not all(
            isinstance(v, list) and v and all(isinstance(x, str) for x in v) for v in legs.values()):
        raise ConfigError(f"leg map {path}: expected a [legs] table of NAME = [\"joint\", ...] lists")
    if not isinstance(feet, dict) or not all(isinstance(v, str) for v in feet.values()):
        raise ConfigError(f"leg map {path}: [feet] must map leg names to body names")
    unknown = set(data) - {"legs", "feet"}
    if unknown:
        raise ConfigError(f"leg map {path}: unknown table(s) {', '.join(sorted(unknown))}; tables: legs, feet")
    return legs, feet


def import_robot(path: str | None = None, legs: str | None = None, kp: float | None = None, kv: float | None = None,
                 torque_limit: float | None = None, pose: list | None = None, name: str | None = None) -> ImportedRobot:
    """Read the legged robot in the MJCF or URDF file ``path`` (see the module docstring).

    Args:
        path: the model file (``.xml`` / ``.mjcf``: MJCF; ``.urdf``).
        legs: a TOML leg map (see the module docstring) instead of the automatic leg detection.
        kp, kv, torque_limit: servo gain [N m/rad], damping [N m s/rad] and torque limit [N m] of every
            joint, instead of the file's or the derived ones.
        name: the robot's name (default: the file's stem).
    """
    if not isinstance(path, str) or not path:
        raise ConfigError("robot 'imported': option 'path' must name a model file")
    p = Path(path).expanduser()
    if not p.is_file():
        raise ConfigError(f"robot model file {path} does not exist")
    for what, v in (("kp", kp), ("kv", kv), ("torque_limit", torque_limit)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0):
            raise ConfigError(f"robot {path}: option {what!r} must be a number >= 0, got {v!r}")
    mujoco = _mujoco()
    p = p.resolve()
    spec = load_spec(p)
    model = compile_spec(spec, p)
    base, has_free = find_base(spec, model)
    if not has_free:  # analyse it as it will be simulated: floating
        spec.body(base).add_freejoint()
        model = compile_spec(spec, p)
    b0 = model.body(base).id
    data = mujoco.MjData(model)
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    # initial pose: every hinge at zero moved into its range
    for j in range(model.njnt):
        if model.jnt_type[j] == hinge and model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = min(max(0.0, lo), hi)
    mujoco.mj_forward(model, data)

    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)
    body_hinges = {b: [j for j in range(model.njnt) if model.jnt_bodyid[j] == b and model.jnt_type[j] == hinge]
                   for b in range(model.nbody)}

    def subtree(b: int) -> list[int]:
        out, stack = [], [b]
        while stack:
            x = stack.pop()
            out.append(x)
            stack.extend(children.get(x, []))
        return out

    def path_to(b: int) -> list[int]:  # bodies from below the base to b
        out = []
        while b != b0:
            out.append(b)
            b = int(model.body_parentid[b])
        return out[::-1]

    geoms_of = {b: [g for g in range(model.ngeom) if model.geom_bodyid[g] == b] for b in range(model.nbody)}

    def lowest(bodies) -> float:
        zs = [_geom_lowest(model, data, g) for b in bodies for g in geoms_of[b] if _collides(model, g)]
        return min(zs) if zs else math.inf

    robot_bodies = subtree(b0)
    min_z = lowest(robot_bodies)
    if not math.isfinite(min_z):
        raise ConfigError(f"{p.name}: the robot has no collision geometry")
    base_z = float(data.xpos[b0, 2])
    reach_tol = 0.25 * max(base_z - min_z, 1e-3)

    notes: list[str] = []
    chains: list[tuple[list[int], int]] = []  # (hinge joint ids base outwards, foot body)
    if legs is not None:
        leg_map, feet_map = _read_leg_map(legs)
        names_given = list(leg_map)
        for leg_name, jnames in leg_map.items():
            ids = []
            for jn in jnames:
                try:
                    j = model.joint(jn).id
                except KeyError:
                    raise ConfigError(f"leg map {legs}: leg {leg_name}: no joint {jn!r} in {p.name}") from None
                if model.jnt_type[j] != hinge:
                    raise ConfigError(f"leg map {legs}: leg {leg_name}: joint {jn!r} is not a hinge")
                ids.append(j)
            if leg_name in feet_map:
                try:
                    foot = model.body(feet_map[leg_name]).id
                except KeyError:
                    raise ConfigError(f"leg map {legs}: leg {leg_name}: no body {feet_map[leg_name]!r}") from None
            else:
                below = subtree(int(model.jnt_bodyid[ids[-1]]))
                foot = max(below, key=lambda b: (len(path_to(b)), -lowest([b])))
            chains.append((ids, foot))
    else:
        names_given = None
        for top in children.get(b0, []):
            leaves = [b for b in subtree(top) if not children.get(b)]
            best = None
            for leaf in leaves:
                hinges = [j for b in path_to(leaf) for j in body_hinges[b]]
                if not hinges:
                    continue
                key = (len(hinges), -lowest([leaf]))
                if best is None or key > best[0]:
                    best = (key, hinges, leaf)
            if best is None:
                continue
            _, hinges, leaf = best
            if lowest([leaf]) - min_z > reach_tol:
                notes.append(f"body {model.body(leaf).name!r} ends a chain of hinges but does not reach the floor: "
                             "not a leg")
                continue
            chains.append((hinges, leaf))
    if not chains:
        raise ConfigError(f"{p.name}: no legs found (chains of hinge joints from the base {base!r} to bodies that "
                          "reach the floor); give a leg map (option legs=FILE.toml)")
    if pose is not None:  # the standing pose given: the geometry below is measured in it
        n_j = sum(len(ids) for ids, _ in chains)
        per_leg = {len(ids) for ids, _ in chains}
        if not (isinstance(pose, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and math.isfinite(x) for x in pose)
                and (len(pose) == n_j or (len(per_leg) == 1 and len(pose) in per_leg))):
            raise ConfigError(f"robot {p.name}: option 'pose' must be a list of {n_j} angles [rad] (or "
                              f"{'/'.join(map(str, sorted(per_leg)))} for one leg, repeated), got {pose!r}")
        pose_of = {}
        # gaitlab's leg order is known only once the legs are named: order the chains first
        pre_mounts = (np.array([data.xanchor[ids[0]] - data.xpos[b0] for ids, _ in chains])
                      @ data.xmat[b0].reshape(3, 3))
        pre_order = list(range(len(chains))) if names_given is not None else _leg_names(pre_mounts)[0]
        flat = [j for i in pre_order for j in chains[i][0]]
        values = list(pose) if len(pose) == n_j else list(pose) * len(chains)
        for j, v in zip(flat, values):
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-math.inf, math.inf)
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise ConfigError(f"robot {p.name}: option 'pose': {v} rad is outside the range of joint "
                                  f"{model.joint(j).name!r} [{lo:.4g}, {hi:.4g}]")
            pose_of[j] = float(v)
            data.qpos[model.jnt_qposadr[j]] = v
        mujoco.mj_forward(model, data)
        min_z = lowest(robot_bodies)
        base_z = float(data.xpos[b0, 2])
    else:
        pose_of = {}
    mounts = np.array([data.xanchor[ids[0]] - data.xpos[b0] for ids, _ in chains])
    r_base = data.xmat[b0].reshape(3, 3)
    mounts = mounts @ r_base  # into the base frame
    if names_given is not None:
        order, leg_names = list(range(len(chains))), names_given
    else:
        if np.any(np.abs(mounts[:, 1]) < 1e-6):
            bad = [model.joint(chains[i][0][0]).name for i in range(len(chains)) if abs(mounts[i, 1]) < 1e-6]
            raise ConfigError(f"{p.name}: cannot tell the side of the leg(s) starting at {', '.join(bad)} (on the "
                              "midline y = 0); give a leg map (option legs=FILE.toml)")
        order, leg_names = _leg_names(mounts)

    # servos of the file
    act_of: dict[int, int] = {}
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            act_of[int(model.actuator_trnid[a, 0])] = a
    reach = max(float(np.linalg.norm(data.xpos[foot] - data.xanchor[ids[0]])) for ids, foot in chains)
    fmt = model_format(p)

    def servo(j: int) -> tuple[float, float, float, str]:
        if j in act_of:
            a = act_of[j]
            gear = abs(float(model.actuator_gear[a, 0])) or 1.0
            if int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE) and model.actuator_biasprm[a, 1] < 0:
                k = float(model.actuator_gainprm[a, 0]) * gear
                d = max(0.0, -float(model.actuator_biasprm[a, 2]) * gear)
                tau = (float(np.max(np.abs(model.actuator_forcerange[a]))) * gear if model.actuator_forcelimited[a]
                       else None)
                if tau is None and model.jnt_actfrclimited[j]:
                    tau = float(np.max(np.abs(model.jnt_actfrcrange[j])))
                return k, d, tau if tau is not None else k * math.pi, "file position actuator"
            if int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE) and model.actuator_ctrllimited[a]:
                tau = gear * float(np.max(np.abs(model.actuator_ctrlrange[a]))) * float(model.actuator_gainprm[a, 0])
                return tau / SATURATION_ERROR, DAMPING_RATIO * tau / SATURATION_ERROR, tau, "file motor"
        if model.jnt_actfrclimited[j] and np.max(np.abs(model.jnt_actfrcrange[j])) > 0:
            tau = float(np.max(np.abs(model.jnt_actfrcrange[j])))
            return (tau / SATURATION_ERROR, DAMPING_RATIO * tau / SATURATION_ERROR, tau,
                    "URDF effort" if fmt == "urdf" else "joint actuatorfrcrange")
        tau = GRAVITY * float(model.body_subtreemass[b0]) * reach
        return tau / SATURATION_ERROR, DAMPING_RATIO * tau / SATURATION_ERROR, tau, "derived"

    legs_out, joints_out, used = [], [], set()
    for i, leg_name in zip(order, leg_names):
        ids, foot = chains[i]
        used.update(ids)
        for j in ids:
            lo, hi = (model.jnt_range[j] if model.jnt_limited[j] else (-math.pi, math.pi))
            k, d, tau, source = servo(j)
            if kp is not None or kv is not None or torque_limit is not None:
                source = "option"
                k = float(kp) if kp is not None else k
                d = float(kv) if kv is not None else d
                tau = float(torque_limit) if torque_limit is not None else tau
            q0 = pose_of.get(j, min(max(0.0, float(lo)), float(hi)))
            joints_out.append(ImportedJoint(f"{leg_name}.{model.joint(j).name}", model.joint(j).name,
                                            (float(lo), float(hi)), float(k), float(d), float(tau), source, q0,
                                            armature=float(model.dof_armature[model.jnt_dofadr[j]]),
                                            damping=float(model.dof_damping[model.jnt_dofadr[j]])))
        # the foot point: the lowest end of the foot body's collision geoms (a capsule's or cylinder's ends)
        cands = []
        for g in geoms_of[foot] or []:
            if not _collides(model, g):
                continue
            c, rot = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
            if int(model.geom_type[g]) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
                half = float(model.geom_size[g, 1])
                cands += [c + rot[:, 2] * half, c - rot[:, 2] * half]
            else:
                cands.append(c.copy())
        point = min(cands, key=lambda x: x[2]) if cands else data.xpos[foot].copy()
        r_foot = data.xmat[foot].reshape(3, 3)
        local = r_foot.T @ (point - data.xpos[foot])
        radius = max([float(np.linalg.norm(data.geom_xpos[g] - point) + model.geom_rbound[g])
                      for g in geoms_of[foot] if _collides(model, g)] or [0.02])
        legs_out.append(ImportedLeg(leg_name, tuple(model.joint(j).name for j in ids), model.body(foot).name or f"#{foot}",
                                    tuple(float(x) for x in mounts[i]), tuple(float(x) for x in local), radius,
                                    mass=float(model.body_subtreemass[path_to(foot)[0]])))
    rigid = []
    for j in range(model.njnt):
        t = int(model.jnt_type[j])
        if t == int(mujoco.mjtJoint.mjJNT_FREE) or j in used:
            continue
        why = "not on a leg chain" if t == hinge else "not a hinge"
        rigid.append((model.joint(j).name, why))
    notes += [f"joint {n!r} made rigid: {why}" for n, why in rigid]
    return ImportedRobot(
        name=name or p.stem, path=str(p), format=fmt, base=base, base_has_freejoint=has_free,
        legs=tuple(legs_out), joints=tuple(joints_out), mass=float(model.body_subtreemass[b0]),
        spawn_height=float(base_z - min_z + SPAWN_CLEARANCE),
        base_com=tuple(float(x) for x in model.body_ipos[b0]), rigid=tuple(rigid), notes=tuple(notes),
        armature=max(float(model.dof_armature[model.jnt_dofadr[j]]) for j in used))


def urdf_with_rigid_joints(robot, tmp: str) -> str:
    """The path of ``robot``'s URDF (an ImportedRobot), or of a copy in folder ``tmp`` with its rigid joints
    fixed and its mesh paths absolute (what the engines load)."""
    rigid = {n for n, _ in robot.rigid}
    if not rigid:
        return robot.path
    import xml.etree.ElementTree as ET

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


__all__ = ["ImportedJoint", "ImportedLeg", "ImportedRobot", "describe", "import_robot", "urdf_with_rigid_joints"]
