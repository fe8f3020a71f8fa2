"""Offscreen rendering of MuJoCo models (``MujocoBackend.render``), headless through EGL or OSMesa.

Each frame sets the kinematic state (base pose, joint angles) of a private copy of the evaluated model
and draws it with ``mujoco.Renderer``; the physics is never stepped, so the drawn episode is the scored
one. The copy gets the render settings (frame buffer size, field of view, quality, colours of the damage
from :mod:`gaitlab.robots.marks`); a floor grid and the stumps of removed legs are added to the scene
as decorative geoms each frame.

``MUJOCO_GL`` picks the GL platform (``egl`` by default in gaitlab, ``osmesa`` as an alternative); on a
machine without a GPU Mesa's software renderer takes about 15 ms of CPU a frame at 320x240 in the
``fast`` quality (no shadow map, no multisampling, no reflections, coarse tessellation;
docs/performance.md).
"""

from __future__ import annotations

import copy
import os

import numpy as np

from gaitlab.engine.render import (
    FLOOR_RGBA,
    GRID_MAJOR,
    GRID_MAJOR_RGBA,
    GRID_RGBA,
    GRID_STEP,
    CameraPath,
    FrameStates,
    RenderOptions,
    RenderUnavailable,
)
from gaitlab.robots.marks import STUMP, STUMP_RADIUS, damage_colors

#: Half-extents of the floor grid drawn around the camera target [m]: the fine lines, the major lines
#: (fine lines far away would only show as moire).
GRID_HALF, MAJOR_HALF = 1.2, 4.0
#: Extra scene geoms allowed for the grid and the stumps.
EXTRA_GEOMS = 2 * int(2 * GRID_HALF / GRID_STEP + 2) + 2 * int(2 * MAJOR_HALF / GRID_MAJOR + 2) + 16


def unavailable_message(exc: BaseException) -> str:
    """One line saying why MuJoCo cannot render here (``exc``: what creating its GL context raised)."""
    gl = os.environ.get("MUJOCO_GL", "egl")
    return (f"MuJoCo cannot render offscreen with MUJOCO_GL={gl} ({type(exc).__name__}: {exc}); headless rendering "
            "needs libEGL with Mesa (Debian: libegl1 libegl-mesa0) for MUJOCO_GL=egl, or libosmesa6 for "
            "MUJOCO_GL=osmesa")


def _render_model(mujoco, model, options: RenderOptions, fovy: float):
    """A copy of the MjModel with the render settings (the evaluated model is left as it is)."""
    m = copy.copy(model)
    vis = m.vis
    vis.global_.offwidth = max(int(vis.global_.offwidth), options.width)
    vis.global_.offheight = max(int(vis.global_.offheight), options.height)
    vis.global_.fovy = fovy
    high = options.quality == "high"
    vis.quality.shadowsize = 4096 if high else 0
    vis.quality.offsamples = 4 if high else 0
    if not high:  # coarser capsules and spheres, one floor quad: a third less software rasterisation, alike at 320x240
        vis.quality.numslices, vis.quality.numstacks, vis.quality.numquads = 12, 6, 1
    vis.headlight.ambient[:] = (0.3, 0.3, 0.3)
    vis.headlight.diffuse[:] = (0.25, 0.25, 0.25)
    if m.nlight:
        # directional: it lights wherever the robot walks (the model's light is a spot above the origin)
        if hasattr(m, "light_type"):  # MuJoCo >= 3.3
            m.light_type[:] = int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        else:
            m.light_directional[:] = 1
        m.light_castshadow[:] = 1 if high else 0
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor >= 0:
        m.geom_rgba[floor] = FLOOR_RGBA
    return m


def _paint(mujoco, m, robot, intact) -> np.ndarray:
    """Colour the robot's geoms (by their MJCF names) for ``robot``'s damage; returns the (K, 3) stump mounts."""
    colors = damage_colors(robot, intact)

    def put(name, rgba):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid >= 0:
            m.geom_rgba[gid] = rgba

    put("torso", colors.torso)
    for i, leg_name in enumerate(robot.leg_names):
        for j, kind in enumerate(("coxa", "femur", "tibia")):
            put(f"{leg_name}.{kind}", colors.links[i, j])
        put(f"{leg_name}.foot", colors.feet[i])
    return colors.stumps


def _qpos_addresses(mujoco, m, robot) -> tuple[int, np.ndarray]:
    """qpos address of the free joint and (J',) addresses of the present joints (robot order)."""
    free = np.flatnonzero(m.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))
    if free.size == 0:
        raise ValueError("the model has no free joint for the robot's base")
    names = np.array(robot.joint_names)[robot.joint_present]
    addr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names], dtype=int)
    return int(m.jnt_qposadr[free[0]]), addr


