"""Drake models of gaitlab's parametric robots (the build half of :mod:`gaitlab.backends.drake`).

The robot is the URDF text the PyBullet backend loads (:func:`gaitlab.robots.urdf.urdf_xml`), parsed into a
discrete ``MultibodyPlant``; the floor is a ``HalfSpace`` on the world body. What Drake does not read from
that URDF is added here, from the same RobotSpec numbers:

* one ``JointActuator`` per driven joint with Drake's PD controller (``PdControllerGains(kp, kv)``) and the
  servo's torque limit as its effort limit, i.e. ``tau = clip(kp (q* - q) - kv dq, +-torque_limit)``, the
  servo law of the other engines (Drake computes it implicitly inside the contact solver). A passive servo
  (:attr:`gaitlab.robots.spec.ServoSpec.passive`: a freed joint, a motor weakened to zero) gets no actuator;
* friction: gaitlab's coefficient of a contact is ``foot_friction * floor_friction`` (the product rule of
  PyBullet, reproduced by the MJCF), whereas Drake combines two geometries' coefficients as
  ``2 a b / (a + b)``. The floor gets ``F = max`` of every coefficient wanted and each robot geometry the
  ``x = t F / (2 F - t)`` for which Drake's combination gives exactly the wanted ``t`` (``F =
  floor_friction`` when no foot is grippier than 1);
* no self-collision (as PyBullet without ``URDF_USE_SELF_COLLISION`` and the MJCF): every contact pair inside
  the robot is filtered out, so only robot-floor contacts exist.

Joint limits (a lock's narrowed range included) and masses / inertias come from the URDF itself.
Imports pydrake only inside its functions.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.backends.drake_import import RobotParts, add_imported
from gaitlab.robots.spec import JOINT_KINDS, RobotSpec
from gaitlab.robots.urdf import urdf_xml


class _HalfSpaceWarningFilter(logging.Filter):
    """Drops Drake's note that rigid half spaces take no part in deformable contact (gaitlab has none)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "half spaces are not currently supported for deformable" not in record.getMessage()


logging.getLogger("drake").addFilter(_HalfSpaceWarningFilter())


@dataclass
class DrakeModel:
    """A robot compiled for Drake: the diagram (plant + scene graph), a working context and its simulator.

    Attributes:
        robot: the RobotSpec (or imported robot) it was built from.
        diagram, plant, instance: the Drake diagram, its MultibodyPlant and the robot's model instance.
        context, plant_context: the working root context and the plant's subcontext (episodes run in it).
        initial: a root context holding the initial state (standing pose at rest); ``reset`` copies it.
        simulator: a ``Simulator`` on ``context``.
        q_index, v_index: (J',) positions / velocities of the present joints in the plant's q / v (RobotSpec
            order). base_q: start of the torso's floating positions (w, x, y, z, px, py, pz).
        tau_index: (J',) index of each present joint in the model instance's actuation vector; -1: passive.
        feet: the present legs' foot bodies; foot_slot: geometry id -> index among the present feet.
        z0: the torso's height at the start [m]. torso: the torso (base) body.
        n_actuators: the PD actuators. foot_points: (L', 3) the feet's contact points in their body frames [m],
            or None where they are the bodies' origins (the parametric robots).
        desired: the FixedInputPortValue of the PD actuators' desired state in ``context`` (fixed at each
            reset, written in place every control step: ``gaitlab.backends.drake.set_targets``).
        fault_cache: the models of robots a mid-episode fault switches to (see ``DrakeBackend``).
    """

    robot: object
    diagram: object
    plant: object
    instance: object
    context: object
    plant_context: object
    initial: object
    simulator: object
    q_index: np.ndarray
    v_index: np.ndarray
    base_q: int
    tau_index: np.ndarray
    feet: list
    foot_slot: dict
    torso: object
    z0: float
    n_actuators: int
    foot_points: np.ndarray | None = None
    fault_cache: dict = field(default_factory=dict)
    # what the episode loop looks up every control step, found once (see __post_init__)
    desired_port: object = field(init=False, repr=False)
    actuation_port: object = field(init=False, repr=False)
    contact_port: object = field(init=False, repr=False)
    force_port: object = field(init=False, repr=False)
    xd: np.ndarray = field(init=False, repr=False)
    drive_from: np.ndarray = field(init=False, repr=False)
    drive_to: np.ndarray = field(init=False, repr=False)
    xv_index: np.ndarray = field(init=False, repr=False)
    desired: object = field(default=None, init=False, repr=False)

    def __post_init__(self):
        plant = self.plant
        self.desired_port = plant.get_desired_state_input_port(self.instance)
        self.actuation_port = plant.get_net_actuation_output_port(self.instance)
        self.contact_port = plant.get_contact_results_output_port()
        self.force_port = plant.get_applied_spatial_force_input_port()
        #: (2 nu,) the PD actuators' desired state: angles, then speeds (zero)
        self.xd = np.zeros(2 * self.n_actuators)
        driven = self.tau_index >= 0
        self.drive_from = np.flatnonzero(driven)  # present joints with an actuator
        self.drive_to = self.tau_index[driven]  # their actuators
        self.xv_index = plant.num_positions() + self.v_index  # the joints' speeds in (q, v)


