"""Abstract interfaces that plugins implement: Backend, Controller, Fitness.

The Optimizer interface lives in :mod:`gaitlab.api.optimizer` (it owns more shared logic).
Each component declares a frozen dataclass ``Config``; constructors take ``config`` as a mapping or a
``Config`` instance and validate it with :func:`gaitlab.api.config.build_config`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.types import ParamSpace, Rollout, RolloutCost


@dataclass(frozen=True)
class EmptyConfig:
    """A component without options."""


class Component:
    """Shared config handling: ``Config`` class attribute, ``self.config`` instance."""

    kind: ClassVar[str] = "component"
    name: ClassVar[str] = ""
    Config: ClassVar[type] = EmptyConfig

    def _init_config(self, config: Any) -> None:
        self.config = build_config(self.Config, config, f"{self.kind} {self.name or type(self).__name__!r}")


# ---------------------------------------------------------------------------------------- backend
@dataclass(frozen=True)
class BackendCapabilities:
    """What a backend declares it can do; executors and commands read this, they never probe.

    Attributes:
        batch: ``rollout`` runs a whole (B, T, J) batch in one call faster than episode by episode.
        threads: the backend's ``Config`` has a ``threads`` option and runs a batch on that many threads
            in this process (the ``threads`` executor).
        timestep: the backend's ``Config`` has a ``timestep`` option [s] (``--timestep``).
        step_session: :meth:`Backend.session` gives a closed-loop step interface (episodic learners).
        render: :meth:`Backend.render` plays an episode into RGB frames.
        model_edits: the backend applies the robot's ``model_edits`` (:class:`gaitlab.api.robot.ModelEdit`)
            to the model it emits (a payload).
        pushes: ``rollout`` accepts ``pushes`` (:class:`gaitlab.api.defects.Push`: forces on the body during
            the episode).
        early_stop: ``rollout`` accepts ``early_stop=True``: an episode may stop at a control sample at which
            its body is upside down (:attr:`Rollout.flipped` is then decided); its later samples repeat the
            last one it played, and the samples of the episodes that do not stop are bit-identical to a
            rollout without early stop.
    """

    batch: bool = False
    threads: bool = False
    timestep: bool = True
    step_session: bool = False
    render: bool = False
    model_edits: bool = False
    pushes: bool = False
    early_stop: bool = False


class Backend(Component, abc.ABC):
    """A physics engine.

    ``build`` turns a RobotSpec into an engine model; ``rollout`` plays open-loop joint targets on
    a batch of copies of that model from the same initial state and returns a Rollout.
    Backends are context managers; ``close()`` frees engine resources.
    """

    kind = "backend"
    #: What the backend can do, declared (never probed): see :class:`BackendCapabilities`.
    capabilities: ClassVar[BackendCapabilities] = BackendCapabilities()
    #: Named fidelity profiles: profile name -> backend options (``--fidelity``; see
    #: :func:`gaitlab.engine.fidelity.resolve_fidelity`). ``reference`` (the backend's defaults) always exists.
    fidelity_profiles: ClassVar[dict[str, dict]] = {"reference": {}}
    #: Nominal physics steps per second on one core (the default :meth:`rollout_cost` uses it).
    nominal_steps_per_second: ClassVar[float] = 10_000.0

    @classmethod
    def rollout_cost(cls, config: Any, robot, control_steps: int, substeps: int) -> RolloutCost:
        """What rolling out one episode of ``control_steps`` control steps of ``substeps`` physics steps each
        costs with the options ``config`` (a mapping or Config) on ``robot``, estimated from numbers alone,
        before the engine is imported (see :mod:`gaitlab.engine.budget`).

        The default: no memory beyond the Rollout, one episode at a time on one core at
        :attr:`nominal_steps_per_second`. A backend that buffers every physics step (MuJoCo) or runs
        episodes on threads overrides it.
        """
        return RolloutCost(physics_steps=int(control_steps) * int(substeps),
                           steps_per_second=cls.nominal_steps_per_second)

    def __init__(self, config: Any = None):
        self._init_config(config)

    @property
    @abc.abstractmethod
    def timestep(self) -> float:
        """Physics step [s]."""

    @abc.abstractmethod
    def build(self, robot) -> Any:
        """Compile ``robot`` (a RobotSpec) into a model handle for :meth:`rollout`."""

    @abc.abstractmethod
    def rollout(self, model: Any, targets: np.ndarray, control_dt: float, fault=None) -> Rollout:
        """Play joint targets.

        Args:
            model: from :meth:`build`.
            targets: (B, T, J) joint-angle targets [rad], held for ``control_dt`` each (zero-order
                hold); target k acts during [k dt_c, (k+1) dt_c).
            control_dt: control period [s], an integer multiple of the physics timestep.
            fault: optional :class:`gaitlab.api.defects.Fault`: from control step
                ``round(fault.time / control_dt)`` on, the robot is ``fault.robot`` (same structure;
                servos, locks and friction may differ).

        Backends declaring ``capabilities.pushes`` also take ``pushes=`` and those declaring
        ``capabilities.early_stop`` ``early_stop=`` (see :class:`BackendCapabilities`); the Evaluator passes
        them only when they are used.

        Returns:
            Rollout with T samples, sample k taken at (k + 1) control_dt.
        """

    @staticmethod
    def fault_step(fault, control_dt: float, n_steps: int) -> int | None:
        """Control step at which ``fault`` takes effect, or None if it falls outside the episode."""
        if fault is None:
            return None
        k = int(round(fault.time / control_dt))
        return k if 0 < k < n_steps else None

    def substeps(self, control_dt: float) -> int:
        """Physics steps per control step; raises ConfigError if ``control_dt`` is not a multiple."""
        from gaitlab.api.errors import ConfigError

        n = round(control_dt / self.timestep)
        if n < 1 or abs(n * self.timestep - control_dt) > 1e-9:
            raise ConfigError(
                f"control period {control_dt} s must be a positive multiple of the timestep {self.timestep} s"
            )
        return n

    def session(self, model: Any) -> StepSession:
        """A closed-loop step interface on ``model`` (for learners that act on observations)."""
        raise NotImplementedError(f"backend {self.name!r} has no step interface")

    def render(self, model: Any, states, camera, options) -> np.ndarray:
        """Draw poses of ``model``'s robot (declare ``capabilities.render``; see :mod:`gaitlab.engine.render`).

        Args:
            model: from :meth:`build`.
            states: :class:`gaitlab.engine.render.FrameStates`: F base poses and joint angles (sampled from
                a Rollout) and the robot(s) to draw, damage marked.
            camera: :class:`gaitlab.engine.render.CameraPath`: the camera of every frame.
            options: :class:`gaitlab.engine.render.RenderOptions`: size, quality.

        Returns:
            (F, H, W, 3) uint8 RGB frames. Must not step the physics or change ``model``'s dynamics: a
            rendered episode is the evaluated one.
        """
        raise NotImplementedError(f"backend {self.name!r} cannot render")

    def model_mass(self, model: Any) -> float | None:
        """Mass of ``model`` as the engine computes it [kg] (the robot-equality checks compare it), or None
        where the engine does not report it."""
        return None

    def model_approximations(self, model: Any) -> tuple[str, ...]:
        """Where ``model`` departs from its robot's description by an approximation of the engine's, each in
        words (e.g. ``"armature approximated on PyBullet (...)"``); validation reports print them. () where
        the model is what the robot describes."""
        return ()

    def close(self) -> None:
        """Release engine resources (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class StepSession(abc.ABC):
    """Closed-loop stepping of one robot: the same engine and model as ``Backend.rollout``.

    Observations are dicts of numpy arrays: ``time`` [s], ``base_pos`` (3,) [m], ``base_quat`` (4,)
    (w, x, y, z), ``joint_pos`` (J,) [rad] and ``joint_vel`` (J,) [rad/s] (zeros for removed legs), and,
    as in a :class:`Rollout` sample: ``joint_torque`` (J,) [N m] (the servo torques of the last physics
    step; zeros before the first), ``foot_pos`` (L, 3) [m] and ``foot_vel`` (L, 3) [m/s] (world frame,
    zeros for removed legs) and ``foot_contact`` (L,) bool (the foot touches the floor now; False for
    removed legs).
    """

    #: The simulation of this session diverged (its engine says so; the Evaluator then stops the episode).
    diverged: bool = False

    def apply_fault(self, robot) -> None:
        """From now on the robot is ``robot`` (same structure: servos, locks, friction may differ), as
        :class:`gaitlab.api.defects.Fault` does in ``rollout``; ``reset`` restores the session's own robot.
        Sessions that cannot raise NotImplementedError (closed-loop runs then refuse ``fault-at``)."""
        raise NotImplementedError(f"{type(self).__name__} cannot switch the robot mid-episode")

    @abc.abstractmethod
    def reset(self) -> dict:
        """Back to the initial state; returns the observation."""

    @abc.abstractmethod
    def step(self, targets: np.ndarray, n_substeps: int) -> dict:
        """Hold joint targets (J,) [rad] for ``n_substeps`` physics steps; returns the observation."""

    @abc.abstractmethod
    def observe(self) -> dict:
        """The current observation."""


# ------------------------------------------------------------------------------------- controller
class Controller(Component, abc.ABC):
    """An open-loop gait law: a flat parameter vector per robot -> joint-angle targets over time.

    Subclasses set ``self.space`` (a ParamSpace) in ``__init__`` and implement ``_trajectory``;
    the public ``trajectory`` checks shapes and clips the output into the joint limits.
    """

    #: Played on the step interface (:class:`ClosedLoopController`), not as an open-loop trajectory.
    closed_loop: ClassVar[bool] = False
    #: The preset (a key of :meth:`presets`) a run's optimizer is given as its starting gait (a GA's
    #: ``init=tripod``) and a study's hand-made reference gait; a controller without it starts from none.
    start_preset: ClassVar[str] = "tripod"

    kind = "controller"

    def __init__(self, robot, config: Any = None):
        self._init_config(config)
        self.robot = robot
        self.limits = robot.joint_limits  # (J, 2)
        self.space: ParamSpace

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    def trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Joint targets.

        Args:
            params: (B, P) or (P,) parameter vectors.
            t: (T,) times [s].

        Returns:
            (B, T, J) joint-angle targets [rad] within the joint limits ((T, J) for a (P,) input).
        """
        params = np.asarray(params, dtype=float)
        single = params.ndim == 1
        p2 = params[None] if single else params
        if p2.ndim != 2 or p2.shape[1] != self.space.size:
            raise ValueError(f"controller {self.name!r}: params must be (B, {self.space.size}), got {params.shape}")
        t = np.asarray(t, dtype=float)
        from gaitlab.api.faults import bad_value

        raw = self._trajectory(p2, t)
        expected = (p2.shape[0], t.size, self.limits.shape[0])
        try:
            out = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise bad_value(self, f"{type(raw).__name__} from trajectory, expected a {expected} array of "
                                  f"numbers") from None
        if out.shape != expected:
            raise bad_value(self, f"shape {out.shape} from trajectory, expected {expected}")
        out = np.clip(out, self.limits[:, 0], self.limits[:, 1])
        return out[0] if single else out

    @abc.abstractmethod
    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P), (T,) -> (B, T, J) unclipped joint targets [rad]."""

    def presets(self) -> dict[str, np.ndarray]:
        """Named parameter vectors (P,) of this controller for this robot, e.g. ``{"tripod": ...}``."""
        return {}

    def preset(self, name: str) -> np.ndarray:
        from gaitlab.api.errors import ConfigError

        presets = self.presets()
        if name not in presets:
            known = ", ".join(sorted(presets)) or "none"
            raise ConfigError(f"controller {self.name!r} has no preset {name!r}; presets: {known}")
        return np.asarray(presets[name], dtype=float)


class ClosedLoopController(Controller):
    """A gait law that acts on what the robot senses: observation -> joint targets at every control step.

    The Evaluator runs it on the backend's step interface (:meth:`Backend.session`) instead of
    ``Backend.rollout``, episode by episode or (MuJoCo) the batch stepped together, and builds the same
    :class:`Rollout`, so fitness, measures and failure flags are unchanged (:mod:`gaitlab.engine.closedloop`).
    Subclasses set ``self.space`` as any controller and implement :meth:`reset` and :meth:`act`. The
    target of control step k is held for [k dt_c, (k+1) dt_c) and computed from the observation at
    k dt_c (the initial state for k = 0). :meth:`trajectory` has no meaning here and raises ConfigError.
    """

    closed_loop: ClassVar[bool] = True

    @abc.abstractmethod
    def reset(self, params: np.ndarray, t: np.ndarray) -> Any:
        """The controller state at the start of B episodes.

        Args:
            params: (B, P) parameter vectors (within ``space``'s bounds).
            t: (T,) start times [s] of the episode's control steps (k dt_c).

        Returns:
            Any state object; :meth:`act` gets it back (and may change it in place or return a new one).
        """

    @abc.abstractmethod
    def act(self, obs: dict, k: int, state: Any) -> tuple[np.ndarray, Any]:
        """Joint targets of control step ``k`` for B episodes.

        Args:
            obs: the :class:`StepSession` observation of every episode stacked: ``time`` (B,) [s],
                ``base_pos`` (B, 3) [m], ``base_quat`` (B, 4), ``joint_pos`` / ``joint_vel`` (B, J) [rad],
                [rad/s], ``joint_torque`` (B, J) [N m], ``foot_pos`` / ``foot_vel`` (B, L, 3) [m], [m/s],
                ``foot_contact`` (B, L) bool.
            k: the control step (0 .. T-1); state: from :meth:`reset` or the previous :meth:`act`.

        Returns:
            (B, J) joint targets [rad] (clipped to the joint limits by the caller) and the new state.
        """

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        from gaitlab.api.errors import ConfigError

        raise ConfigError(f"controller {self.name!r} is closed loop: it has no open-loop trajectory (it is played "
                          "on the backend's step interface by the Evaluator)")


def is_closed_loop(controller) -> bool:
    """True for a controller played on the step interface (:class:`ClosedLoopController`)."""
    return controller.closed_loop


# ---------------------------------------------------------------------------------------- fitness
class Fitness(Component, abc.ABC):
    """Scores a Rollout; higher is better."""

    kind = "fitness"

    @property
    def flip_decides(self) -> bool:
        """True if an episode's score is fixed once its body is upside down (:attr:`Rollout.flipped`),
        whatever it does afterwards: early stop may then end such episodes without changing any score.
        Default False (a fitness must declare it)."""
        return False

    def __init__(self, config: Any = None):
        self._init_config(config)

    @abc.abstractmethod
    def __call__(self, rollout: Rollout) -> np.ndarray:
        """(B,) scores of the B episodes in ``rollout``."""
