"""Engine-neutral data records: the parameter space of a controller and the Rollout of an episode."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitlab.api.errors import ConfigError


@dataclass(frozen=True, eq=False)
class ParamSpace:
    """The search space of a controller's flat parameter vector.

    Attributes:
        names: (P,) gene names, e.g. ``"leg0.coxa.A"``.
        low, high: (P,) hard bounds; every parameter vector an optimizer proposes lies inside them.
        init_low, init_high: (P,) range that random initialisation and GA mutation draw from.
        choices: optional per-gene discrete sets (index -> values) used instead of the init range,
            e.g. the study's frequencies B, E in {0, 2, 4, 6} rad/s.
        chromosome: genes per joint (7 for ``sincos``); a single-point crossover cuts each joint's
            chromosome once.
    """

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    init_low: np.ndarray
    init_high: np.ndarray
    choices: dict[int, tuple[float, ...]] = field(default_factory=dict)
    chromosome: int = 1

    def __post_init__(self) -> None:
        n = len(self.names)
        if self.chromosome < 1 or n % self.chromosome:
            raise ValueError(f"ParamSpace.chromosome {self.chromosome} must divide the size {n}")
        for name in ("low", "high", "init_low", "init_high"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"ParamSpace.{name} must have shape ({n},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.low > self.high) or np.any(self.init_low < self.low) or np.any(self.init_high > self.high):
            raise ValueError("ParamSpace needs low <= init_low <= init_high <= high")

    @property
    def size(self) -> int:
        """P, the number of parameters."""
        return len(self.names)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, P) parameter vectors drawn from the init ranges (and discrete choices)."""
        out = rng.uniform(self.init_low, self.init_high, size=(n, self.size))
        for i, values in self.choices.items():
            out[:, i] = rng.choice(np.asarray(values, dtype=float), size=n)
        return out

    def sample_gene(self, rng: np.random.Generator, index: np.ndarray) -> np.ndarray:
        """Redraw the genes at flat gene indices ``index`` (k,) from their init distribution -> (k,)."""
        index = np.asarray(index, dtype=int)
        out = rng.uniform(self.init_low[index], self.init_high[index])
        for k, i in enumerate(index):
            if int(i) in self.choices:
                out[k] = rng.choice(np.asarray(self.choices[int(i)], dtype=float))
        return out

    def clip(self, params: np.ndarray) -> np.ndarray:
        """Clip (..., P) parameters into the hard bounds."""
        return np.clip(params, self.low, self.high)

    def validate(self, params: np.ndarray, where: str = "params") -> np.ndarray:
        """Return ``params`` as a float (P,) array, or raise ConfigError naming the first bad gene."""
        try:
            arr = np.asarray(params, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: expected a list of {self.size} numbers") from None
        if arr.ndim != 1 or arr.shape[0] != self.size:
            raise ConfigError(f"{where}: expected {self.size} numbers, got shape {arr.shape}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ConfigError(f"{where}: parameter {self.names[bad[0]]} is not finite ({arr[bad[0]]})")
        tol = 1e-9
        out = np.flatnonzero((arr < self.low - tol) | (arr > self.high + tol))
        if out.size:
            i = out[0]
            raise ConfigError(
                f"{where}: parameter {self.names[i]} = {arr[i]:.6g} outside its bounds "
                f"[{self.low[i]:.6g}, {self.high[i]:.6g}]"
            )
        return arr


@dataclass(frozen=True, eq=False)
class Rollout:
    """What one batch of episodes produced, sampled at the control rate; identical on every engine.

    Shapes: B episodes, T samples (one per control step, the first at t = control_dt after the start),
    J joints, L legs. Units SI. Quaternions are (w, x, y, z), world frame; z is up, +x is forward.

    Attributes:
        t: (T,) sample times [s].
        base_pos: (B, T, 3) base (torso) position [m].
        base_quat: (B, T, 4) base orientation.
        base_start: (B, 3) base position at t = 0 [m], after the robot was placed.
        joint_pos: (B, T, J) joint angles [rad].
        joint_vel: (B, T, J) joint speeds [rad/s].
        joint_torque: (B, T, J) servo torques [N m].
        foot_pos: (B, T, L, 3) foot-centre positions [m].
        foot_vel: (B, T, L, 3) foot-centre linear velocities [m/s].
        foot_contact: (B, T, L) foot touching the floor.
        unstable: (B,) the simulation diverged (NaN or an exploding state); other fields are then
            unreliable for that episode.
        engine: name of the backend that produced it.
    """

    t: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_start: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
    foot_pos: np.ndarray
    foot_vel: np.ndarray
    foot_contact: np.ndarray
    unstable: np.ndarray
    engine: str = ""

    @property
    def batch_size(self) -> int:
        return int(self.base_pos.shape[0])

    @property
    def up_z(self) -> np.ndarray:
        """(B, T) z component of the body's up axis: 1 upright, < 0 upside down."""
        q = self.base_quat
        x, y = q[..., 1], q[..., 2]
        return 1.0 - 2.0 * (x * x + y * y)

    @property
    def flipped(self) -> np.ndarray:
        """(B,) the body was upside down (up axis below the horizon) at some time in the episode."""
        return np.any(self.up_z < 0.0, axis=1)

    def episode(self, i: int) -> Rollout:
        """The single-episode Rollout (B = 1) of episode ``i``."""
        sl = slice(i, i + 1)
        return Rollout(
            t=self.t,
            base_pos=self.base_pos[sl],
            base_quat=self.base_quat[sl],
            base_start=self.base_start[sl],
            joint_pos=self.joint_pos[sl],
            joint_vel=self.joint_vel[sl],
            joint_torque=self.joint_torque[sl],
            foot_pos=self.foot_pos[sl],
            foot_vel=self.foot_vel[sl],
            foot_contact=self.foot_contact[sl],
            unstable=self.unstable[sl],
            engine=self.engine,
        )


def concat_rollouts(parts: list[Rollout]) -> Rollout:
    """Join Rollouts of the same T along the batch axis."""
    if len(parts) == 1:
        return parts[0]
    fields = ("base_pos", "base_quat", "base_start", "joint_pos", "joint_vel", "joint_torque",
              "foot_pos", "foot_vel", "foot_contact", "unstable")
    joined = {f: np.concatenate([getattr(p, f) for p in parts], axis=0) for f in fields}
    return Rollout(t=parts[0].t, engine=parts[0].engine, **joined)


@dataclass(frozen=True)
class RolloutCost:
    """What a backend's rollout of one episode costs, declared from its options before anything is built.

    Attributes:
        physics_steps: physics steps of one episode.
        working_bytes: memory one episode holds while it runs, beyond its Rollout at the control rate
            (MuJoCo: the state and sensor data of every physics step) [bytes].
        in_flight: episodes that run at once in one rollout call (threads x episodes per call).
        parallel: cores one rollout call keeps busy.
        steps_per_second: nominal physics steps per second on one core for this robot.
    """

    physics_steps: int
    working_bytes: int = 0
    in_flight: int = 1
    parallel: int = 1
    steps_per_second: float = 10_000.0
