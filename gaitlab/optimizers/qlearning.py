"""Tabular Q-learning for any Gymnasium environment with Discrete observation and action spaces.

The study's agent: an epsilon-greedy policy whose exploration rate decays per episode,

    epsilon(k) = epsilon_min + (1 - epsilon_min) exp(-epsilon_decay k),   k = episodes trained before,

(0.01 + 0.99 exp(-0.001 k) with the defaults), and the one-step update

    Q[s, a] <- alpha [r + gamma max_a' Q[s', a']] + (1 - alpha) Q[s, a]

with ``alpha = 0.1``, ``gamma = 0.99``; a terminal ``s'`` bootstraps 0 (an episode cut by a time
limit, ``truncated``, still bootstraps from ``Q[s']``). Greedy choices break ties uniformly at
random, so an all-zero table does not always pick action 0. All randomness of the agent comes from
its seeded :class:`numpy.random.Generator`; the environment's own randomness is seeded on the first
reset of each :meth:`TabularQLearning.train` call.

On FrozenLake-v1 4x4 (``is_slippery=True``) 10,000 episodes reach a success rate of about 0.7
over the last 1,000 episodes, as in the study (``tests/test_qlearning.py``).

Not here yet: the robot version of the study's Q-learning (states from discretised body
observations, actions as joint-target changes) needs the backends' closed-loop step interface
(``reset`` / ``step(targets, n_substeps)`` / ``observe``, design notes section 2), which does not
exist yet. It will be a Gymnasium-style wrapper around a backend step session, trained with this
same agent. This agent is not an ask/tell :class:`~gaitlab.api.optimizer.Optimizer` and is not
registered as a ``gaitlab run`` optimizer.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.errors import ConfigError


@dataclass(frozen=True)
class QLearningConfig:
    """Options of :class:`TabularQLearning`.

    Attributes:
        alpha: learning rate in (0, 1].
        gamma: discount factor in [0, 1].
        epsilon_min: exploration rate reached asymptotically, in [0, 1].
        epsilon_decay: per-episode decay rate of epsilon (>= 0); 0 keeps epsilon at 1.
    """

    alpha: float = 0.1
    gamma: float = 0.99
    epsilon_min: float = 0.01
    epsilon_decay: float = 0.001

    def __post_init__(self):
        if not 0 < self.alpha <= 1:
            raise ConfigError(f"alpha must be in (0, 1], got {self.alpha}")
        if not 0 <= self.gamma <= 1:
            raise ConfigError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0 <= self.epsilon_min <= 1:
            raise ConfigError(f"epsilon_min must be in [0, 1], got {self.epsilon_min}")
        if self.epsilon_decay < 0:
            raise ConfigError(f"epsilon_decay must be >= 0, got {self.epsilon_decay}")


def _discrete(space: Any, what: str) -> tuple[int, int]:
    """(n, start) of a ``gymnasium.spaces.Discrete`` space; ConfigError for any other space."""
    from gymnasium.spaces import Discrete  # lazy: gymnasium is an optional dependency

    if not isinstance(space, Discrete):
        raise ConfigError(f"tabular Q-learning needs a Discrete {what} space, got {space}")
    return int(space.n), int(space.start)


class TabularQLearning:
    """A Q table (S, A) trained with epsilon-greedy one-step Q-learning (see the module docstring).

    Args:
        n_states: S, the size of the Discrete observation space.
        n_actions: A, the size of the Discrete action space.
        config: mapping or :class:`QLearningConfig`.
        rng: the agent's generator (or a seed for one).

    Attributes:
        q: (S, A) action values, float64, initialised to 0 (units of the environment's return).
        episodes: episodes trained so far (the ``k`` of the epsilon schedule).
    """

    kind = "agent"
    name = "qlearning"
    Config = QLearningConfig

    def __init__(self, n_states: int, n_actions: int, config: Any = None,
                 rng: np.random.Generator | int | None = None):
        if n_states < 1 or n_actions < 1:
            raise ConfigError(f"tabular Q-learning needs at least one state and one action, "
                              f"got {n_states} states, {n_actions} actions")
        self.config = build_config(QLearningConfig, config, "agent 'qlearning'")
        self.rng = np.random.default_rng(rng)
        self.q = np.zeros((n_states, n_actions))
        self.episodes = 0

    @classmethod
    def for_env(cls, env, config: Any = None, rng: np.random.Generator | int | None = None) -> TabularQLearning:
        """An agent sized for ``env``'s Discrete observation and action spaces."""
        n_states, _ = _discrete(env.observation_space, "observation")
        n_actions, _ = _discrete(env.action_space, "action")
        return cls(n_states, n_actions, config, rng)

    @property
    def n_states(self) -> int:
        return self.q.shape[0]

    @property
    def n_actions(self) -> int:
        return self.q.shape[1]

    def epsilon(self, episode: int | None = None) -> float:
        """Exploration rate of episode ``episode`` (default: the next one to train)."""
        k = self.episodes if episode is None else episode
        c = self.config
        return c.epsilon_min + (1.0 - c.epsilon_min) * math.exp(-c.epsilon_decay * k)

    # --------------------------------------------------------------------------------- training
    def train(self, env, episodes: int, seed: int | None = None) -> np.ndarray:
        """Run ``episodes`` episodes on ``env``, learning after every step.

        Args:
            env: a Gymnasium environment with Discrete observation and action spaces of this
                agent's sizes (``Discrete(n, start)`` offsets are handled).
            episodes: number of episodes to run (>= 0).
            seed: seed of the environment's first ``reset`` in this call; ``None`` draws it from
                the agent's generator, so a call is reproducible from the agent's state alone.

        Returns:
            (episodes,) undiscounted return of each episode (for FrozenLake 1.0 = goal reached).
        """
        if episodes < 0:
            raise ConfigError(f"episodes must be >= 0, got {episodes}")
        n_states, s0 = _discrete(env.observation_space, "observation")
        n_actions, a0 = _discrete(env.action_space, "action")
        if (n_states, n_actions) != self.q.shape:
            raise ConfigError(f"environment has {n_states} states and {n_actions} actions, "
                              f"the agent's table is {self.q.shape}")
        if seed is None:
            seed = int(self.rng.integers(2**31))

        c = self.config
        alpha, gamma, keep = c.alpha, c.gamma, 1.0 - c.alpha
        eps_min, eps_span, decay = c.epsilon_min, 1.0 - c.epsilon_min, c.epsilon_decay
        # a plain-Python inner loop: list rows and scalar draws are several times faster than
        # numpy calls on 4-element arrays; the table is copied back (exactly) at the end
        q = self.q.tolist()
        rand = self.rng.random
        step = env.step
        exp = math.exp
        returns = np.zeros(episodes)
        first = self.episodes
        for k in range(episodes):
            epsilon = eps_min + eps_span * exp(-decay * (first + k))
            obs, _ = env.reset(seed=seed) if k == 0 else env.reset()
            s = int(obs) - s0
            total = 0.0
            while True:
                row = q[s]
                if rand() < epsilon:
                    a = int(rand() * n_actions)
                else:
                    best = max(row)
                    if row.count(best) == 1:
                        a = row.index(best)
                    else:
                        ties = [i for i, v in enumerate(row) if v == best]
                        a = ties[int(rand() * len(ties))]
                obs, r, terminated, truncated, _ = step(a + a0)
                s2 = int(obs) - s0
                r = float(r)
                total += r
                target = r if terminated else r + gamma * max(q[s2])
                row[a] = alpha * target + keep * row[a]
                if terminated or truncated:
                    break
                s = s2
            returns[k] = total
        self.q = np.array(q, dtype=float).reshape(self.q.shape)
        self.episodes = first + episodes
        return returns

    # --------------------------------------------------------------------------------- policy
    def act(self, state: int, greedy: bool = True) -> int:
        """An action index for table row ``state`` (0-based, without a ``Discrete.start`` offset):
        greedy with random tie-breaking, or epsilon-greedy with the next episode's epsilon."""
        if not greedy and self.rng.random() < self.epsilon():
            return int(self.rng.integers(self.n_actions))
        row = self.q[state]
        ties = np.flatnonzero(row == row.max())
        return int(ties[0] if len(ties) == 1 else ties[self.rng.integers(len(ties))])

    def greedy_policy(self) -> np.ndarray:
        """(S,) the greedy action index of every state (ties to the lowest index, deterministic)."""
        return np.argmax(self.q, axis=1)

    # --------------------------------------------------------------------------------- state
    def state_dict(self) -> dict:
        """Everything needed to continue exactly: config, Q table, episode count and RNG state."""
        return {
            "name": self.name,
            "config": asdict(self.config),
            "q": self.q.copy(),
            "episodes": self.episodes,
            "rng": copy.deepcopy(self.rng.bit_generator.state),
        }

    def load_state_dict(self, state: dict) -> None:
        if state.get("name") != self.name:
            raise ValueError(f"state of {state.get('name')!r} cannot load into {self.name!r}")
        q = np.asarray(state["q"], dtype=float)
        if q.shape != self.q.shape:
            raise ValueError(f"state has a Q table of shape {q.shape}, this agent's is {self.q.shape}")
        self.config = build_config(QLearningConfig, state["config"], "agent 'qlearning'")
        self.q = q.copy()
        self.episodes = int(state["episodes"])
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])
