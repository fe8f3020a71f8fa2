"""A discrete gait in joint space: every actuator takes one of a few selectable angles (the study's proposal).

The study proposed Q-learning over "selectable angles for each actuator" (against Shahriari's three
leg-tip positions, which the ``poses`` controller resembles). Here an *actuator* is one joint kind
(coxa, femur, and with ``joints=all`` the tibia) of one leg group (``tripod``: legs {0, 2, 4} and
{1, 3, 5} move as one; ``legs``: every leg alone), M = G x K actuators for G groups and K joint kinds.
Each actuator holds one of ``levels`` angles, evenly spaced over its range:

* coxa: ``[-coxa, +coxa]`` [rad] (back to front);
* femur: ``[-lift, stance]`` [rad] (foot raised to foot down; negative femur lifts);
* tibia (``joints=all``): ``[0, 2 stance]`` [rad]; with ``joints=coxa-femur`` it is held at ``stance``.

The discrete **state** is the level of every actuator: ``levels ** M`` states. An **action** sets one
actuator to one level, ``a = levels m + v`` (A = M x levels actions; an action that repeats the
current level holds the pose). Every gait step of ``step_time`` seconds the joints move linearly from
the previous state's angles to the new ones; the first step starts from the robot's initial pose (all
joints 0) and the state starts with every coxa at its middle level and every femur (and tibia) at its
last level (feet down). State-space sizes with the default 3 levels:

=====================  ==  ================  ==========
groups, joints          M   states 3^M        actions
=====================  ==  ================  ==========
tripod, coxa-femur      4   81                12
tripod, all             6   729               18
legs, coxa-femur       12   531,441           36
legs, all              18   387,420,489       54
=====================  ==  ================  ==========

(the last one is the study's literal "every actuator"; tabular Q-learning refuses tables of more than
``gaitlab.optimizers.qlearning_angles.MAX_TABLE`` entries).

The parameters are the action of every gait step (P = n_steps integer genes in [0, A - 1]), so the GA,
random search, tabular Q-learning (``qlearning-angles``) and the DQN (``dqn``) search the same gaits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace

JOINT_KINDS = ("coxa", "femur", "tibia")


@dataclass(frozen=True)
class AnglesConfig:
    """Options of the ``angles`` controller.

    Attributes:
        groups: ``tripod`` (two tripods of legs move as one) or ``legs`` (each leg alone).
        joints: ``coxa-femur`` (K = 2 actuators per group, tibia held at ``stance``) or ``all`` (K = 3).
        levels: selectable angles per actuator (>= 2).
        step_time: duration of one gait step [s].
        n_steps: gait steps in the sequence (after them the last pose is held).
        coxa: coxa range +-coxa [rad]; lift: femur angle of the highest level [rad] (lifts by -lift);
        stance: femur angle of the lowest level and the held tibia angle [rad].
    """

    groups: Literal["tripod", "legs"] = "tripod"
    joints: Literal["coxa-femur", "all"] = "coxa-femur"
    levels: int = 3
    step_time: float = 0.2
    n_steps: int = 50
    coxa: float = 0.35
    lift: float = 0.4
    stance: float = 0.1

    def __post_init__(self):
        if not 2 <= self.levels <= 9:
            raise ConfigError(f"levels must be in [2, 9], got {self.levels}")
        if not 0.02 <= self.step_time <= 5:
            raise ConfigError(f"step_time must be in [0.02, 5] s, got {self.step_time}")
        if not 1 <= self.n_steps <= 10_000:
            raise ConfigError(f"n_steps must be in [1, 10000], got {self.n_steps}")
        if not (0 < self.coxa <= 1.5 and 0 <= self.lift <= 1.5 and -0.5 <= self.stance <= 1.0):
            raise ConfigError("coxa must be in (0, 1.5], lift in [0, 1.5] and stance in [-0.5, 1] rad")


class AnglesController(Controller):
    """Discrete joint-angle sequences -> joint targets (see the module docstring)."""

    name = "angles"
    Config = AnglesConfig

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        c = self.config
        n_l = robot.n_legs
        self.group_of_leg = np.arange(n_l) % 2 if c.groups == "tripod" else np.arange(n_l)
        self.n_groups = 2 if c.groups == "tripod" else n_l
        self.kinds = (0, 1) if c.joints == "coxa-femur" else (0, 1, 2)
        self.n_actuators = self.n_groups * len(self.kinds)
        self.n_actions = self.n_actuators * c.levels
        n = c.n_steps
        self.space = ParamSpace(
            tuple(f"step{k}.action" for k in range(n)), np.zeros(n), np.full(n, self.n_actions - 1.0),
            np.zeros(n), np.full(n, self.n_actions - 1.0),
            choices={k: tuple(float(a) for a in range(self.n_actions)) for k in range(n)})
        #: (3 joint kinds, levels) selectable angles [rad]
        self.level_angles = np.stack([np.linspace(-c.coxa, c.coxa, c.levels),
                                      np.linspace(-c.lift, c.stance, c.levels),
                                      np.linspace(0.0, 2 * c.stance, c.levels)])
        # the joint index of actuator (group g, kind slot s) in every leg of g: (M, J) 0/1 map
        j = self.n_joints
        self._actuator_joints = np.zeros((self.n_actuators, j))
        for g in range(self.n_groups):
            for s, kind in enumerate(self.kinds):
                for leg in np.flatnonzero(self.group_of_leg == g):
                    self._actuator_joints[g * len(self.kinds) + s, 3 * leg + kind] = 1.0
        self._fixed = np.zeros(j)  # joints no actuator drives: the tibia at ``stance``
        if c.joints == "coxa-femur":
            self._fixed[2::3] = c.stance

    # ------------------------------------------------------------------ the discrete state
    @property
    def n_states(self) -> int:
        """levels ** M (a Python int: it may exceed int64 for many legs)."""
        return int(self.config.levels) ** self.n_actuators

    def initial_state(self) -> np.ndarray:
        """(M,) levels at the start: coxas at the middle level, femurs (and tibias) at the last (feet down)."""
        lv = self.config.levels
        per_group = [lv // 2 if kind == 0 else lv - 1 for kind in self.kinds]
        return np.array(per_group * self.n_groups, dtype=int)

    def apply(self, state: np.ndarray, action: int) -> np.ndarray:
        """Next (M,) levels after ``action`` (actuator ``action // levels`` to level ``action % levels``)."""
        m, v = divmod(int(action), self.config.levels)
        if not 0 <= m < self.n_actuators:
            raise ConfigError(f"action {action} is outside [0, {self.n_actions - 1}]")
        nxt = np.array(state, copy=True)
        nxt[m] = v
        return nxt

    def state_index(self, state: np.ndarray) -> int:
        """The integer 0 .. levels^M - 1 of an (M,) level state (actuator 0 most significant)."""
        out = 0
        for v in state:
            out = out * self.config.levels + int(v)
        return out

    def joint_angles(self, states: np.ndarray) -> np.ndarray:
        """(..., M) level states -> (..., J) joint angles [rad]."""
        states = np.asarray(states, dtype=int)
        kind_of = np.array([self.kinds[m % len(self.kinds)] for m in range(self.n_actuators)])
        angles = self.level_angles[kind_of, states]  # (..., M)
        return angles @ self._actuator_joints + self._fixed

    def states(self, actions: np.ndarray) -> np.ndarray:
        """(B, K+1, M) levels before step 0 and after each of the K actions (B, K)."""
        actions = np.rint(np.asarray(actions)).astype(int)
        b, k = actions.shape
        lv = self.config.levels
        out = np.empty((b, k + 1, self.n_actuators), dtype=int)
        out[:, 0] = self.initial_state()
        m, v = np.divmod(actions, lv)
        rows = np.arange(b)
        for j in range(k):
            out[:, j + 1] = out[:, j]
            out[rows, j + 1, m[:, j]] = v[:, j]
        return out

    # ------------------------------------------------------------------ targets
    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        states = self.states(params)  # (B, K+1, M)
        angles = self.joint_angles(states)  # (B, K+1, J)
        angles[:, 0] = 0.0  # the first step starts from the robot's initial pose
        k_max = states.shape[1] - 1
        st = self.config.step_time
        step = np.minimum((t // st).astype(int), k_max)
        u = np.where(step < k_max, (t - step * st) / st, 1.0)
        last = np.minimum(step, k_max - 1)
        a0 = angles[:, last]  # (B, T, J)
        a1 = angles[:, last + 1]
        return a0 + (a1 - a0) * u[None, :, None]

    # ------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        """``tripod`` (tripod groups, 3 or more levels): an eight-action cycle, one tripod lifted and swung
        forward while the other strokes back."""
        c = self.config
        if c.groups != "tripod" or c.levels < 3:
            return {}
        lv, k = c.levels, len(self.kinds)

        def act(group, kind_slot, level):
            return (group * k + kind_slot) * lv + level

        hi, lo = lv - 1, 0
        # tripod A lifts, B strokes back, A swings forward, A down; then the same with the tripods swapped
        cycle = [act(0, 1, lo), act(1, 0, lo), act(0, 0, hi), act(0, 1, hi),
                 act(1, 1, lo), act(0, 0, lo), act(1, 0, hi), act(1, 1, hi)]
        return {"tripod": np.resize(np.array(cycle, dtype=float), c.n_steps)}