def friction_pair(targets: list[float]) -> tuple[float, list[float]]:
    """Floor and per-geometry coefficients whose Drake combination ``2 a b / (a + b)`` gives ``targets``.

    Returns (floor F, [x_i]) with ``2 x_i F / (x_i + F) == t_i`` (to rounding) for every wanted t_i >= 0."""
    floor = max(targets) if targets else 0.0
    if floor <= 0.0:
        return 0.0, [0.0] * len(targets)
    return floor, [t * floor / (2.0 * floor - t) for t in targets]


def _proximity(config, friction: float, shape=None, floor: bool = False):
    """Proximity properties of one geometry: Coulomb friction (static = dynamic) and, for hydroelastic
    contact, a compliant robot geometry or a rigid floor."""
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        AddContactMaterial,
        AddRigidHydroelasticProperties,
        ProximityProperties,
    )
    from pydrake.multibody.plant import CoulombFriction

    props = ProximityProperties()
    AddContactMaterial(dissipation=None, point_stiffness=None, friction=CoulombFriction(friction, friction),
                       properties=props)
    if config.contact == "hydroelastic":
        if floor:
            AddRigidHydroelasticProperties(props)
        else:
            AddCompliantHydroelasticProperties(resolution_hint=_resolution(shape),
                                               hydroelastic_modulus=config.hydroelastic_modulus, properties=props)
            props.AddProperty("material", "hunt_crossley_dissipation", config.hunt_crossley_dissipation)
    return props


def _resolution(shape) -> float:
    """Mesh resolution of a compliant geometry [m]: half its radius (sphere, capsule), a quarter of a box's
    smallest side."""
    from pydrake.geometry import Box, Capsule, Sphere

    if isinstance(shape, (Sphere, Capsule)):
        return 0.5 * float(shape.radius())
    if isinstance(shape, Box):
        return 0.25 * float(np.min(shape.size()))
    return 0.01


def add_robot(plant, scene_graph, robot) -> RobotParts:
    """Parse ``robot`` into ``plant`` (its SceneGraph ``scene_graph``): a RobotSpec from the URDF text the PyBullet backend loads, an imported
    robot from its model file (:func:`gaitlab.backends.drake_import.add_imported`)."""
    from pydrake.multibody.parsing import Parser

    if not isinstance(robot, RobotSpec):
        return add_imported(plant, scene_graph, robot)
    (instance,) = Parser(plant).AddModelsFromString(urdf_xml(robot), "urdf")
    legs = [leg for leg in robot.legs if leg.present]
    return RobotParts(instance=instance, torso=plant.GetBodyByName("torso", instance),
                      joints=[plant.GetJointByName(f"{leg.name}.{kind}", instance) for leg in legs for kind in JOINT_KINDS],
                      feet=[plant.GetBodyByName(f"{leg.name}_foot", instance) for leg in legs],
                      foot_points=np.zeros((len(legs), 3)),
                      bodies=[plant.get_body(i) for i in plant.GetBodyIndices(instance)], z0=robot.spawn_height())


def _servos(robot) -> list[tuple[float, float, float, bool, float]]:
    """(J',) (kp [N m/rad], kv [N m s/rad], torque limit [N m], passive, armature [kg m^2]) of the present joints."""
    if isinstance(robot, RobotSpec):
        return [(s.kp, s.kv, s.torque_limit, s.passive, 0.0) for leg in robot.legs if leg.present for s in leg.servos]
    return [(j.kp, j.kv, j.torque_limit, False, j.armature) for j in robot.joints]


