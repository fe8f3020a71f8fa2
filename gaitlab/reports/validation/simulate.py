"""Simulation of validation episodes through the shared :class:`gaitlab.engine.evaluate.Evaluator`.

Every episode goes the way a run's episodes go: controller targets, the damage's run-time defects,
the backend's rollout, then the shared plugin-boundary checks (:func:`gaitlab.engine.checks.check_rollout`
flags diverged episodes ``unstable`` on every engine; :func:`~gaitlab.engine.checks.check_scores`) and the
fitness. Validation adds two things on top of the damage, in :class:`EpisodeDefects`: the sweep's
extra defects (a friction factor on the damaged robot) and per-episode servo-command noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.api.defects import Fault
from gaitlab.engine.damage import DefectSet, build_defects
from gaitlab.engine.metrics import basic_metrics
from gaitlab.reports.validation.subject import DEFAULT_NOISE_STD, Subject


class Engines:
    """Backends by (name, config), built once and closed together; a context manager."""

    def __init__(self, registry, base_config: dict | None = None):
        self.registry = registry
        self.base_config = dict(base_config or {})
        self._open: dict[tuple, Any] = {}

    def get(self, name: str, **overrides):
        from gaitlab.engine.episode import make_backend

        cfg = {**self.base_config, **overrides}
        key = (name, tuple(sorted(cfg.items())))
        if key not in self._open:
            self._open[key] = make_backend(self.registry, name, cfg)
        return self._open[key]

    def close(self) -> None:
        for be in self._open.values():
            be.close()
        self._open.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class EpisodeDefects(DefectSet):
    """The damage of a batch of validation episodes, as the :class:`~gaitlab.engine.evaluate.Evaluator` sees it.

    Args:
        damage: the subject's damage (built for the intact robot).
        registry: the component registry (for the extra defects and the ``noise`` defect).
        extra: defect specs applied on top of the damage, to the robot the damage produced (e.g.
            ``[{"name": "friction", "factor": 0.5}]``: the factor multiplies the scenario's friction
            instead of conflicting with it); they also apply to the robot after a mid-episode fault.
        noise_seeds: per batch row, the seed of Gaussian servo-command noise (the ``noise`` defect, std
            ``noise_std`` [rad]) or None for the nominal episode. The noise is added to the controller's
            targets before the damage's run-time defects.
    """

    def __init__(self, damage: DefectSet, registry, extra: tuple = (), noise_seeds: tuple = (None,),
                 noise_std: float = DEFAULT_NOISE_STD):
        super().__init__(damage.defects, damage.intact)
        self.damage = damage
        robot, fault = damage.robot, damage.fault()
        self.extra = build_defects(list(extra), robot, registry) if extra else None
        if self.extra is not None:
            robot = self.extra.robot
            if fault is not None:
                after = fault.robot
                for d in self.extra.defects:
                    after = d.modify_robot(after)
                fault = Fault(fault.time, after)
        self._robot, self._fault = robot, fault
        noise_cls = registry.get("defect", "noise")
        self.noise_seeds = tuple(noise_seeds)
        self.noise = [None if s is None else noise_cls({"std": noise_std, "seed": int(s)}) for s in self.noise_seeds]

    @property
    def robot(self):
        """The robot as built at t = 0: the damaged robot with the extra defects applied."""
        return self._robot

    def fault(self) -> Fault | None:
        return self._fault

    def modify_targets(self, targets: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, T, J) targets [rad], B = len(noise_seeds): each row's noise, then the damage's run-time part."""
        if targets.shape[0] != len(self.noise):
            raise ValueError(f"EpisodeDefects: {targets.shape[0]} episodes for {len(self.noise)} noise seeds")
        rows = [tg if n is None else n.modify_targets(tg, t, self.damage.robot)
                for tg, n in zip(np.split(targets, targets.shape[0]), self.noise)]
        targets = np.concatenate(rows, axis=0)
        return self.damage.modify_targets(targets, t) if self.damage else targets

    def specs(self) -> list[dict[str, Any]]:
        return self.damage.specs() + (self.extra.specs() if self.extra is not None else [])

    def __bool__(self) -> bool:
        return True

    def describe(self) -> str:
        parts = [self.damage.describe()] + ([self.extra.describe()] if self.extra is not None else [])
        seeds = [s for s in self.noise_seeds if s is not None]
        if seeds:
            parts.append(f"noise seeds {', '.join(map(str, seeds))}")
        return " + ".join(parts)


@dataclass
class SimResult:
    """Episodes of one subject on one engine.

    Attributes:
        rollout: the checked Rollout of the batch, B = len(rows).
        rows: per episode ``(gait k, noise seed or None)``.
        mass: total mass of the simulated robot [kg]; robot: its RobotSpec.
        scores: (B,) fitness scores (after :func:`~gaitlab.engine.checks.check_scores`).
        failures: (B,) ``"unstable"``, ``"flipped"`` or None, as in a run.
    """

    rollout: Any
    rows: list
    mass: float
    robot: Any
    scores: np.ndarray | None = None
    failures: list | None = None

    def metrics(self, i: int) -> dict:
        """:func:`~gaitlab.engine.metrics.basic_metrics` of episode ``i``."""
        return basic_metrics(self.rollout, i, mass=self.mass)

    def episode_metrics(self) -> list[dict]:
        return [self.metrics(i) for i in range(len(self.rows))]


def simulate(subject: Subject, engines: Engines, backend: str, registry, extra_defects: tuple = (),
             noise_seeds: tuple = (None,), noise_std: float = DEFAULT_NOISE_STD, backend_config: dict | None = None,
             fitness=None) -> SimResult:
    """Play ``subject`` on ``backend``: every gait (K) x every noise seed (None = nominal) in one batch.

    The episodes go through :class:`~gaitlab.engine.evaluate.Evaluator`, so they carry the same failure
    flags and checks as a run's. ``extra_defects`` are applied on top of the subject's damage (see
    :class:`EpisodeDefects`); ``fitness`` scores the episodes (default: the ``distance`` fitness).
    """
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.engine.robots import build_robot

    damage = build_defects(subject.defects, build_robot(subject.robot), registry)
    ctrl = registry.get("controller", subject.controller)(damage.robot, subject.controller_config)
    params = np.atleast_2d(np.asarray(subject.params, dtype=float))
    for k, p in enumerate(params):
        ctrl.space.validate(p, f"{subject.label}: gait {k}")
    rows = [(k, seed) for k in range(params.shape[0]) for seed in noise_seeds]
    defects = EpisodeDefects(damage, registry, tuple(extra_defects), tuple(s for _, s in rows), noise_std)
    if fitness is None:
        fitness = registry.get("fitness", "distance")()
    be = engines.get(backend, **(backend_config or {}))
    robot = defects.robot
    evaluator = Evaluator(be, be.build(robot), ctrl, fitness, subject.duration, subject.control_dt, defects=defects)
    result = evaluator(params[[k for k, _ in rows]])
    return SimResult(rollout=result.rollout, rows=rows, mass=float(robot.total_mass), robot=robot,
                     scores=np.asarray(result.scores, dtype=float), failures=list(result.failures))