class _Decorations:
    """Decorative scene geoms: floor grid lines around the camera target (a darker line every GRID_MAJOR m,
    reaching further) and red spheres at the mounts of removed legs."""

    def __init__(self, mujoco):
        self.mj = mujoco
        self.minor = np.array(GRID_RGBA, dtype=np.float32)
        self.major = np.array(GRID_MAJOR_RGBA, dtype=np.float32)
        self.stump = np.array(STUMP, dtype=np.float32)
        self.zero, self.eye = np.zeros(3), np.eye(3).ravel()
        self.stump_size = np.array([STUMP_RADIUS, 0.0, 0.0])

    def _lines(self, scene, center, step: float, half: float, rgba, width: float, skip: float | None) -> None:
        mj = self.mj
        line = int(mj.mjtGeom.mjGEOM_LINE)
        z = 5e-4  # just above the floor
        n = int(round(half / step))
        for axis in (0, 1):
            other = 1 - axis
            lo = round(center[other] / step) * step - half
            for k in range(int(round(center[axis] / step)) - n, int(round(center[axis] / step)) + n + 1):
                c = k * step
                if skip is not None and abs(c / skip - round(c / skip)) < 1e-6:
                    continue  # a major line goes there
                if scene.ngeom >= scene.maxgeom:
                    return
                a, b = np.empty(3), np.empty(3)
                a[axis] = b[axis] = c
                a[other], b[other] = lo, lo + 2 * half
                a[2] = b[2] = z
                g = scene.geoms[scene.ngeom]
                mj.mjv_initGeom(g, line, self.zero, self.zero, self.eye, rgba)
                mj.mjv_connector(g, line, width, a, b)
                scene.ngeom += 1

    def add(self, scene, center: np.ndarray, stumps: np.ndarray, base_pos: np.ndarray, base_rot: np.ndarray) -> None:
        self._lines(scene, center, GRID_STEP, GRID_HALF, self.minor, 1.2, GRID_MAJOR)
        self._lines(scene, center, GRID_MAJOR, MAJOR_HALF, self.major, 2.5, None)
        sphere = int(self.mj.mjtGeom.mjGEOM_SPHERE)
        for mount in stumps:
            if scene.ngeom >= scene.maxgeom:
                return
            self.mj.mjv_initGeom(scene.geoms[scene.ngeom], sphere, self.stump_size, base_pos + base_rot @ mount,
                                 self.eye, self.stump)
            scene.ngeom += 1


def render_frames(mujoco, model, states: FrameStates, camera: CameraPath, options: RenderOptions) -> np.ndarray:
    """(F, H, W, 3) uint8 frames of ``states`` drawn on a copy of ``model`` (a MujocoModel) with ``camera``."""
    m = _render_model(mujoco, model.model, options, camera.fovy)
    free, jadr = _qpos_addresses(mujoco, m, model.robot)
    jp = np.asarray(states.robot.joint_present)
    try:
        renderer = mujoco.Renderer(m, options.height, options.width, max_geom=m.ngeom + EXTRA_GEOMS)
    except Exception as exc:  # no EGL / OSMesa library, no display for GLFW, ...
        raise RenderUnavailable(unavailable_message(exc)) from exc
    try:
        data = mujoco.MjData(m)
        cam = mujoco.MjvCamera()
        cam.type = int(mujoco.mjtCamera.mjCAMERA_FREE)
        cam.distance, cam.azimuth, cam.elevation = camera.distance, camera.azimuth, camera.elevation
        opt = mujoco.MjvOption()
        high = options.quality == "high"
        frames = np.empty((len(states), options.height, options.width, 3), dtype=np.uint8)
        painted = None
        deco = _Decorations(mujoco)
        torso = int(m.jnt_bodyid[np.flatnonzero(m.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))[0]])
        stumps = np.zeros((0, 3))
        for f in range(len(states)):
            robot = states.robot_at(f)
            if robot is not painted:
                stumps = _paint(mujoco, m, robot, states.intact)
                painted = robot
            data.qpos[free:free + 3] = states.base_pos[f]
            data.qpos[free + 3:free + 7] = states.base_quat[f]
            data.qpos[jadr] = states.joint_pos[f][jp]
            mujoco.mj_kinematics(m, data)
            mujoco.mj_camlight(m, data)
            cam.lookat[:] = camera.lookat[f]
            renderer.update_scene(data, camera=cam, scene_option=opt)
            scene = renderer.scene
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = high
            scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = high
            scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
            deco.add(scene, camera.lookat[f], stumps, data.xpos[torso], data.xmat[torso].reshape(3, 3))
            renderer.render(out=frames[f])
    finally:
        renderer.close()
    return frames


def view(mujoco, model, states: FrameStates, speed: float = 1.0, loop: bool = True) -> None:
    """Replay ``states`` on a copy of ``model`` (a MujocoModel) in MuJoCo's interactive passive viewer, in
    real time x ``speed``, until the window is closed (or once through when ``loop`` is False). Needs a
    display (GLFW)."""
    import time

    import mujoco.viewer

    m = copy.copy(model.model)
    free, jadr = _qpos_addresses(mujoco, m, model.robot)
    jp = np.asarray(states.robot.joint_present)
    _paint(mujoco, m, states.robot, states.intact)
    data = mujoco.MjData(m)
    with mujoco.viewer.launch_passive(m, data) as handle:
        while handle.is_running():
            start = time.perf_counter()
            for f in range(len(states)):
                if not handle.is_running():
                    return
                data.qpos[free:free + 3] = states.base_pos[f]
                data.qpos[free + 3:free + 7] = states.base_quat[f]
                data.qpos[jadr] = states.joint_pos[f][jp]
                mujoco.mj_forward(m, data)
                handle.sync()
                wait = states.t[f] / speed - (time.perf_counter() - start)
                if wait > 0:
                    time.sleep(wait)
            if not loop:
                return
