"""Tabular Q-learning of a discrete robot gait, over the backend's closed-loop step interface.

The robot's legs take discrete poses (``poses`` controller: back-down, front-down, lifted; grouped
as two tripods by default), the state is the legs' current poses (9 states), an action picks the next
poses (9 actions), one environment step is one gait step played through
:meth:`gaitlab.api.interfaces.Backend.session`, and the reward is the forward progress of the body
during that gait step [m], with ``fall_penalty`` (and the end of the episode) when the body flips.

The learner is the study's agent (:class:`gaitlab.optimizers.qlearning.TabularQLearning`: epsilon
greedy, ``Q <- alpha [r + gamma max Q'] + (1 - alpha) Q``), with a faster default epsilon decay
(0.01 per episode rather than the FrozenLake study's 0.001) so that a gait is learned in a few hundred
episodes, i.e. in minutes on MuJoCo. The learned gait is the greedy action sequence from the
initial poses: a ``poses`` gait file that ``gaitlab eval`` replays open loop on any engine.

Run-time defects (latency, noise) are applied to each gait step's targets on their own; a mid-episode
``fault-at`` is not supported by this learner.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.episodic import EpisodicLearner
from gaitlab.api.errors import ConfigError
from gaitlab.optimizers.qlearning import QLearningConfig, TabularQLearning


class PoseGaitEnv:
    """A Gymnasium-style environment (``reset``, ``step``, Discrete spaces) of pose gait steps.

    Args:
        session: a backend StepSession of the (damaged) robot.
        controller: the ``poses`` controller that maps pose changes to joint targets.
        control_dt: control period [s]; n_substeps: physics steps per control step.
        duration: episode length [s] (truncated after ``duration / step_time`` gait steps).
        fall_penalty: reward when the body flips (the episode then terminates).
        defects: optional DefectSet whose run-time part edits each gait step's targets.
    """

    def __init__(self, session, controller, control_dt: float, n_substeps: int, duration: float,
                 fall_penalty: float = -10.0, defects=None):
        from gymnasium.spaces import Discrete

        self.session = session
        self.controller = controller
        self.control_dt = control_dt
        self.n_substeps = n_substeps
        self.fall_penalty = fall_penalty
        self.defects = defects
        st = controller.config.step_time
        self.samples_per_step = int(round(st / control_dt))
        if abs(self.samples_per_step * control_dt - st) > 1e-9:
            raise ConfigError(f"poses step_time {st} s must be a multiple of the control period {control_dt} s")
        self.max_steps = min(int(round(duration / st)), controller.config.n_steps)
        self.observation_space = Discrete(controller.n_states)
        self.action_space = Discrete(controller.n_actions)
        self._actions: list[int] = []

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[int, dict]:
        self.session.reset()
        self._actions = []
        self._state = self.controller.initial_state()
        return self.controller.state_index(self._state), {}

    def _targets(self, k: int) -> np.ndarray:
        """(S, J) targets of gait step k, exactly as the open-loop trajectory of the same actions."""
        n = self.controller.config.n_steps
        actions = np.array(self._actions + [self._actions[-1]] * (n - len(self._actions)), dtype=float)
        t = (k * self.samples_per_step + np.arange(self.samples_per_step)) * self.control_dt
        targets = self.controller.trajectory(actions[None], t)
        if self.defects:
            targets = self.defects.modify_targets(targets, t)
        return targets[0]

    def step(self, action: int):
        k = len(self._actions)
        self._actions.append(int(action))
        self._state = self.controller.apply(self._state, int(action))
        x0 = self.session.observe()["base_pos"][0]
        obs = None
        for target in self._targets(k):
            obs = self.session.step(target, self.n_substeps)
        q = obs["base_quat"]
        up_z = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)
        flipped = up_z < 0.0 or not np.all(np.isfinite(obs["base_pos"]))
        reward = self.fall_penalty if flipped else float(obs["base_pos"][0] - x0)
        truncated = not flipped and len(self._actions) >= self.max_steps
        return self.controller.state_index(self._state), reward, bool(flipped), truncated, {}


@dataclass(frozen=True)
class QLearningGaitConfig:
    """Options of the ``qlearning`` optimizer.

    Attributes:
        episodes_per_generation: learning episodes between two evaluations of the greedy gait.
        alpha, gamma, epsilon_min, epsilon_decay: the agent's (see QLearningConfig); gamma per gait step.
        fall_penalty: reward of a flip.
    """

    episodes_per_generation: int = 10
    alpha: float = 0.1
    gamma: float = 0.99
    epsilon_min: float = 0.01
    epsilon_decay: float = 0.01
    fall_penalty: float = -10.0

    def __post_init__(self):
        if self.episodes_per_generation < 1:
            raise ConfigError(f"episodes_per_generation must be >= 1, got {self.episodes_per_generation}")


class QLearningGait(EpisodicLearner):
    """Episodic optimizer: learns a pose gait by tabular Q-learning on the step interface.

    Unlike ask/tell optimizers it drives its own episodes: the runner calls :meth:`learn` with an
    environment, then scores :meth:`gait` with the usual open-loop evaluation. It has the same
    ``generation`` / ``evaluations`` / ``best`` / ``state_dict`` surface as
    :class:`gaitlab.api.optimizer.Optimizer`.
    """

    name = "qlearning"
    Config = QLearningGaitConfig
    #: The controller whose parameter vectors this optimizer's gaits are.
    controller_name: ClassVar[str] = "poses"

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None, initial=None,
                 controller=None):
        super().__init__(space, config, rng=rng, controller=controller)
        if controller is None or controller.name != self.controller_name:
            raise ConfigError(f"optimizer 'qlearning' learns gaits of the {self.controller_name!r} controller "
                              f"(use --controller {self.controller_name})")
        c = self.config
        agent_cfg = QLearningConfig(alpha=c.alpha, gamma=c.gamma, epsilon_min=c.epsilon_min,
                                    epsilon_decay=c.epsilon_decay)
        self.agent = TabularQLearning(controller.n_states, controller.n_actions, agent_cfg, rng=self.rng)

    def make_env(self, session, controller, control_dt: float, n_substeps: int, duration: float,
                 defects=None) -> PoseGaitEnv:
        return PoseGaitEnv(session, controller, control_dt, n_substeps, duration,
                           fall_penalty=self.config.fall_penalty, defects=defects)

    def learn(self, env: PoseGaitEnv) -> np.ndarray:
        """Train ``episodes_per_generation`` episodes; returns their (E,) returns [m, or penalties]."""
        returns = self.agent.train(env, self.config.episodes_per_generation)
        self.evaluations += len(returns)
        self.last_returns = returns
        return returns

    def gait(self, max_steps: int | None = None) -> np.ndarray:
        """(P,) the greedy action sequence from the initial poses (actions past the episode repeat)."""
        policy = self.agent.greedy_policy()
        c = self.controller
        n = c.config.n_steps
        state = c.initial_state()
        actions = np.zeros(n)
        for k in range(n):
            a = int(policy[c.state_index(state)])
            actions[k] = a
            state = c.apply(state, a)
        return actions

    def state_dict(self) -> dict:
        return {"name": self.name, "config": asdict(self.config), "agent": self.agent.state_dict(),
                "generation": self.generation, "evaluations": self.evaluations, "best_params": self.best_params,
                "best_score": self.best_score}

    def load_state_dict(self, state: dict) -> None:
        if state.get("name") != self.name:
            raise ValueError(f"state of optimizer {state.get('name')!r} cannot load into {self.name!r}")
        self.config = build_config(type(self).Config, state["config"], f"optimizer {self.name!r}")
        self.agent.load_state_dict(state["agent"])
        self.rng = self.agent.rng
        self.generation = state["generation"]
        self.evaluations = state["evaluations"]
        self.best_params = state["best_params"]
        self.best_score = state["best_score"]
