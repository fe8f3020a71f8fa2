"""What is validated and how: the :class:`Subject` (a gait and its conditions), the :class:`Options`
of a validation, and the subjects read from run folders. Engine-free."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError

#: friction factors of the sweep (multiplying the floor friction of the gait's scenario)
DEFAULT_FRICTIONS = (0.3, 0.5, 0.75, 1.0, 1.5)
#: physics timesteps of the sweep [s]; each must divide the control period (10 ms), hence 5 and not 4 ms
DEFAULT_TIMESTEPS = (0.001, 0.002, 0.005)
#: servo-command noise of the extra seeds [rad]
DEFAULT_NOISE_STD = 0.02


@dataclass
class Subject:
    """A gait to validate: controller, parameters and the conditions it runs under.

    Attributes:
        label: a name for the report; params: (P,) or (K, P) parameter vectors.
        defects: defect specs of the damage (scenario and extra defects).
        duration: episode length [s]; control_dt: control period [s].
        source: where it came from (file, preset, run).
    """

    label: str
    controller: str
    params: np.ndarray
    controller_config: dict = field(default_factory=dict)
    robot: str = "hexapod"
    defects: list = field(default_factory=list)
    duration: float = 10.0
    control_dt: float = 0.01
    source: dict = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return {"label": self.label, "controller": self.controller, "controller_config": self.controller_config,
                "robot": self.robot, "defects": self.defects, "duration_s": self.duration,
                "control_dt_s": self.control_dt, "source": self.source}


def replace_duration(subject: Subject, duration: float | None) -> Subject:
    """``subject`` with episodes of ``duration`` [s] (unchanged for None)."""
    return subject if duration is None else replace(subject, duration=float(duration))


#: The order of the built-in engines in a report (the first is the reference of the differences); other
#: installed engines follow in alphabetical order.
ENGINE_ORDER = ("mujoco", "pybullet", "drake")


def installed_backends(registry) -> tuple[str, ...]:
    """Every registered backend whose modules are installed (checked without importing them), built-ins
    first in :data:`ENGINE_ORDER`: the engines ``gaitlab validate`` plays a gait on by default."""
    names = [n for n in registry.names("backend") if registry.spec("backend", n).status()[0]]
    return tuple(sorted(names, key=lambda n: (ENGINE_ORDER.index(n) if n in ENGINE_ORDER else len(ENGINE_ORDER), n)))


@dataclass
class Options:
    """Options of a validation.

    Attributes:
        backends: engines; the first is the reference of the differences.
        seeds: episodes per engine (1: the nominal one only; see :mod:`gaitlab.reports.validation`).
        noise_std: servo-command noise of the extra seeds [rad].
        sweeps: run the friction and timestep sweeps; frictions: factors [-]; timesteps: [s].
        backend_config: options given to every backend.
        top_k: gaits of a run to score (RUN_DIR mode).
    """

    backends: tuple = ("mujoco", "pybullet")
    seeds: int = 1
    noise_std: float = DEFAULT_NOISE_STD
    sweeps: bool = True
    frictions: tuple = DEFAULT_FRICTIONS
    timesteps: tuple = DEFAULT_TIMESTEPS
    backend_config: dict = field(default_factory=dict)
    top_k: int = 10

    def __post_init__(self):
        if not self.backends:
            raise ConfigError("validate: give at least one backend")
        if len(set(self.backends)) != len(self.backends):
            raise ConfigError(f"validate: backend listed twice in {','.join(self.backends)}")
        if self.seeds < 1:
            raise ConfigError(f"validate: --seeds must be >= 1, got {self.seeds}")
        if not 0 <= self.noise_std <= 1:
            raise ConfigError(f"validate: noise std must be in [0, 1] rad, got {self.noise_std}")
        if self.top_k < 1:
            raise ConfigError(f"validate: --top-k must be >= 1, got {self.top_k}")
        for f in self.frictions:
            if not 0 < f <= 10:
                raise ConfigError(f"validate: friction factor {f} must be in (0, 10]")
        for ts in self.timesteps:
            if not 0 < ts <= 0.05:
                raise ConfigError(f"validate: timestep {ts} s must be in (0, 0.05]")


def check_timesteps(timesteps, control_dt: float) -> None:
    """ConfigError unless every timestep [s] divides the control period ``control_dt`` [s]."""
    for ts in timesteps:
        n = round(control_dt / ts)
        if n < 1 or abs(n * ts - control_dt) > 1e-9:
            raise ConfigError(f"validate: timestep {ts * 1000:g} ms does not divide the control period "
                              f"{control_dt * 1000:g} ms; use divisors such as 1, 2, 5 ms")


# ----------------------------------------------------------------------------- run folders
@dataclass
class RunEntry:
    """A run folder: its path, its :class:`~gaitlab.runs.config.RunConfig` and its gaits, best first."""

    path: Path
    config: Any
    gaits: list  # gait-file dicts, best first


def load_run(path, top_k: int) -> RunEntry:
    """A run folder's config and its top-k gaits (``top_gaits.json``, else ``best_gait.json``)."""
    from gaitlab.formats.gait import gait_from_json, load_gait
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import BEST_GAIT, RunStore

    store = RunStore(path)
    cfg = RunConfig.from_dict(store.read_config())
    gaits = store.read_top_gaits()
    if gaits:
        gaits = [gait_from_json(g, where=f"{path}/top_gaits.json") for g in gaits[:top_k]]
    elif (Path(path) / BEST_GAIT).is_file():
        gaits = [load_gait(Path(path) / BEST_GAIT)]
    else:
        raise ConfigError(f"run folder {str(path)!r} has no gaits yet (no top_gaits.json or best_gait.json)")
    return RunEntry(Path(path), cfg, gaits)


def run_subject(entry: RunEntry, duration: float | None = None) -> Subject:
    """The run's top gaits as one Subject with (K, P) params (they share controller, robot and damage).

    Every gait runs for ``duration`` [s] (default: the run's configured episode length), so the engines
    and the gaits are compared on equal episodes even where the optimizer jittered t_max.
    """
    g0 = entry.gaits[0]
    params = np.stack([np.asarray(g.params, dtype=float) for g in entry.gaits])
    return Subject(label=f"{entry.path.name}", controller=g0.controller, params=params,
                   controller_config=g0.controller_config, robot=g0.robot, defects=list(g0.defects),
                   duration=duration if duration is not None else entry.config.duration, control_dt=g0.control_dt,
                   source={"run": str(entry.path), "backend": entry.config.backend,
                           "optimizer": entry.config.optimizer, "fitness": entry.config.fitness})
