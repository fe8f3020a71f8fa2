"""Offscreen rendering of PyBullet models (``PybulletBackend.render``) with PyBullet's TinyRenderer (CPU).

The robot is loaded from the same URDF into a physics client of its own (DIRECT mode), next to a floor
with a checker texture (``pybullet_data``'s plane); each frame resets the base pose and joint angles and
takes ``getCameraImage``. The evaluation's client is not touched and nothing is stepped, so the drawn
episode is the scored one. The camera follows MuJoCo's free-camera convention (:class:`CameraPath`), so a
side-by-side clip shows both engines from the same point of view.
"""

from __future__ import annotations

import os
import tempfile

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
)
from gaitlab.robots.marks import STUMP, STUMP_RADIUS, damage_colors

#: Near and far clipping planes [m].
NEAR, FAR = 0.01, 50.0
#: Texture pixels per metre of floor (pybullet_data's plane maps one texture repeat to 1 m).
TEXTURE_PX = 400


def grid_texture() -> np.ndarray:
    """(N, N, 3) uint8 texture of one metre of floor: the grid of :mod:`gaitlab.engine.render` (lines on the
    cell edges, so repeats join seamlessly)."""
    n = TEXTURE_PX
    img = np.empty((n, n, 3), dtype=np.uint8)
    img[:] = np.round(np.array(FLOOR_RGBA[:3]) * 255).astype(np.uint8)
    for step, rgba, half in ((GRID_STEP, GRID_RGBA, 1), (GRID_MAJOR, GRID_MAJOR_RGBA, 2)):
        color = np.round(np.array(rgba[:3]) * 255).astype(np.uint8)
        for k in range(int(round(1 / step))):
            c = int(round(k * step * n))
            rows = np.arange(c - half, c + half) % n
            img[rows, :] = color
            img[:, rows] = color
    return img


def _floor_texture(p, cid: int, plane: int, folder: str) -> None:
    """Put the grid texture on the plane (written as PNG with Pillow; without Pillow the plane keeps
    pybullet_data's 0.5 m checker)."""
    try:
        from PIL import Image
    except ImportError:
        return
    path = os.path.join(folder, "grid.png")
    Image.fromarray(grid_texture()).save(path)
    tex = p.loadTexture(path, physicsClientId=cid)
    p.changeVisualShape(plane, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=cid)


def _link_indices(p, cid: int, body: int) -> dict[str, int]:
    """Joint name -> index of the link it moves (PyBullet numbers a link like its parent joint)."""
    return {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
            for j in range(p.getNumJoints(body, physicsClientId=cid))}