def _wanted_friction(robot, parts: RobotParts) -> dict:
    """Body index -> the friction coefficient wanted against the floor: a RobotSpec's ``floor_friction`` for
    every geometry and ``foot_friction * floor_friction`` for the feet; 1 everywhere on an imported robot
    (PyBullet's and MuJoCo's floor and geometries of it)."""
    if not isinstance(robot, RobotSpec):
        return {b.index(): 1.0 for b in parts.bodies}
    wanted = {b.index(): robot.floor_friction for b in parts.bodies}
    for leg, body in zip([leg for leg in robot.legs if leg.present], parts.feet):
        wanted[body.index()] = leg.foot_friction * robot.floor_friction
    return wanted


def compile_model(robot, config) -> DrakeModel:
    """Build ``robot`` (a RobotSpec or an imported robot) into a Drake diagram with the backend options
    ``config`` (a DrakeConfig)."""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, HalfSpace, RoleAssign
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import PdControllerGains
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant_config = MultibodyPlantConfig(
        time_step=config.timestep, penetration_allowance=config.penetration_allowance,
        contact_model="point" if config.contact == "point" else "hydroelastic_with_fallback",
        discrete_contact_approximation=config.approximation)
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    parts = add_robot(plant, scene_graph, robot)
    instance, bodies, feet, joints = parts.instance, parts.bodies, parts.feet, parts.joints
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()

    # friction: the wanted coefficient of each robot geometry against the floor, combined Drake's way
    wanted = _wanted_friction(robot, parts)
    geometries = [(b, g) for b in bodies for g in plant.GetCollisionGeometriesForBody(b)]
    floor_mu, mus = friction_pair([wanted[b.index()] for b, _ in geometries])
    for (_, g), mu in zip(geometries, mus):
        scene_graph.AssignRole(source, g, _proximity(config, mu, inspector.GetShape(g)), RoleAssign.kReplace)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "gaitlab_floor",
                                    _proximity(config, floor_mu, floor=True))
    robot_geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(robot_geometries))
    scenery = [g for g in parts.world_geometries if inspector.GetProximityProperties(g) is not None]
    if scenery:  # the file's own floor and scenery: no contact with the robot
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(
            robot_geometries, GeometrySet(scenery)))

    # servos: Drake's PD actuators with the servo gains and torque limits (a joint's armature as the rotor
    # inertia of its actuator, gear ratio 1: added to the joint's diagonal of the mass matrix, as MuJoCo does)
    tau_index, n_act = [], 0
    for joint, (kp, kv, tau, passive, armature) in zip(joints, _servos(robot)):
        if passive:
            tau_index.append(-1)
            continue
        actuator = plant.AddJointActuator(joint.name(), joint, float(tau))
        actuator.set_controller_gains(PdControllerGains(p=float(kp), d=float(kv)))
        if armature > 0:
            actuator.set_default_rotor_inertia(float(armature))
            actuator.set_default_gear_ratio(1.0)
        tau_index.append(n_act)
        n_act += 1
    plant.Finalize()
    diagram = builder.Build()

    torso, z0 = parts.torso, parts.z0
    if not torso.is_floating_base_body():
        raise ConfigError(f"drake cannot simulate {robot.name}: its base {torso.name()!r} is not a free body in "
                          "Drake's parse (welded to the world?)")
    initial = diagram.CreateDefaultContext()
    pc0 = plant.GetMyMutableContextFromRoot(initial)
    plant.SetFreeBodyPose(pc0, torso, RigidTransform([0.0, 0.0, z0]))
    for joint, q in zip(joints, robot.initial_joint_angles()[robot.joint_present]):
        joint.set_angle(pc0, float(q))
    context = diagram.CreateDefaultContext()
    context.SetTimeStateAndParametersFrom(initial)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    slot = {}
    for k, body in enumerate(feet):
        for g in plant.GetCollisionGeometriesForBody(body):
            slot[g] = k
    return DrakeModel(robot=robot, diagram=diagram, plant=plant, instance=instance, context=context,
                      plant_context=plant_context, initial=initial, simulator=Simulator(diagram, context),
                      q_index=np.array([j.position_start() for j in joints], dtype=int),
                      v_index=np.array([j.velocity_start() for j in joints], dtype=int),
                      base_q=int(torso.floating_positions_start()), tau_index=np.array(tau_index, dtype=int),
                      feet=feet, foot_slot=slot, torso=torso, z0=z0, n_actuators=n_act,
                      foot_points=parts.foot_points if np.any(parts.foot_points) else None)
