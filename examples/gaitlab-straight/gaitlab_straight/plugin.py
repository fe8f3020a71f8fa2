"""Hook implementations: gaitlab imports this module through the ``gaitlab`` entry point."""

from gaitlab.core.hookspecs import hookimpl


@hookimpl
def gaitlab_register_fitnesses(register):
    # a "module:Class" string: imported only when the fitness is used
    register("straight", "gaitlab_straight.fitness:StraightFitness",
             description="forward distance minus a penalty on lateral drift and heading error")
