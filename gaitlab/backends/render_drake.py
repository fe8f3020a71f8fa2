"""Offscreen rendering of Drake models (``DrakeBackend.render``) with Drake's VTK render engine, headless.

The robot is parsed again, from the same URDF text (or an imported robot's own model file), into a
MultibodyPlant of its own whose SceneGraph holds a VTK render engine (``MakeRenderEngineVtk``), next to a
floor with gaitlab's grid (thin boxes: fine lines every GRID_STEP m, darker ones every GRID_MAJOR m, over
the ground the camera sees) and the stumps of removed legs; the links are painted for the damage
(:mod:`gaitlab.robots.marks`, by gaitlab's link names). In the ``fast`` quality the robot's spheres and
capsules are drawn as coarse meshes (12 slices, 6 stacks per hemisphere, as MuJoCo's fast quality) and
nothing casts shadows; ``high`` keeps VTK's own fine shapes and casts shadows. Each frame sets the base pose and joint angles of
that plant's context and asks the SceneGraph's QueryObject for a colour image from the camera of the
frame (``RenderColorImage`` with a ``ColorRenderCamera``); nothing is stepped and the evaluated model is
not touched, so the drawn episode is the scored one. The camera follows MuJoCo's free-camera convention
(:class:`gaitlab.engine.render.CameraPath`), so a side-by-side clip shows every engine from one point of view.

VTK draws with an offscreen OpenGL context (EGL, or OSMesa where the wheel was built so): no display is
needed. A failure to make it is one line (:class:`gaitlab.engine.render.RenderUnavailable`).
"""

from __future__ import annotations

import math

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
from gaitlab.robots.spec import JOINT_KINDS

#: Near and far clipping planes [m].
NEAR, FAR = 0.01, 50.0
#: Half-extents of the floor grid around the ground the camera looks at [m] (fine lines, major lines),
#: the floor's half-size [m], the lines' widths [m] and their height above the floor [m].
GRID_HALF, MAJOR_HALF, FLOOR_HALF = 1.2, 4.0, 40.0
LINE_WIDTH, MAJOR_WIDTH, LINE_HEIGHT = 0.003, 0.006, 0.0005
#: Background (sky) colour, RGB in [0, 1].
SKY = (0.85, 0.88, 0.92)
RENDERER = "gaitlab_vtk"


def _lines(lo: np.ndarray, hi: np.ndarray, step: float, skip: float | None) -> list[tuple[int, float]]:
    """(axis, coordinate) of the grid lines every ``step`` m across the box [lo, hi] (2,), without those on
    multiples of ``skip`` (drawn as major lines)."""
    out = []
    for axis in (0, 1):
        for k in range(int(math.floor(lo[axis] / step)), int(math.ceil(hi[axis] / step)) + 1):
            c = k * step
            if skip is not None and abs(c / skip - round(c / skip)) < 1e-6:
                continue
            out.append((axis, c))
    return out


def _paint(plant, scene_graph, parts, robot, intact) -> None:
    """Perception colours of the robot's visual geometries for ``robot``'s damage, by gaitlab's link names
    (``torso``, ``<leg>_<kind>``, ``<leg>_foot``); bodies of other names (an imported file's) keep the
    file's own colours."""
    from pydrake.geometry import PerceptionProperties, Rgba, Role

    from gaitlab.robots.spec import RobotSpec

    if not isinstance(robot, RobotSpec):  # an imported file's bodies keep its own colours, whatever their names
        return
    colors = damage_colors(robot, intact)
    wanted = {"torso": colors.torso}
    for i, leg in enumerate(robot.leg_names):
        for j, kind in enumerate(JOINT_KINDS):
            wanted[f"{leg}_{kind}"] = colors.links[i, j]
        wanted[f"{leg}_foot"] = colors.feet[i]
    source = plant.get_source_id()
    for body in parts.bodies:
        rgba = wanted.get(body.name())
        if rgba is None:
            continue
        for g in plant.GetVisualGeometriesForBody(body):
            props = PerceptionProperties()
            props.AddProperty("phong", "diffuse", Rgba(*(float(c) for c in rgba)))
            scene_graph.RemoveRole(source, g, Role.kPerception)
            scene_graph.AssignRole(source, g, props)


#: Slices around the axis and stacks per hemisphere of the coarse spheres and capsules of the ``fast`` quality.
SLICES, STACKS = 12, 6


