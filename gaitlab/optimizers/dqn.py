"""Deep Q-network learning of an ``angles`` gait on the step interface (stable-baselines3; the ``dqn`` extra).

The study found deep Q-learning too complex for its time frame; here it is stable-baselines3's DQN
(Mnih et al. 2015: an MLP Q-network, a replay buffer, a target network, epsilon-greedy exploration) in
the ``gaitlab/Walk-v0`` environment with discrete actions (:class:`gaitlab.envs.walk.WalkEnv`,
``action_type="discrete"``), built on the run's own step session, damage and fitness:

* observation: the environment's Box (joint angles [rad] and speeds [rad/s], targets [rad], body
  quaternion, velocity [m/s], height [m], foot contacts), 3 J + L + 8 = 68 numbers on the hexapod;
* action: one of the ``angles`` controller's A actions (12 by default: one actuator to one of its 3
  angles), one gait step of ``step_time`` seconds;
* reward: the distance fitness's progress over the step [m] (the return is the episode's score; a flip
  ends the episode at the fitness's ``flipped_score``), times ``reward_scale``.

Exploration decays linearly per environment step from ``epsilon_start`` to ``epsilon_end`` over
``exploration_steps`` steps; the network trains after every episode with one gradient step per
environment step of it (``train_freq=(1, "episode")``, ``gradient_steps=-1``). After each generation of
``episodes_per_generation`` episodes the learner plays one greedy episode; its action sequence is the
generation's gait, which the runner scores open loop like any ``angles`` gait (``gaitlab eval`` replays it
on any engine).

Determinism: stable-baselines3 draws from the global ``random``, ``numpy.random`` and torch generators;
the learner swaps its own states of those in around every call into the library (and keeps them in its
checkpoint), and runs torch on one CPU thread, so a seed fixes the run and ``gaitlab resume`` continues
it exactly.
"""

from __future__ import annotations

import random
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.episodic import EpisodicLearner
from gaitlab.api.errors import ConfigError


@dataclass(frozen=True)
class DQNConfig:
    """Options of the ``dqn`` optimizer.

    Attributes:
        episodes_per_generation: learning episodes between two greedy gaits.
        learning_rate: Adam step size of the Q-network.
        gamma: discount per gait step.
        buffer_size: replay buffer transitions; batch_size: transitions per gradient step.
        learning_starts: environment steps collected before the first gradient step.
        target_update_interval: environment steps between two copies into the target network.
        epsilon_start, epsilon_end, exploration_steps: the linear exploration schedule (per environment step).
        hidden: units of each of the Q-network's two hidden layers.
        reward_scale: factor on the rewards (metres) the network learns from.
    """

    episodes_per_generation: int = 10
    learning_rate: float = 1e-3
    gamma: float = 0.95
    buffer_size: int = 20_000
    batch_size: int = 32
    learning_starts: int = 50
    target_update_interval: int = 100
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    exploration_steps: int = 400
    hidden: int = 64
    reward_scale: float = 10.0

    def __post_init__(self):
        if self.episodes_per_generation < 1:
            raise ConfigError(f"episodes_per_generation must be >= 1, got {self.episodes_per_generation}")
        if not (0 < self.learning_rate < 1 and 0 <= self.gamma <= 1 and self.reward_scale > 0):
            raise ConfigError("learning_rate must be in (0, 1), gamma in [0, 1] and reward_scale > 0")
        if min(self.buffer_size, self.batch_size, self.target_update_interval, self.hidden,
               self.exploration_steps) < 1 or self.learning_starts < 0:
            raise ConfigError("buffer_size, batch_size, target_update_interval, hidden and exploration_steps "
                              "must be >= 1 and learning_starts >= 0")
        if not (0 <= self.epsilon_end <= self.epsilon_start <= 1):
            raise ConfigError("need 0 <= epsilon_end <= epsilon_start <= 1")


def _keep_triton_out() -> bool:
    """Keep Triton from loading into a process that holds Mesa's LLVM; True if it was kept out.

    torch's default (CUDA) build imports Triton the first time an optimizer steps, to see whether it could
    compile kernels. Triton carries its own LLVM; in a process where Mesa's LLVM is loaded already (MuJoCo's
    or PyBullet's offscreen rendering through EGL / OSMesa), loading the second one ends the process with a
    segmentation fault. This learner runs torch on one CPU thread and never compiles, so where Mesa is loaded
    and Triton is not, ``import triton`` is made to fail (torch then treats Triton as absent) for the rest of
    the process. A CPU build of torch has no Triton and is not affected.
    """
    import sys

    if "triton" in sys.modules:
        return False
    try:
        with open("/proc/self/maps") as f:
            maps = f.read()
    except OSError:  # not Linux: no Mesa-with-LLVM clash known
        return False
    if "libLLVM" not in maps and "libgallium" not in maps:
        return False
    sys.modules["triton"] = None  # the documented way to make an import fail (importlib: ImportError)
    return True