class _Scene:
    """A private DIRECT client holding the floor, the robot and the stump markers."""

    def __init__(self, p, urdf_text: str | None, robot, base_inertial: tuple | None = None):
        import pybullet_data

        self.p = p
        self.cid = cid = p.connect(p.DIRECT)
        #: an imported robot's base centre of mass (3,) and inertial frame (x, y, z, w) in its link frame:
        #: PyBullet places a base by its inertial frame, a FrameState gives the link frame
        self.base_inertial = base_inertial
        try:
            plane = p.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"), physicsClientId=cid)
            with tempfile.TemporaryDirectory() as tmp:
                _floor_texture(p, cid, plane, tmp)
                if urdf_text is None:  # an imported robot: its own model file, as the backend loads it
                    from gaitlab.backends.pybullet_import import load_body

                    self.body = load_body(p, cid, robot)
                else:
                    path = os.path.join(tmp, f"{robot.name}.urdf")
                    with open(path, "w") as f:
                        f.write(urdf_text)
                    self.body = p.loadURDF(path, [0, 0, 1], [0, 0, 0, 1], physicsClientId=cid)
            self.links = _link_indices(p, cid, self.body)
            names = np.array(robot.file_joint_names if urdf_text is None else robot.joint_names)[robot.joint_present]
            self.joints = [self.links[n] for n in names]
            self.stumps: list[int] = []
        except BaseException:
            p.disconnect(physicsClientId=cid)
            raise

    def paint(self, robot, intact) -> np.ndarray:
        """Colour the links for ``robot``'s damage; returns the (K, 3) mounts of removed legs."""
        p, cid, body = self.p, self.cid, self.body
        colors = damage_colors(robot, intact)
        p.changeVisualShape(body, -1, rgbaColor=colors.torso.tolist(), physicsClientId=cid)
        for i, leg in enumerate(robot.leg_names):
            for j, kind in enumerate(("coxa", "femur", "tibia")):
                link = self.links.get(f"{leg}.{kind}")
                if link is not None:
                    p.changeVisualShape(body, link, rgbaColor=colors.links[i, j].tolist(), physicsClientId=cid)
            link = self.links.get(f"{leg}.foot")
            if link is not None:
                p.changeVisualShape(body, link, rgbaColor=colors.feet[i].tolist(), physicsClientId=cid)
        while len(self.stumps) < len(colors.stumps):
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=STUMP_RADIUS, rgbaColor=list(STUMP),
                                        physicsClientId=cid)
            self.stumps.append(p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=cid))
        return colors.stumps

    def pose(self, base_pos, base_quat, q, stumps: np.ndarray) -> None:
        p, cid = self.p, self.cid
        w, x, y, z = (float(v) for v in base_quat)
        if self.base_inertial is None:
            p.resetBasePositionAndOrientation(self.body, base_pos.tolist(), [x, y, z, w], physicsClientId=cid)
        else:  # the inertial frame of the base whose link frame is at (base_pos, base_quat)
            com, orn = self.base_inertial
            pos, quat = p.multiplyTransforms(base_pos.tolist(), [x, y, z, w], list(com), list(orn))
            p.resetBasePositionAndOrientation(self.body, pos, quat, physicsClientId=cid)
        for j, angle in zip(self.joints, q.tolist()):
            p.resetJointState(self.body, j, angle, 0.0, physicsClientId=cid)
        if len(stumps):
            rot = np.array(p.getMatrixFromQuaternion([x, y, z, w])).reshape(3, 3)
            for sid, mount in zip(self.stumps, stumps):
                p.resetBasePositionAndOrientation(sid, (base_pos + rot @ mount).tolist(), [0, 0, 0, 1],
                                                  physicsClientId=cid)

    def close(self) -> None:
        self.p.disconnect(physicsClientId=self.cid)


def render_frames(p, urdf_text: str | None, model, states: FrameStates, camera: CameraPath,
                  options: RenderOptions) -> np.ndarray:
    """(F, H, W, 3) uint8 frames of ``states`` for ``model`` (a PybulletModel) loaded from ``urdf_text``, or,
    with None, from the imported robot's own model file (its meshes and colours; the torso and feet painted
    for the damage where the links carry gaitlab's names, as on the parametric robots)."""
    w, h = options.width, options.height
    scene = _Scene(p, urdf_text, model.robot, base_inertial=None if urdf_text is not None else model.base_inertial)
    try:
        proj = p.computeProjectionMatrixFOV(fov=camera.fovy, aspect=w / h, nearVal=NEAR, farVal=FAR)
        eyes = camera.eye()
        jp = np.asarray(states.robot.joint_present)
        high = options.quality == "high"
        frames = np.empty((len(states), h, w, 3), dtype=np.uint8)
        painted, stumps = None, np.zeros((0, 3))
        for f in range(len(states)):
            robot = states.robot_at(f)
            if robot is not painted:
                stumps = scene.paint(robot, states.intact)
                painted = robot
            scene.pose(states.base_pos[f], states.base_quat[f], states.joint_pos[f][jp], stumps)
            view = p.computeViewMatrix(eyes[f].tolist(), camera.lookat[f].tolist(), [0, 0, 1])
            img = p.getCameraImage(w, h, viewMatrix=view, projectionMatrix=proj, renderer=p.ER_TINY_RENDERER,
                                   shadow=1 if high else 0, lightDirection=[0.4, -0.3, 1.0],
                                   flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=scene.cid)
            frames[f] = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[..., :3]
    finally:
        scene.close()
    return frames