def capsule_obj(radius: float, length: float, slices: int = SLICES, stacks: int = STACKS) -> str:
    """OBJ text of a capsule of ``radius`` [m] whose cylinder of ``length`` [m] lies along z about the origin
    (a sphere where ``length`` is 0), ``slices`` around the axis, ``stacks`` per hemisphere, smooth normals."""
    rows = ([(math.pi / 2 * (1 - i / stacks), 0.5 * length) for i in range(stacks + 1)]
            + [(-math.pi / 2 * i / stacks, -0.5 * length) for i in range(stacks + 1)])
    verts, rings = [], []
    for lat, zc in rows:
        ring = []
        for j in range(slices):
            phi = 2 * math.pi * j / slices
            n = (math.cos(lat) * math.cos(phi), math.cos(lat) * math.sin(phi), math.sin(lat))
            verts.append((n, (radius * n[0], radius * n[1], zc + radius * n[2])))
            ring.append(len(verts))
        rings.append(ring)
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for _, (x, y, z) in verts]
    lines += [f"vn {x:.7g} {y:.7g} {z:.7g}" for (x, y, z), _ in verts]
    for top, low in zip(rings[:-1], rings[1:]):
        for j in range(slices):
            a, b, c, d = top[j], top[(j + 1) % slices], low[(j + 1) % slices], low[j]
            lines += [f"f {a}//{a} {d}//{d} {c}//{c}", f"f {a}//{a} {c}//{c} {b}//{b}"]  # counter-clockwise outside
    return "\n".join(lines) + "\n"


def _coarsen(plant, scene_graph, parts) -> None:
    """Draw the robot's spheres and capsules as coarse meshes (:func:`capsule_obj`): VTK tessellates them
    finely, which software GL pays for per frame (about 1 ms a capsule at 160x120, against 0.02 ms a box)."""
    from pydrake.common import MemoryFile
    from pydrake.geometry import Capsule, InMemoryMesh, Mesh, Rgba, Role, Sphere

    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    meshes: dict[tuple[float, float], object] = {}
    for body in parts.bodies:
        frame = plant.GetBodyFrameIdOrThrow(body.index())
        for g in inspector.GetGeometries(frame, Role.kPerception):  # copies: registering below changes the lists
            shape = inspector.GetShape(g)
            if isinstance(shape, Capsule):
                key = (float(shape.radius()), float(shape.length()))
            elif isinstance(shape, Sphere):
                key = (float(shape.radius()), 0.0)
            else:
                continue
            if key not in meshes:
                meshes[key] = Mesh(InMemoryMesh(mesh_file=MemoryFile(capsule_obj(*key), ".obj", "gaitlab_capsule")),
                                   1.0)
            rgba = inspector.GetPerceptionProperties(g).GetPropertyOrDefault("phong", "diffuse", Rgba(0.9, 0.9, 0.9))
            pose = inspector.GetPoseInFrame(g)
            scene_graph.RemoveRole(source, g, Role.kPerception)
            plant.RegisterVisualGeometry(body, pose, meshes[key], f"{inspector.GetName(g)}_coarse", rgba.rgba)


