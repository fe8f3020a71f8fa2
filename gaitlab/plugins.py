"""gaitlab's built-in components, registered through the ``gaitlab`` entry-point group like any plugin.

Targets are ``"module:Class"`` strings: nothing here imports an engine.
"""

from gaitlab.api.hookspecs import hookimpl


@hookimpl
def gaitlab_register_backends(register):
    register("mujoco", "gaitlab.backends.mujoco:MujocoBackend", requires=("mujoco", "dm_control"),
             description="MuJoCo via dm-control; populations batched with mujoco.rollout")
    register("pybullet", "gaitlab.backends.pybullet:PybulletBackend", requires=("pybullet",),
             description="PyBullet in DIRECT mode")
    register("drake", "gaitlab.backends.drake:DrakeBackend", requires=("pydrake",),
             description="Drake MultibodyPlant (discrete, SAP contact, PD actuators); episodes one by one")


@hookimpl
def gaitlab_register_controllers(register):
    register("sincos", "gaitlab.controllers.sincos:SinCosController",
             description="A sin(Bt+C) + D cos(Et+F) + G per joint (the study's law, 7 params/joint)")
    register("sine", "gaitlab.controllers.sine:SineController",
             description="A sin(Bt+C) per joint (3 params/joint)")
    register("poses", "gaitlab.controllers.poses:PosesController",
             description="A discrete gait: per gait step, each tripod (or leg) takes a back/front/lifted pose")
    register("angles", "gaitlab.controllers.angles:AnglesController",
             description="A discrete gait in joint space: per gait step, one actuator (joint of a leg group) "
                         "takes one of a few selectable angles")
    register("cpg", "gaitlab.controllers.cpg:CPGController",
             description="Kuramoto phase oscillators, one per leg, coupled all-to-all; amplitude/offset per joint")
    register("foot-sequence", "gaitlab.controllers.foot_sequence:FootSequenceController",
             description="N foot positions per leg (body frame) on a periodic spline, joints by analytic leg IK")
    register("square", "gaitlab.controllers.square:SquareController",
             description="Two smoothed square waves per leg, amplitude/phase/duty each (Cully et al. 2015's "
                         "IT&E controller, 6 params/leg)")
    register("reflex", "gaitlab.controllers.reflex:ReflexController",
             description="Closed loop: per-leg swing/stance rules on contact and coxa angle, neighbour coupling")


@hookimpl
def gaitlab_register_optimizers(register):
    register("ga", "gaitlab.optimizers.ga:GeneticAlgorithm",
             description="The study's GA: truncation selection, crossover, gene redraw mutation")
    register("random", "gaitlab.optimizers.random_search:RandomSearch",
             description="Random search: pop_size fresh draws from the init ranges per generation")
    register("qlearning", "gaitlab.optimizers.qlearning_gait:QLearningGait", requires=("gymnasium",),
             description="Tabular Q-learning of a discrete pose gait on the step interface (controller 'poses')")
    register("qlearning-angles", "gaitlab.optimizers.qlearning_angles:QLearningAngles", requires=("gymnasium",),
             description="Tabular Q-learning over selectable joint angles (controller 'angles'; 81 states by default)")
    register("dqn", "gaitlab.optimizers.dqn:DQNGait", requires=("gymnasium", "stable_baselines3", "torch"),
             description="Deep Q-network (stable-baselines3) of an 'angles' gait on the Gymnasium environment")
    register("cmaes", "gaitlab.optimizers.cmaes:CMAES", requires=("cma",),
             description="CMA-ES (pycma) in the bound-normalised cube")
    register("map-elites", "gaitlab.optimizers.map_elites:MapElites", requires=("ribs",),
             description="MAP-Elites behaviour-performance map over per-leg duty factors (pyribs grid archive)")
    register("ite", "gaitlab.optimizers.ite:IntelligentTrialAndError",
             description="Intelligent Trial and Error: GP with a map as prior (Matern 5/2, UCB), one trial a generation")
    register("map-ga", "gaitlab.optimizers.map_ga:MapSeededGA",
             description="The study's GA started from the best of a map's elites spread over behaviour space")


