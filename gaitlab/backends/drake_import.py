"""Drake models of robots imported from a model file (:mod:`gaitlab.robots.imported`).

The file is parsed by Drake's own parsers: a URDF as it is (its meshes found next to it; the joints gaitlab
keeps rigid turned into fixed joints in a copy), an MJCF by Drake's MuJoCo-XML parser. What Drake does not
take, or does not take faithfully, is refused in one line (ConfigError): a file its parser rejects, a leg
joint missing or not revolute in the parse, a total mass more than 1 % off MuJoCo's compile of the file, an
MJCF whose rigid joints gaitlab would have to remove, an unnamed foot body. Actuators of the file (URDF
transmissions, MJCF actuators) are removed: the servos are gaitlab's PD actuators with the import's gains,
torque limits and joint limits (:func:`gaitlab.backends.drake_model.compile_model`), a joint's armature the
rotor inertia of its actuator. Geometries the file puts on the world (an MJCF's floor) are kept out of
contact; gaitlab's floor is the Drake backend's. Imports pydrake only inside its functions.
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from gaitlab.api.errors import ConfigError

#: Largest relative difference of total mass between Drake's parse of a file and MuJoCo's compile of it.
MASS_TOLERANCE = 0.01


@dataclass
class RobotParts:
    """The robot as parsed into a (not yet finalized) MultibodyPlant: what the simulation and the renderer
    look up in it.

    Attributes:
        instance: its model instance. torso: the base body (floating once the plant is finalized).
        joints: (J',) the present joints, robot order. feet: (L',) the present legs' foot bodies.
        foot_points: (L', 3) each foot's contact point in its body frame [m] (zeros on the parametric robots).
        bodies: every body of the robot. z0: the base's height at the start [m].
        world_geometries: geometries the model file put on the world body (an MJCF's floor): kept out of
            contact and not drawn.
    """

    instance: object
    torso: object
    joints: list
    feet: list
    foot_points: np.ndarray
    bodies: list
    z0: float
    world_geometries: list = field(default_factory=list)


class _Quiet(logging.Filter):
    """Drops Drake's warnings while a file is parsed (attributes its MuJoCo parser ignores, one line per geom)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def _parse(plant, robot) -> list:
    """Drake's model instances of ``robot``'s file (ConfigError in one line where Drake's parser refuses it)."""
    from pydrake.multibody.parsing import Parser

    name = os.path.basename(robot.path)
    if robot.format != "urdf" and robot.rigid:
        raise ConfigError(f"drake cannot load {name}: gaitlab keeps joint(s) {', '.join(n for n, _ in robot.rigid[:4])} "
                          "rigid, which it does for an MJCF on MuJoCo and PyBullet only")
    logger = logging.getLogger("drake")
    quiet = _Quiet()
    logger.addFilter(quiet)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            if robot.format == "urdf":
                from gaitlab.robots.imported import urdf_with_rigid_joints

                path = urdf_with_rigid_joints(robot, tmp)
            else:
                path = robot.path
            return list(Parser(plant).AddModels(path))
    except Exception as exc:  # Drake's parsers raise RuntimeError / ValueError with the file's line
        raise ConfigError(f"drake cannot load {name}: {_one_line(exc)}") from exc
    finally:
        logger.removeFilter(quiet)


def _world_geometries(plant, scene_graph) -> list:
    """Every geometry on the world body (copies: the plant's own lists change as geometries are added)."""
    frame = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    return list(scene_graph.model_inspector().GetGeometries(frame))


def _unnamed_foot(plant, instance, joint):
    """The body of an unnamed MJCF foot below the leg's last joint: the joint's child body, or the end of the
    welds below it (None where they branch or a joint moves below it)."""
    body = joint.child_body()
    while True:
        below = [plant.get_joint(j) for j in plant.GetJointIndices(instance)
                 if plant.get_joint(j).parent_body().index() == body.index()]
        if not below:
            return body
        if len(below) > 1 or below[0].type_name() != "weld":
            return None
        body = below[0].child_body()


def add_imported(plant, scene_graph, robot):
    """Parse the imported ``robot`` into ``plant`` (not finalized; its SceneGraph ``scene_graph``) -> RobotParts."""
    if not all(robot.present):
        raise ConfigError("removing a leg of an imported robot is not supported")
    name = os.path.basename(robot.path)
    before = {g.get_value() for g in _world_geometries(plant, scene_graph)}
    instances = _parse(plant, robot)
    instance = next((i for i in instances if plant.HasBodyNamed(robot.base, i)), None)
    if instance is None:
        raise ConfigError(f"drake cannot load {name} faithfully: no body {robot.base!r} (gaitlab's base) in its parse")
    # the file's actuators: gaitlab's servos replace them (before Finalize the instance's list is empty)
    for index in plant.GetJointActuatorIndices():
        if plant.get_joint_actuator(index).model_instance() == instance:
            plant.RemoveJointActuator(plant.get_joint_actuator(index))
    bad = [j for j in robot.file_joint_names
           if not plant.HasJointNamed(j, instance) or plant.GetJointByName(j, instance).type_name() != "revolute"]
    if bad:
        raise ConfigError(f"drake cannot load {name} faithfully: joint(s) {', '.join(bad[:4])} missing or not "
                          "revolute in its parse")
    joints = [plant.GetJointByName(j, instance) for j in robot.file_joint_names]
    for joint, spec in zip(joints, robot.joints):
        joint.set_position_limits(np.array([spec.limits[0]]), np.array([spec.limits[1]]))
    feet = []
    for leg in robot.legs:
        if plant.HasBodyNamed(leg.foot, instance):
            feet.append(plant.GetBodyByName(leg.foot, instance))
            continue
        foot = _unnamed_foot(plant, instance, plant.GetJointByName(leg.joints[-1], instance)) \
            if leg.foot.startswith("#") else None
        if foot is None:
            raise ConfigError(f"drake cannot load {name} faithfully: no body {leg.foot!r} (foot of {leg.name}) in "
                              "its parse")
        feet.append(foot)
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    mass = sum(b.default_mass() for b in bodies)
    if abs(mass - robot.mass) > MASS_TOLERANCE * robot.mass:
        raise ConfigError(f"drake cannot load {name} faithfully: it loads {mass:.4g} kg, mujoco {robot.mass:.4g} kg")
    scenery = [g for g in _world_geometries(plant, scene_graph) if g.get_value() not in before]
    return RobotParts(instance=instance, torso=plant.GetBodyByName(robot.base, instance), joints=joints, feet=feet,
                      foot_points=np.array([leg.foot_point for leg in robot.legs], dtype=float), bodies=bodies,
                      z0=float(robot.spawn_height), world_geometries=scenery)


def ignored_margin(path: str) -> float:
    """The largest geom contact ``margin`` [m] an MJCF file sets (its defaults included), which Drake's parser
    ignores; 0 for a URDF file or an MJCF file without one."""
    import xml.etree.ElementTree as ET

    if not str(path).lower().endswith(".xml"):
        return 0.0
    return max((float(g.get("margin")) for g in ET.parse(path).getroot().iter("geom") if g.get("margin")),
               default=0.0)
