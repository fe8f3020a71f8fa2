"""``gaitlab/Walk-v0``: a Gymnasium environment of any gaitlab robot, damage and backend.

The environment steps the backend's closed-loop step interface (:meth:`gaitlab.api.interfaces.Backend.session`)
on the same model a run evaluates, so its episodes are the engine's and the damage's own. See
docs/gymnasium.md for the full description; in short (J joints, L legs of the intact robot; a removed
leg's joints and foot read 0):

Observation, ``Box`` float32 of size 3 J + L + 8:

====================  =====  =============================================================  =========
slice                 size   meaning                                                        unit
====================  =====  =============================================================  =========
``joint_pos``         J      joint angles, in [-pi, pi]                                     rad
``joint_vel``         J      joint speeds, clipped to +-50                                  rad/s
``targets``           J      the joint targets held during the last step                    rad
``base_quat``         4      body orientation (w, x, y, z), world frame                     -
``base_vel``          3      body velocity over the last step, world frame, clipped +-10    m/s
``base_height``       1      body (torso) height above the floor, clipped to +-10           m
``foot_contact``      L      1 where the foot touches the floor, else 0                     -
====================  =====  =============================================================  =========

(:attr:`WalkEnv.observation_slices` gives the slices.) Actions, by ``action_type``:

* ``targets``: ``Box(-1, 1, (J,))``, mapped linearly onto each joint's limits (-1 low, +1 high), held
  for ``step_time`` seconds;
* ``deltas``: ``Box(-1, 1, (J,))``, times ``max_delta`` [rad] added to the current targets (clipped into
  the joint limits), held for ``step_time``;
* ``discrete``: ``Discrete(A)``, an action of the ``angles`` controller (:mod:`gaitlab.controllers.angles`;
  one actuator to one of its selectable angles, A = 12 with its defaults), the joints interpolated over
  ``step_time`` exactly as that controller's open-loop trajectory, so a greedy action sequence is an
  ``angles`` gait that ``gaitlab eval`` replays.

Reward: the increase of the fitness's score over the step. With the ``distance`` fitness and no terms
that is the forward (+x) progress of the body [m]; with its yaw/tilt/drift/contact weights the score of
the episode so far is recomputed each step (:mod:`gaitlab.fitnesses.terms`). An episode whose body
turns upside down (or whose simulation diverges) terminates with a last reward that makes the return
the fitness's ``flipped_score`` (``unstable_score``): the return of every episode is the fitness's score
of the episode played. Episodes are truncated after ``duration`` seconds.

Damage: the scenario's and the extra defects apply as in a run (the robot's structure, servos, locks,
friction, payloads; run-time target defects such as latency and noise on the targets played); pushes
and mid-episode faults (``fault-at``) need the open-loop rollout and are refused.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gaitlab.api.errors import ConfigError

ACTION_TYPES = ("targets", "deltas", "discrete")
#: observation bounds (values beyond them are clipped): joint speed [rad/s], body speed [m/s], height [m]
MAX_JOINT_SPEED = 50.0
MAX_BODY_SPEED = 10.0
MAX_HEIGHT = 10.0
#: fitnesses whose score the environment can recompute from the step interface's observations
STEP_FITNESSES = ("distance",)


class WalkEnv(gym.Env):
    """A gaitlab robot on a gaitlab backend as a Gymnasium environment (see the module docstring).

    Args:
        robot: a registered robot's name; scenario: a damage scenario; defects: extra defect specs.
        backend: ``mujoco`` or ``pybullet`` (any backend with a step interface); backend_config: its options.
        fitness: the reward's fitness (``distance``); fitness_config: its options (flip score, term weights).
        action_type: ``targets``, ``deltas`` or ``discrete`` (see the module docstring).
        control_dt: control period [s] (targets change at most this often; a multiple of the timestep).
        step_time: duration of one environment step [s] (a multiple of ``control_dt``); for ``discrete``
            the ``angles`` controller's ``step_time`` (default 0.2 s), otherwise 0.05 s.
        duration: episode length [s] before truncation.
        max_delta: largest change of a target per step for ``deltas`` [rad].
        angles_config: options of the ``angles`` controller (``discrete``).
        render_mode: None (rendering is gaitlab's ``render`` command).
    """

    metadata = {"render_modes": []}

    def __init__(self, robot: str = "hexapod", scenario: str = "intact", defects: tuple = (),
                 backend: str = "mujoco", backend_config: dict | None = None, fitness: str = "distance",
                 fitness_config: dict | None = None, action_type: str = "targets", control_dt: float = 0.01,
                 step_time: float | None = None, duration: float = 5.0, max_delta: float = 0.1,
                 angles_config: dict | None = None, render_mode: str | None = None):
        from gaitlab.engine.episode import EpisodeSpec, build_episode
        from gaitlab.engine.registry import get_registry
        from gaitlab.engine.scenarios import check_scenario, get_scenario

        if action_type not in ACTION_TYPES:  # before anything is built
            raise ConfigError(f"action_type must be one of {', '.join(ACTION_TYPES)}, got {action_type!r}")
        if render_mode is not None:
            raise ConfigError("WalkEnv does not render; use 'gaitlab render' on a gait file")
        self.render_mode = None
        registry = get_registry()
        from gaitlab.engine.robots import build_robot

        check_scenario(scenario, build_robot(robot, registry), registry)
        specs = tuple(dict(d) for d in get_scenario(scenario).defects) + tuple(defects)
        controller = "angles" if action_type == "discrete" else "sine"
        self.spec_episode = EpisodeSpec(robot=robot, defects=specs, controller=controller,
                                        controller_config=dict(angles_config or {}) if controller == "angles" else {},
                                        backend=backend, backend_config=dict(backend_config or {}),
                                        fitness=fitness, fitness_config=dict(fitness_config or {}),
                                        duration=float(duration), control_dt=float(control_dt))
        self._episode = build_episode(self.spec_episode, registry)
        ep = self._episode
        try:
            if not ep.backend.capabilities.step_session:
                raise ConfigError(f"backend {backend!r} has no step interface")
            self._setup(ep.backend.session(ep.model), ep.robot, ep.defects, ep.fitness,
                        ep.controller if action_type == "discrete" else None, action_type, control_dt,
                        ep.backend.substeps(control_dt), step_time, duration, max_delta)
        except BaseException:
            ep.close()
            raise

    @classmethod
    def on_session(cls, session, robot, defects, fitness, controller=None, action_type: str = "discrete",
                   control_dt: float = 0.01, n_substeps: int = 1, step_time: float | None = None,
                   duration: float = 5.0, max_delta: float = 0.1) -> WalkEnv:
        """The environment on an open step ``session`` of ``robot`` (the damaged robot as built), with its
        DefectSet, a Fitness and, for ``discrete``, the ``angles`` controller: what an episodic learner builds
        from a run's components. The caller owns the session."""
        env = cls.__new__(cls)
        env.render_mode = None
        env._setup(session, robot, defects, fitness, controller, action_type, control_dt, n_substeps, step_time,
                   duration, max_delta)
        return env

    def _setup(self, session, robot, defects, fitness, controller, action_type, control_dt, n_substeps,
               step_time, duration, max_delta) -> None:
        if action_type not in ACTION_TYPES:
            raise ConfigError(f"action_type must be one of {', '.join(ACTION_TYPES)}, got {action_type!r}")
        if fitness.name not in STEP_FITNESSES:
            raise ConfigError(f"the environment's reward needs a fitness it can score step by step "
                              f"({', '.join(STEP_FITNESSES)}), got {fitness.name!r}")
        if action_type == "discrete" and controller.name != "angles":
            raise ConfigError("action_type 'discrete' plays actions of the 'angles' controller")
        if not duration > 0 or not control_dt > 0 or not max_delta > 0:
            raise ConfigError("duration, control_dt and max_delta must be > 0")
        if defects and (defects.pushes() or defects.fault() is not None):
            raise ConfigError("pushes and mid-episode faults (fault-at) are not supported by the environment")
        self.robot = robot
        self.defects = defects
        self.fitness = fitness
        self.controller = controller if action_type == "discrete" else None
        self.session = session
        self.n_substeps = int(n_substeps)
        self.action_type = action_type
        self.control_dt = float(control_dt)
        if step_time is None:
            step_time = self.controller.config.step_time if self.controller is not None else 0.05
        if self.controller is not None and abs(step_time - self.controller.config.step_time) > 1e-9:
            raise ConfigError("for action_type 'discrete' set the step time with angles_config={'step_time': ...}")
        self.step_time = float(step_time)
        self.samples_per_step = int(round(self.step_time / self.control_dt))
        if self.samples_per_step < 1 or abs(self.samples_per_step * self.control_dt - self.step_time) > 1e-9:
            raise ConfigError(f"step_time {self.step_time} s must be a multiple of control_dt {self.control_dt} s")
        self.duration = float(duration)
        self.max_steps = max(1, int(round(self.duration / self.step_time)))
        if self.controller is not None:
            self.max_steps = min(self.max_steps, self.controller.config.n_steps)
        self.max_delta = float(max_delta)
        self.limits = np.asarray(self.robot.joint_limits, dtype=float)  # (J, 2)
        j, n_l = self.robot.n_joints, self.robot.n_legs
        self.n_joints, self.n_legs = j, n_l
        self._weights = self.fitness.config.weights  # the step fitnesses (distance) declare their terms
        self._flipped_score = float(self.fitness.config.flipped_score)
        self._unstable_score = float(self.fitness.config.unstable_score)

        sizes = [("joint_pos", j), ("joint_vel", j), ("targets", j), ("base_quat", 4), ("base_vel", 3),
                 ("base_height", 1), ("foot_contact", n_l)]
        self.observation_slices: dict[str, slice] = {}
        start = 0
        for name, n in sizes:
            self.observation_slices[name] = slice(start, start + n)
            start += n
        low, high = np.zeros(start, dtype=np.float32), np.zeros(start, dtype=np.float32)
        bounds = {"joint_pos": (-np.pi, np.pi), "joint_vel": (-MAX_JOINT_SPEED, MAX_JOINT_SPEED),
                  "targets": (self.limits[:, 0], self.limits[:, 1]), "base_quat": (-1.0, 1.0),
                  "base_vel": (-MAX_BODY_SPEED, MAX_BODY_SPEED), "base_height": (-MAX_HEIGHT, MAX_HEIGHT),
                  "foot_contact": (0.0, 1.0)}
        for name, (lo, hi) in bounds.items():
            low[self.observation_slices[name]], high[self.observation_slices[name]] = lo, hi
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        if action_type == "discrete":
            self.action_space = spaces.Discrete(self.controller.n_actions)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (j,), dtype=np.float32)
        n_samples = self.max_steps * self.samples_per_step
        self._history = np.zeros((n_samples, j))  # targets played so far (before run-time defects)
        self._times = np.arange(n_samples) * self.control_dt
        self._reset_buffers()

    # ---------------------------------------------------------------------------------- helpers
    def _reset_buffers(self) -> None:
        n = self.max_steps * self.samples_per_step
        self._n = 0  # control samples played
        self._k = 0  # environment steps taken
        self._pos = np.zeros((n, 3))
        self._quat = np.zeros((n, 4))
        self._contact = np.zeros((n, self.n_legs), dtype=bool)
        self._score = 0.0
        self._targets = np.zeros(self.n_joints)
        self._actions: list[int] = []
        self._state = self.controller.initial_state() if self.controller is not None else None

    def _observation(self, obs: dict, prev_pos: np.ndarray) -> np.ndarray:
        s = self.observation_slices
        out = np.zeros(self.observation_space.shape, dtype=np.float32)
        out[s["joint_pos"]] = obs["joint_pos"]
        out[s["joint_vel"]] = obs["joint_vel"]
        out[s["targets"]] = self._targets
        out[s["base_quat"]] = np.clip(obs["base_quat"], -1.0, 1.0)
        out[s["base_vel"]] = (obs["base_pos"] - prev_pos) / self.step_time
        out[s["base_height"]] = obs["base_pos"][2]
        out[s["foot_contact"]] = obs.get("foot_contact", np.zeros(self.n_legs))
        return np.clip(np.nan_to_num(out, nan=0.0), self._obs_low, self._obs_high)

    def _step_targets(self, action) -> np.ndarray:
        """(S, J) targets of this step before run-time defects [rad]."""
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        if self.action_type == "discrete":
            a = int(action)
            if not self.action_space.contains(a):
                raise ValueError(f"action {action!r} is not in {self.action_space}")
            self._actions.append(a)
            self._state = self.controller.apply(self._state, a)
            n = self.controller.config.n_steps
            acts = np.array(self._actions + [a] * (n - len(self._actions)), dtype=float)
            t = (self._k * self.samples_per_step + np.arange(self.samples_per_step)) * self.control_dt
            return self.controller.trajectory(acts[None], t)[0]
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        if a.shape != (self.n_joints,):
            raise ValueError(f"action must have shape ({self.n_joints},), got {np.shape(action)}")
        if self.action_type == "targets":
            target = lo + (a + 1.0) * 0.5 * (hi - lo)
        else:
            target = np.clip(self._targets + self.max_delta * a, lo, hi)
        return np.repeat(target[None], self.samples_per_step, axis=0)

    def _prefix_score(self) -> float:
        """The fitness's score of the samples played so far, before the flip / divergence substitution."""
        n = self._n
        start = self._start
        score = float(self._pos[n - 1, 0] - start[0])
        if not self._weights:
            return score
        from gaitlab.api.types import Rollout
        from gaitlab.fitnesses.terms import TERM_FUNCTIONS

        z = np.zeros((1, n, self.n_joints))
        feet = np.zeros((1, n, self.n_legs, 3))
        ro = Rollout(t=self._times[:n] + self.control_dt, base_pos=self._pos[None, :n], base_quat=self._quat[None, :n],
                     base_start=start[None], joint_pos=z, joint_vel=z, joint_torque=z, foot_pos=feet, foot_vel=feet,
                     foot_contact=self._contact[None, :n], unstable=np.zeros(1, dtype=bool))
        for name, w in self._weights.items():
            score -= w * float(TERM_FUNCTIONS[name](ro)[0])
        return score

    # ---------------------------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Back to the robot's initial state (deterministic: the engines are). Returns (observation, info)."""
        super().reset(seed=seed)
        obs = self.session.reset()
        self._reset_buffers()
        self._start = np.asarray(obs["base_pos"], dtype=float).copy()
        return self._observation(obs, self._start), {"time": 0.0}

    def step(self, action):
        """Play one step of ``step_time`` seconds; returns (observation, reward, terminated, truncated, info)."""
        if self._k >= self.max_steps:
            raise RuntimeError("step() after the episode ended: call reset()")
        targets = self._step_targets(action)
        s0, s1 = self._n, self._n + self.samples_per_step
        self._history[s0:s1] = targets
        played = targets
        if self.defects:  # run-time damage on the whole history, as on an open-loop trajectory of it
            played = self.defects.modify_targets(self._history[None, :s1], self._times[:s1])[0, s0:s1]
        prev = self._pos[s0 - 1] if s0 else self._start
        flipped = unstable = False
        obs = None
        for i, target in enumerate(played):
            obs = self.session.step(target, self.n_substeps)
            n = s0 + i
            self._pos[n], self._quat[n] = obs["base_pos"], obs["base_quat"]
            self._contact[n] = obs.get("foot_contact", False)
            self._n = n + 1
            q = obs["base_quat"]
            if not (np.all(np.isfinite(obs["base_pos"])) and np.all(np.isfinite(q))):
                unstable = True
                break
            if 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2) < 0.0:
                flipped = True
                break
        self._targets = targets[-1].copy()
        self._k += 1
        if unstable or flipped:
            final = self._unstable_score if unstable else self._flipped_score
            reward, terminated = final - self._score, True
            self._score = final
        else:
            score = self._prefix_score()
            reward, terminated = score - self._score, False
            self._score = score
        truncated = not terminated and self._k >= self.max_steps
        info = {"time": self._n * self.control_dt, "flipped": flipped, "unstable": unstable, "score": self._score}
        return self._observation(obs, prev), float(reward), terminated, truncated, info

    @property
    def actions(self) -> np.ndarray:
        """(K,) the discrete actions of this episode so far (``discrete`` only)."""
        return np.array(self._actions, dtype=float)

    def close(self) -> None:
        ep = self.__dict__.pop("_episode", None)
        if ep is not None:
            ep.close()
        super().close()


def make_walk_env(**kwargs: Any) -> WalkEnv:
    """The environment's entry point (``gymnasium.make("gaitlab/Walk-v0", **kwargs)``)."""
    return WalkEnv(**kwargs)
