"""Hook implementations: gaitlab imports this module through the ``gaitlab`` entry point."""

from gaitlab.core.hookspecs import hookimpl


@hookimpl
def gaitlab_register_fitnesses(register):
    # a "module:Class" string: imported only when the fitness is used
    register("straight", "gaitlab_straight.fitness:StraightFitness",
             description="forward distance minus a penalty on lateral drift and heading error")


@hookimpl
def gaitlab_register_robots(register):
    register("hexapod-long-legs", "gaitlab_straight.extras:long_legged_hexapod",
             description="the default hexapod with 25 % longer tibiae")
    register("gymnasium-ant", "gaitlab_straight.extras:gymnasium_ant",
             description="Gymnasium's MuJoCo ant, imported from its MJCF file (needs gymnasium)")


@hookimpl
def gaitlab_register_scenarios(register):
    from gaitlab_straight.extras import REAR_LOSS

    register(REAR_LOSS.name, REAR_LOSS, description=REAR_LOSS.description)


@hookimpl
def gaitlab_register_measures(register):
    register("lateral-drift", "gaitlab_straight.extras:LateralDrift", description="|y| drift at the end [m]")