def _to_numpy(obj):
    """Torch tensors (nested in dicts / lists) -> numpy arrays, for plain-data checkpoints."""
    import torch

    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu().numpy().copy()
    if isinstance(obj, dict):
        return {k: _to_numpy(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_to_numpy(v) for v in obj)
    return obj


def _to_torch(obj):
    import torch

    if isinstance(obj, np.ndarray):
        return torch.from_numpy(obj.copy())
    if isinstance(obj, dict):
        return {k: _to_torch(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_to_torch(v) for v in obj)
    return obj


class _Returns:
    """Records the undiscounted return [m] of every finished episode of the environment it wraps."""

    def __init__(self, env, scale: float):
        import gymnasium

        class Wrapper(gymnasium.Wrapper):
            def __init__(w, inner):
                super().__init__(inner)
                w.total = 0.0
                w.returns: list[float] = []

            def reset(w, **kw):
                w.total = 0.0
                return w.env.reset(**kw)

            def step(w, action):
                obs, r, term, trunc, info = w.env.step(action)
                w.total += r
                if term or trunc:
                    w.returns.append(w.total)
                return obs, r * scale, term, trunc, info

        self.env = Wrapper(env)


class DQNGait(EpisodicLearner):
    """Episodic optimizer: a stable-baselines3 DQN of an ``angles`` gait (see the module docstring)."""

    name = "dqn"
    Config = DQNConfig
    controller_name: ClassVar[str] = "angles"

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None, initial=None,
                 controller=None):
        super().__init__(space, config, rng=rng, controller=controller)
        if controller is None or controller.name != self.controller_name:
            raise ConfigError(f"optimizer 'dqn' learns gaits of the {self.controller_name!r} controller "
                              f"(use --controller {self.controller_name})")
        seed = int(self.rng.integers(2**31))
        self._rng_states = self._fresh_rng_states(seed)
        self.seed = seed
        self.model = None
        self.env = None
        self._pending: dict | None = None
        self._gait: np.ndarray | None = None

    # ------------------------------------------------------------------ global generators
    @staticmethod
    def _fresh_rng_states(seed: int) -> dict:
        import torch

        saved = (random.getstate(), np.random.get_state(), torch.get_rng_state())
        random.seed(seed)
        np.random.seed(seed)
        torch.manual_seed(seed)
        states = {"python": random.getstate(), "numpy": np.random.get_state(),
                  "torch": torch.get_rng_state().numpy().copy()}
        random.setstate(saved[0])
        np.random.set_state(saved[1])
        torch.set_rng_state(saved[2])
        return states

    @contextmanager
    def _own_generators(self):
        """Run the body with this learner's states of the global generators (and keep them after)."""
        _keep_triton_out()  # before torch's optimizers first look for Triton
        import torch

        saved = (random.getstate(), np.random.get_state(), torch.get_rng_state(), torch.get_num_threads())
        s = self._rng_states
        random.setstate(s["python"])
        np.random.set_state(s["numpy"])
        torch.set_rng_state(torch.from_numpy(np.asarray(s["torch"], dtype=np.uint8).copy()))
        torch.set_num_threads(1)
        try:
            yield
        finally:
            self._rng_states = {"python": random.getstate(), "numpy": np.random.get_state(),
                                "torch": torch.get_rng_state().numpy().copy()}
            random.setstate(saved[0])
            np.random.set_state(saved[1])
            torch.set_rng_state(saved[2])
            torch.set_num_threads(saved[3])

    # ------------------------------------------------------------------ episodic interface
    def make_env(self, session, controller, control_dt: float, n_substeps: int, duration: float, defects=None):
        from gaitlab.envs.walk import WalkEnv
        from gaitlab.fitnesses.distance import DistanceFitness

        robot = controller.robot
        if defects is None:
            from gaitlab.engine.damage import DefectSet

            defects = DefectSet([], robot)
        env = WalkEnv.on_session(session, robot, defects, DistanceFitness(), controller, "discrete", control_dt,
                                 n_substeps, duration=duration)
        self._build(env)
        return env

    def _build(self, env) -> None:
        from stable_baselines3 import DQN
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.vec_env import DummyVecEnv

        c = self.config
        self.env = env
        self._returns = _Returns(env, c.reward_scale).env
        self.vec_env = DummyVecEnv([lambda: self._returns])
        restored = self._rng_states if self._pending is not None else None  # a checkpoint's, kept over the seeding
        with self._own_generators():
            self.model = DQN("MlpPolicy", self.vec_env, learning_rate=c.learning_rate, buffer_size=c.buffer_size,
                             learning_starts=c.learning_starts, batch_size=c.batch_size, gamma=c.gamma,
                             train_freq=(1, "episode"), gradient_steps=-1,
                             target_update_interval=c.target_update_interval,
                             policy_kwargs={"net_arch": [c.hidden, c.hidden]}, device="cpu", verbose=0,
                             seed=self.seed)
            # a logger that writes nothing: left to itself every learn() call makes a folder in the temp dir
            self.model.set_logger(Logger(folder=None, output_formats=[]))
            self.model.exploration_schedule = self._epsilon
            if self._pending is not None:
                self._load_model(self._pending)
                self._pending = None
        if restored is not None:
            self._rng_states = restored

    def _epsilon(self, _progress_remaining: float) -> float:
        c = self.config
        frac = min(1.0, self.model.num_timesteps / c.exploration_steps)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def learn(self, env) -> np.ndarray:
        """Train ``episodes_per_generation`` episodes; returns their (E,) returns [m, or the flip score]."""
        if self.model is None or env is not self.env:
            self._build(env)
        first = len(self._returns.returns)
        with self._own_generators():
            for _ in range(self.config.episodes_per_generation):
                # one learn() call with train_freq (1, "episode") collects exactly one episode, then trains
                self.model.learn(total_timesteps=1, reset_num_timesteps=False, progress_bar=False)
            self._gait = self._greedy_actions()
        returns = np.array(self._returns.returns[first:], dtype=float)
        self.evaluations += len(returns)
        self.last_returns = returns
        return returns

    def _greedy_actions(self) -> np.ndarray:
        """(P,) the greedy episode's actions from the initial state (the rest repeat its last action)."""
        env = self.env
        obs, _ = env.reset()
        actions = []
        while True:
            a, _ = self.model.predict(obs, deterministic=True)
            actions.append(int(a))
            obs, _, term, trunc, _ = env.step(int(a))
            if term or trunc:
                break
        self.model._last_obs = self.vec_env.reset()  # the next learning episode starts afresh
        n = self.controller.config.n_steps
        return np.array((actions + [actions[-1]] * n)[:n], dtype=float)

    def gait(self) -> np.ndarray:
        if self._gait is None:  # nothing learned yet
            return np.zeros(self.controller.config.n_steps)
        return self._gait.copy()

    # ------------------------------------------------------------------ state
    def _model_state(self) -> dict:
        m = self.model
        buf = m.replay_buffer
        return {
            "policy": _to_numpy(m.policy.state_dict()),
            "optimizer": _to_numpy(m.policy.optimizer.state_dict()),
            "buffer": {k: getattr(buf, k).copy() for k in ("observations", "next_observations", "actions",
                                                           "rewards", "dones", "timeouts")},
            "buffer_pos": int(buf.pos), "buffer_full": bool(buf.full),
            "num_timesteps": int(m.num_timesteps), "n_calls": int(m._n_calls), "n_updates": int(m._n_updates),
            "episode_num": int(m._episode_num), "returns": list(self._returns.returns),
            # random actions (exploration, and before learning_starts) come from the action space's generator
            "action_rng": m.action_space.np_random.bit_generator.state,
        }

    def _load_model(self, s: dict) -> None:
        m = self.model
        m.policy.load_state_dict(_to_torch(s["policy"]))
        m.policy.optimizer.load_state_dict(_to_torch(s["optimizer"]))
        buf = m.replay_buffer
        for k, v in s["buffer"].items():
            getattr(buf, k)[...] = v
        buf.pos, buf.full = int(s["buffer_pos"]), bool(s["buffer_full"])
        m.num_timesteps, m._n_calls, m._n_updates = int(s["num_timesteps"]), int(s["n_calls"]), int(s["n_updates"])
        m._episode_num = int(s["episode_num"])
        self._returns.returns[:] = list(s["returns"])
        m.action_space.np_random.bit_generator.state = s["action_rng"]
        m.exploration_rate = self._epsilon(0.0)

    def state_dict(self) -> dict:
        model = self._model_state() if self.model is not None else self._pending
        return {"name": self.name, "config": asdict(self.config), "seed": self.seed, "rng_states": self._rng_states,
                "model": model, "gait": self._gait, "generation": self.generation, "evaluations": self.evaluations,
                "best_params": self.best_params, "best_score": self.best_score}

    def load_state_dict(self, state: dict) -> None:
        if state.get("name") != self.name:
            raise ValueError(f"state of optimizer {state.get('name')!r} cannot load into {self.name!r}")
        self.config = build_config(DQNConfig, state["config"], "optimizer 'dqn'")
        self.seed = int(state["seed"])
        self._rng_states = state["rng_states"]
        self._gait = state["gait"]
        self.generation = state["generation"]
        self.evaluations = state["evaluations"]
        self.best_params = state["best_params"]
        self.best_score = state["best_score"]
        if self.model is not None and state["model"] is not None:
            with self._own_generators():
                self._load_model(state["model"])
        else:
            self._pending = state["model"]