class _Scene:
    """A plant of its own with the robot of one drawing (its damage colours), the floor and the stumps, a
    VTK renderer and a context whose positions each frame sets."""

    def __init__(self, robot, intact, camera: CameraPath, options: RenderOptions):
        from pydrake.geometry import (
            Box,
            ClippingRange,
            ColorRenderCamera,
            LightParameter,
            MakeRenderEngineVtk,
            RenderCameraCore,
            RenderEngineVtkParams,
            Role,
            Sphere,
        )
        from pydrake.math import RigidTransform
        from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.sensors import CameraInfo

        from gaitlab.backends.drake_model import add_robot

        high = options.quality == "high"
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
        lights = [LightParameter(type="directional", frame="world", direction=[-0.4, 0.3, -1.0], intensity=0.9),
                  LightParameter(type="directional", frame="camera", direction=[0.0, 0.0, 1.0], intensity=0.4)]
        try:
            scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams(
                default_clear_color=list(SKY), lights=lights, cast_shadows=high, shadow_map_size=2048 if high else 256)))
        except Exception as exc:  # no offscreen OpenGL for VTK
            raise RenderUnavailable(f"Drake cannot render offscreen here ({type(exc).__name__}: "
                                    f"{' '.join(str(exc).split())[:200]})") from exc
        parts = add_robot(plant, scene_graph, robot)
        for g in parts.world_geometries:  # an MJCF's own floor: gaitlab draws its floor
            for role in (Role.kPerception, Role.kIllustration):
                scene_graph.RemoveRole(plant.get_source_id(), g, role)
        _paint(plant, scene_graph, parts, robot, intact)
        if not high:
            _coarsen(plant, scene_graph, parts)
        world = plant.world_body()

        def add(body, pose, shape, name, rgba):
            plant.RegisterVisualGeometry(body, RigidTransform(pose), shape, name, np.asarray(rgba, dtype=float))

        add(world, [0.0, 0.0, -0.005], Box(2 * FLOOR_HALF, 2 * FLOOR_HALF, 0.01), "gaitlab_floor", FLOOR_RGBA)
        seen_lo = np.min(camera.lookat[:, :2], axis=0)
        seen_hi = np.max(camera.lookat[:, :2], axis=0)
        for k, (step, half, skip, width, rgba) in enumerate(((GRID_STEP, GRID_HALF, GRID_MAJOR, LINE_WIDTH, GRID_RGBA),
                                                             (GRID_MAJOR, MAJOR_HALF, None, MAJOR_WIDTH, GRID_MAJOR_RGBA))):
            lo, hi = seen_lo - half, seen_hi + half
            for n, (axis, c) in enumerate(_lines(lo, hi, step, skip)):
                other = 1 - axis
                size, pose = [0.0, 0.0, LINE_HEIGHT], [0.0, 0.0, 0.5 * LINE_HEIGHT * (1 + k)]
                size[axis], size[other] = width, hi[other] - lo[other]
                pose[axis], pose[other] = c, 0.5 * (hi[other] + lo[other])
                add(world, pose, Box(*size), f"gaitlab_grid_{k}_{n}", rgba)
        for n, mount in enumerate(damage_colors(robot, intact).stumps):
            add(parts.torso, mount, Sphere(STUMP_RADIUS), f"gaitlab_stump_{n}", STUMP)
        plant.Finalize()
        self.diagram = builder.Build()
        self.plant, self.scene_graph, self.parts = plant, scene_graph, parts
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = scene_graph.GetMyContextFromRoot(self.context)
        self.q = plant.GetPositions(self.plant_context).copy()
        self.base_q = int(parts.torso.floating_positions_start())
        self.q_index = np.array([j.position_start() for j in parts.joints], dtype=int)
        core = RenderCameraCore(RENDERER, CameraInfo(options.width, options.height, math.radians(camera.fovy)),
                                ClippingRange(NEAR, FAR), RigidTransform())
        self.camera = ColorRenderCamera(core, False)

    def draw(self, base_pos, base_quat, q, eye, lookat) -> np.ndarray:
        """(H, W, 3) uint8 picture of the robot at base pose (3,), (4,) (w, x, y, z) and present joint
        angles q (J',) from a camera at ``eye`` (3,) looking at ``lookat`` (3,) [m], z up."""
        from pydrake.geometry import SceneGraph
        from pydrake.math import RigidTransform, RotationMatrix

        x = self.q
        b = self.base_q
        quat = np.asarray(base_quat, dtype=float)
        x[b:b + 4] = quat / np.linalg.norm(quat)
        x[b + 4:b + 7] = base_pos
        x[self.q_index] = q
        self.plant.SetPositions(self.plant_context, x)
        # the camera frame: +z along the view, +x to the right, +y down (Drake's convention)
        forward = np.asarray(lookat, dtype=float) - np.asarray(eye, dtype=float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        pose = RigidTransform(RotationMatrix(np.column_stack([right, down, forward])), np.asarray(eye, dtype=float))
        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        image = query.RenderColorImage(self.camera, SceneGraph.world_frame_id(), pose)
        return np.asarray(image.data)[..., :3]


def render_frames(model, states: FrameStates, camera: CameraPath, options: RenderOptions) -> np.ndarray:
    """(F, H, W, 3) uint8 frames of ``states`` of ``model`` (a DrakeModel) seen by ``camera``; a mid-episode
    fault's robot is drawn (its colours) from its first frame on."""
    frames = np.empty((len(states), options.height, options.width, 3), dtype=np.uint8)
    eyes = camera.eye()
    jp = np.asarray(states.robot.joint_present)
    scenes: dict[int, _Scene] = {}
    for f in range(len(states)):
        robot = states.robot_at(f)
        scene = scenes.get(id(robot))
        if scene is None:
            scene = scenes[id(robot)] = _Scene(robot, states.intact, camera, options)
        try:
            frames[f] = scene.draw(states.base_pos[f], states.base_quat[f], states.joint_pos[f][jp], eyes[f],
                                   camera.lookat[f])
        except RuntimeError as exc:
            if f:
                raise
            # VTK makes its GL context at the first picture: no offscreen GL is one line, as for the others
            raise RenderUnavailable(f"Drake cannot render offscreen here ({type(exc).__name__}: "
                                    f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc
    return frames