@hookimpl
def gaitlab_register_fitnesses(register):
    register("distance", "gaitlab.fitnesses.distance:DistanceFitness",
             description="Forward distance of the base [m], minus optional yaw/tilt/drift/contact terms; flipped -10")
    register("slip", "gaitlab.fitnesses.distance:SlipFitness",
             description="Forward distance minus weight x foot slip (mean foot path while touching) [m]")


@hookimpl
def gaitlab_register_defects(register):
    m = "gaitlab.defects.catalogue"
    register("shorten-leg", f"{m}:ShortenLeg", description="a leg's tibia (or tibia and femur) cut short")
    register("remove-leg", f"{m}:RemoveLeg", description="a whole leg gone")
    register("lock-joint", f"{m}:LockJoint", description="a seized servo holding one angle")
    register("free-joint", f"{m}:FreeJoint", description="a servo that no longer drives (passive joint)")
    register("weak-motor", f"{m}:WeakMotor", description="a servo's torque limit scaled down")
    register("friction", f"{m}:Friction", description="floor (or one foot's) friction scaled")
    register("physics", f"{m}:Physics",
             description="friction, servo gains, torque limits and body mass scaled (randomised physics)")
    register("latency", f"{m}:Latency", description="servo commands arrive late")
    register("noise", f"{m}:Noise", description="Gaussian noise on servo commands")
    register("push", f"{m}:PushDefect", description="a horizontal shove of the body at time t (a run-time force)")
    register("payload", f"{m}:Payload", description="a load fixed to the body at an offset (an edit of each engine's model)")
    register("fault-at", f"{m}:FaultAt", description="any non-structural defect switched on mid-episode")


@hookimpl
def gaitlab_register_measures(register):
    m = "gaitlab.measures.basic"
    register("duty-factor", f"{m}:DutyFactor", description="per leg, share of the episode the foot touches the floor")
    register("final-position", f"{m}:FinalPosition", description="(x, y) of the base at the end, from its start [m]")
    register("heading", f"{m}:Heading", description="yaw of the body at the end [rad]")
    register("body-height", f"{m}:BodyHeight", description="mean height of the base [m]")
    register("body-clearance", f"{m}:BodyClearance",
             description="lowest torso corner above the floor, highest base [m]")


@hookimpl
def gaitlab_register_robots(register):
    register("hexapod", "gaitlab.robots.spec:hexapod",
             description="the study's hexapod: 6 legs x 3 joints (coxa, femur, tibia), parametric")
    register("quadruped", "gaitlab.robots.spec:quadruped",
             description="4 legs x 3 joints, the hexapod's parts without the middle legs, parametric")
    register("octopod", "gaitlab.robots.spec:octopod",
             description="8 legs x 3 joints on a longer body, parametric")
    register("imported", "gaitlab.robots.imported:import_robot",
             description="a legged robot from an MJCF or URDF file (option path=FILE; or --robot FILE)")


@hookimpl
def gaitlab_register_scenarios(register):
    from gaitlab.defects.scenarios import FAMILIES, SCENARIOS  # plain data, no engine

    for name, scenario in SCENARIOS.items():
        register(name, scenario, description=scenario.description)
    for name, members in FAMILIES.items():
        register(name, members, description=f"family of {len(members)} scenarios")


@hookimpl
def gaitlab_register_executors(register):
    m = "gaitlab.engine.executors"
    register("serial", f"{m}:SerialExecutor", description="one episode after another in this process")
    register("threads", f"{m}:ThreadsExecutor",
             description="the backend's own batched threads (MuJoCo: mujoco.rollout); --workers sets them")
    register("processes", f"{m}:ProcessExecutor",
             description="worker processes that build the simulator once; a dead worker's batch is retried")
    register("dask", f"{m}:DaskExecutor", requires=("distributed",),
             description="Dask distributed workers (--address tcp://..., or a LocalCluster)")
