"""gaitlab's built-in components, registered through the ``gaitlab`` entry-point group like any plugin.

Targets are ``"module:Class"`` strings: nothing here imports an engine.
"""

from gaitlab.core.hookspecs import hookimpl


@hookimpl
def gaitlab_register_backends(register):
    register("mujoco", "gaitlab.backends.mujoco:MujocoBackend", requires=("mujoco", "dm_control"),
             description="MuJoCo via dm-control; populations batched with mujoco.rollout")
    register("pybullet", "gaitlab.backends.pybullet:PybulletBackend", requires=("pybullet",),
             description="PyBullet in DIRECT mode")


@hookimpl
def gaitlab_register_controllers(register):
    register("sincos", "gaitlab.controllers.sincos:SinCosController",
             description="A sin(Bt+C) + D cos(Et+F) + G per joint (the study's law, 7 params/joint)")


@hookimpl
def gaitlab_register_optimizers(register):
    register("ga", "gaitlab.optimizers.ga:GeneticAlgorithm",
             description="The study's GA: truncation selection, crossover, gene redraw mutation")


@hookimpl
def gaitlab_register_fitnesses(register):
    register("distance", "gaitlab.core.fitness:DistanceFitness",
             description="Forward distance of the base [m]; flipped -10")
