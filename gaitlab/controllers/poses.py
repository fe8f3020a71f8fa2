"""A discrete gait: a sequence of foot poses, one per gait step, reached through joint-space poses.

Each leg group (``tripod``: legs {0, 2, 4} and {1, 3, 5}; ``legs``: every leg on its own) holds one of
three poses: 0 ``back-down`` (coxa back, foot on the floor), 1 ``front-down`` (coxa forward, foot
on the floor), 2 ``lifted`` (coxa centred, foot raised). Every gait step of ``step_time`` seconds the
groups move to new poses; the joints are interpolated linearly, and a foot that moves forward between
two down poses swings through the air (a lift arc), so down-to-down moves forward are swings and
backward ones are stance strokes.

The parameters are the action of each gait step (P = n_steps genes, integers in [0, A-1]):

* ``tripod`` groups: an action is the pair of next poses, ``a = 3 pose_A + pose_B`` (A = 9 actions);
* ``legs``: an action moves one leg, ``a = 3 leg + pose`` (A = 18).

The pose state (``state_of``) is what tabular Q-learning learns over (gaitlab.optimizers.qlearning_gait);
the GA or random search can evolve the same sequences.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace

POSES = ("back-down", "front-down", "lifted")
BACK, FRONT, LIFTED = 0, 1, 2


@dataclass(frozen=True)
class PosesConfig:
    """Options of the ``poses`` controller.

    Attributes:
        groups: ``tripod`` (two tripods move as one) or ``legs`` (each leg alone).
        step_time: duration of one gait step [s].
        n_steps: gait steps in the sequence (n_steps step_time is the longest episode it drives; after
            that the last pose is held).
        coxa: coxa angle of the front and back poses, +-coxa [rad].
        lift: femur angle of the lifted pose and of the swing arc's top [rad] (negative femur lifts).
        stance: femur/tibia offset of the down poses [rad].
    """

    groups: Literal["tripod", "legs"] = "tripod"
    step_time: float = 0.4
    n_steps: int = 40
    coxa: float = 0.35
    lift: float = 0.4
    stance: float = 0.1

    def __post_init__(self):
        if not 0.02 <= self.step_time <= 5:
            raise ConfigError(f"step_time must be in [0.02, 5] s, got {self.step_time}")
        if not 1 <= self.n_steps <= 10_000:
            raise ConfigError(f"n_steps must be in [1, 10000], got {self.n_steps}")


class PosesController(Controller):
    """Discrete pose sequences -> joint targets (see the module docstring)."""

    name = "poses"
    Config = PosesConfig

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        n_l = robot.n_legs
        if self.config.groups == "tripod":
            self.group_of_leg = np.arange(n_l) % 2  # legs 1, 3, 5 (even index) vs 2, 4, 6
            self.n_groups = 2
        else:
            self.group_of_leg = np.arange(n_l)
            self.n_groups = n_l
        self.n_actions = 9 if self.config.groups == "tripod" else 3 * n_l
        n = self.config.n_steps
        self.space = ParamSpace(
            tuple(f"step{k}.action" for k in range(n)), np.zeros(n), np.full(n, self.n_actions - 1.0),
            np.zeros(n), np.full(n, self.n_actions - 1.0),
            choices={k: tuple(float(a) for a in range(self.n_actions)) for k in range(n)})
        c, s = self.config.coxa, self.config.stance
        # (3 poses, 3 joints) angles [rad]
        self.pose_angles = np.array([[-c, s, s], [c, s, s], [0.0, -self.config.lift, s]])

    # ------------------------------------------------------------------ the discrete state
    @property
    def n_states(self) -> int:
        return 3 ** self.n_groups

    def initial_state(self) -> np.ndarray:
        """(G,) poses at the start: every group front-down."""
        return np.full(self.n_groups, FRONT)

    def apply(self, state: np.ndarray, action: int) -> np.ndarray:
        """Next (G,) group poses after ``action``."""
        nxt = np.array(state, copy=True)
        if self.config.groups == "tripod":
            nxt[:] = divmod(int(action), 3)
        else:
            leg, pose = divmod(int(action), 3)
            nxt[leg] = pose
        return nxt

    def state_index(self, state: np.ndarray) -> int:
        """The integer 0..3^G - 1 of a (G,) pose state."""
        return int(np.ravel_multi_index(tuple(int(x) for x in state), (3,) * self.n_groups))

    def states(self, actions: np.ndarray) -> np.ndarray:
        """(B, K+1, G) group poses before step 0 and after each of the K actions (B, K)."""
        actions = np.rint(np.asarray(actions)).astype(int)
        b, k = actions.shape
        out = np.empty((b, k + 1, self.n_groups), dtype=int)
        for i in range(b):
            s = self.initial_state()
            out[i, 0] = s
            for j in range(k):
                s = self.apply(s, actions[i, j])
                out[i, j + 1] = s
        return out

    # ------------------------------------------------------------------ targets
    def segment(self, before: np.ndarray, after: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Joint targets within one gait step.

        Args:
            before, after: (B, G) group poses at the start and the end of the step.
            u: (S,) phase in [0, 1] within the step.

        Returns:
            (B, S, J) targets [rad].
        """
        leg_before = before[:, self.group_of_leg]  # (B, L)
        leg_after = after[:, self.group_of_leg]
        a0 = self.pose_angles[leg_before]  # (B, L, 3)
        a1 = self.pose_angles[leg_after]
        uu = u[None, :, None, None]
        q = a0[:, None] + (a1 - a0)[:, None] * uu  # (B, S, L, 3)
        swing = (leg_before != LIFTED) & (leg_after != LIFTED) & (a1[..., 0] > a0[..., 0])  # forward, down to down
        arc = -(self.config.lift + self.config.stance) * np.sin(np.pi * u)  # femur lift over the swing
        q[..., 1] += np.where(swing[:, None], arc[None, :, None], 0.0)
        return q.reshape(q.shape[0], q.shape[1], -1)

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        states = self.states(params)  # (B, K+1, G)
        k_max = states.shape[1] - 1
        st = self.config.step_time
        step = np.minimum((t // st).astype(int), k_max)  # gait step of each sample
        u = np.where(step < k_max, (t - step * st) / st, 1.0)
        last = np.minimum(step, k_max - 1)
        b = params.shape[0]
        out = np.empty((b, t.size, self.n_joints))
        # the first step starts from the robot's initial joint angles (zero): blend from there
        q0 = np.zeros(self.n_joints)
        for k in np.unique(last):
            idx = np.flatnonzero(last == k)
            seg = self.segment(states[:, k], states[:, k + 1], u[idx])
            if k == 0:
                start = self.segment(states[:, 0], states[:, 0], np.zeros(1))[:, 0]  # (B, J)
                seg = seg + (q0 - start)[:, None] * (1 - u[idx])[None, :, None]
            out[:, idx] = seg
        return out

    # ------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        if self.config.groups != "tripod":
            return {}
        # (front, back) <-> (back, front): one tripod strokes back on the floor while the other swings
        a = np.array([3 * BACK + FRONT, 3 * FRONT + BACK], dtype=float)
        return {"tripod": np.resize(a, self.config.n_steps)}
