"""Tabular Q-learning over the study's proposed state-action space: selectable angles for each actuator.

The ``angles`` controller (:mod:`gaitlab.controllers.angles`) gives every actuator (a joint kind of a leg
group) ``levels`` selectable angles; the state is the level of every actuator and an action sets one
actuator to one level. With the defaults (tripod groups, coxa and femur, 3 levels) that is M = 4
actuators, **3^4 = 81 states and 12 actions** (a 972-entry Q table); ``groups=legs`` gives 3^12 =
531,441 states x 36 actions, and the study's literal "every actuator" (``groups=legs,joints=all``)
3^18 = 387,420,489 states, which no table holds (refused above :data:`MAX_TABLE` entries).

One environment step is one gait step (``step_time`` s) played closed loop through
:meth:`gaitlab.api.interfaces.Backend.session` (:class:`gaitlab.optimizers.qlearning_gait.PoseGaitEnv`:
the same joint targets as the open-loop trajectory of the same actions), the reward is the body's
forward progress in that step [m], a flip ends the episode with ``fall_penalty``. The agent is the
study's (:class:`gaitlab.optimizers.qlearning.TabularQLearning`), the learned gait the greedy action
sequence from the initial state, replayed open loop by the runner like any gait.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.optimizers.qlearning_gait import QLearningGait, QLearningGaitConfig

#: largest Q table (states x actions) the learner allocates (8e6 float64 = 64 MB)
MAX_TABLE = 8_000_000


@dataclass(frozen=True)
class QLearningAnglesConfig(QLearningGaitConfig):
    """Options of the ``qlearning-angles`` optimizer: those of ``qlearning`` (see QLearningGaitConfig)."""

    epsilon_decay: float = 0.005


class QLearningAngles(QLearningGait):
    """Episodic optimizer: tabular Q-learning of an ``angles`` gait on the step interface."""

    name = "qlearning-angles"
    Config = QLearningAnglesConfig
    controller_name: ClassVar[str] = "angles"

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None, initial=None,
                 controller=None):
        if controller is not None and controller.name == self.controller_name:
            size = controller.n_states * controller.n_actions
            if size > MAX_TABLE:
                raise ConfigError(f"optimizer {self.name!r}: a Q table of {controller.n_states:,} states x "
                                  f"{controller.n_actions} actions is more than {MAX_TABLE:,} entries; "
                                  "use --controller-opt groups=tripod or fewer levels")
        if controller is not None and controller.name != self.controller_name:
            raise ConfigError(f"optimizer {self.name!r} learns gaits of the {self.controller_name!r} controller "
                              f"(use --controller {self.controller_name})")
        super().__init__(space, config, rng=rng, initial=initial, controller=controller)
