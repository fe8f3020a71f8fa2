"""A robot variant, a damage scenario and a behaviour measure, to show the other plugin kinds."""

from dataclasses import replace

import numpy as np

from gaitlab.core.measures import Measure
from gaitlab.core.scenarios import Scenario
from gaitlab.robots.spec import hexapod


def long_legged_hexapod():
    """The default hexapod with tibiae 25 % longer (0.15 m instead of 0.12 m)."""
    robot = hexapod(name="hexapod-long-legs")
    legs = tuple(replace(leg, tibia=replace(leg.tibia, length=leg.tibia.length * 1.25)) for leg in robot.legs)
    return replace(robot, legs=legs)


def gymnasium_ant():
    """Gymnasium's MuJoCo ant (its assets/ant.xml, as installed), imported: a robot description that exists
    as a model file in another package."""
    from importlib.resources import files

    from gaitlab.robots.imported import import_robot

    return import_robot(str(files("gymnasium.envs.mujoco") / "assets" / "ant.xml"), name="gymnasium-ant")


#: Both rear legs gone.
REAR_LOSS = Scenario("rear-loss", "both rear legs (RR, RL) removed",
                     ({"name": "remove-leg", "leg": "RR"}, {"name": "remove-leg", "leg": "RL"}))


class LateralDrift(Measure):
    """|y| of the base at the end of the episode, from its start [m]: (B, 1)."""

    name = "lateral-drift"

    @property
    def labels(self):
        return ("drift",)

    @property
    def bounds(self):
        return np.array([[0.0, 2.0]])

    def __call__(self, rollout):
        return np.abs(rollout.base_pos[:, -1, 1:2] - rollout.base_start[:, 1:2])
