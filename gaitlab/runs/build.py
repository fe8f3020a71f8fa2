"""Assembly of a run's parts from its RunConfig: the episode (robot, damage, controller, backend), the
executor, the multi-engine variants, the optimizer and the budget check, each built once."""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitlab.api.config import build_config
from gaitlab.api.episodic import EpisodicLearner
from gaitlab.api.errors import ConfigError, short_repr
from gaitlab.api.faults import bad_value, plugin_code
from gaitlab.engine.budget import BatchPlan, plan_batch
from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.engine.evaluate import Evaluator
from gaitlab.engine.executors import make_executor
from gaitlab.engine.robots import build_robot
from gaitlab.runs.config import RunConfig

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


@dataclass
class Components:
    """The live pieces of a run; ``robot`` is the damaged robot as built."""

    robot: Any
    backend: Any
    model: Any
    controller: Any
    fitness: Any
    evaluator: Evaluator
    defects: Any = None
    executor: Any = None
    #: The other variants' pieces in a multi-variant run (closed with these).
    others: list = field(default_factory=list)

    def close(self) -> None:
        self.evaluator.close()
        if self.executor is not None:
            self.executor.close()
        self.backend.close()
        for other in self.others:
            other.close()


def measure_specs(cfg: RunConfig, registry) -> list:
    """The measures of a run: those its optimizer needs, then the run's own (a name only once)."""
    from gaitlab.engine.measuring import parse_measure

    needed = list(registry.get("optimizer", cfg.optimizer).required_measures(cfg.optimizer_config))
    names = {parse_measure(m)[0] for m in needed}
    return needed + [m for m in cfg.measures if parse_measure(m)[0] not in names]


def episode_spec(cfg: RunConfig, registry, backend_config: dict | None = None) -> EpisodeSpec:
    """The EpisodeSpec of a run: its robot, the scenario's and extra defects, controller, backend, fitness,
    the measures its optimizer needs and its own, duration and control period."""
    return EpisodeSpec(robot=cfg.robot, defects=tuple(cfg.defect_specs()), controller=cfg.controller,
                       controller_config=dict(cfg.controller_config), backend=cfg.backend,
                       backend_config=dict(cfg.backend_config if backend_config is None else backend_config),
                       fitness=cfg.fitness, fitness_config=dict(cfg.fitness_config),
                       measures=tuple(measure_specs(cfg, registry)), duration=float(cfg.duration),
                       control_dt=float(cfg.control_dt), early_stop=bool(cfg.early_stop),
                       max_memory=float(cfg.max_memory))


def run_backend_config(cfg: RunConfig, registry, fidelity: str | None = None) -> dict:
    """The backend options of ``cfg`` at ``fidelity`` (default: the run's): the fidelity profile's options
    with the run's own ``backend_config`` on top."""
    from gaitlab.engine.fidelity import resolve_fidelity

    return resolve_fidelity(registry.get("backend", cfg.backend), cfg.fidelity if fidelity is None else fidelity,
                            cfg.backend_config)


def check_budget(cfg: RunConfig, registry) -> BatchPlan:
    """The plan of one generation's batch of ``cfg`` within its memory and time budgets, from numbers alone:
    nothing is built but the robot description and the controller (for its parameter count); no engine
    is imported. BudgetError (a ConfigError: one line, exit 2) names the estimate and the option to change.
    A run on several variants (engines, physics draws) checks each, with an equal share of the memory
    budget (they run side by side); the plan with the largest memory is returned.
    """
    from gaitlab.engine.evaluate import control_times
    from gaitlab.engine.multi import is_multi, run_variants
    from gaitlab.engine.robots import build_robot as build

    if is_multi(cfg):
        variants = run_variants(cfg)
        plans = [check_budget(variant_config(cfg, v, len(variants)), registry) for v in variants]
        return max(plans, key=lambda p: p.memory)

    backend_cls = registry.get("backend", cfg.backend)
    robot = build(cfg.robot, registry)
    controller_cls = registry.get("controller", cfg.controller)
    with plugin_code(controller_cls, "controller"):
        n_params = controller_cls(robot, cfg.controller_config).space.size
    optimizer_cls = registry.get("optimizer", cfg.optimizer)
    with plugin_code(optimizer_cls, "optimizer"):
        batch = optimizer_cls.batch_size(cfg.optimizer_config, n_params)
        longest = optimizer_cls.longest_episode(cfg.optimizer_config, cfg.duration)
    if batch is not None and (not isinstance(batch, int) or isinstance(batch, bool) or batch < 1):
        raise bad_value(optimizer_cls, f"{short_repr(batch)} from batch_size, expected a positive int", "optimizer")
    if not (isinstance(longest, (int, float)) and np.isfinite(longest) and longest > 0):
        raise bad_value(optimizer_cls, f"{short_repr(longest)} from longest_episode, expected a positive number",
                        "optimizer")
    duration = max(float(longest), cfg.duration)
    steps = control_times(duration, cfg.control_dt).size
    executor = make_executor(registry, cfg.executor, cfg.workers, cfg.executor_config, backend_cls)
    try:
        remote = executor.remote
        lanes = executor.n_workers if remote else 1
        be_cfg = (executor.worker_backend_config if remote else executor.backend_config)(backend_cls,
                                                                                        run_backend_config(cfg, registry))
    finally:
        executor.close()
    with plugin_code(backend_cls, "backend"):  # capabilities.timestep: its Config has a timestep option
        timestep = (build_config(backend_cls.Config, be_cfg, f"backend {cfg.backend!r}").timestep
                    if backend_cls.capabilities.timestep else None)
        substeps = max(1, round(cfg.control_dt / timestep)) if timestep else 1
        cost = backend_cls.rollout_cost(be_cfg, robot, steps, substeps)
    return plan_batch(batch or 1, n_params, steps, robot.n_joints, robot.n_legs, cost, max_memory=cfg.max_memory,
                      max_seconds=cfg.max_batch_time, lanes=lanes, duration=duration, timestep=timestep)


def variant_config(cfg: RunConfig, variant, n_variants: int = 1) -> RunConfig:
    """The one-engine RunConfig of one variant of a multi-variant run: its backend at its fidelity profile,
    the drawn backend options on top of the run's, the drawn defects after the run's, and a 1 /
    ``n_variants`` share of the memory budget."""
    return dataclasses.replace(cfg, backend=variant.backend, fidelity=variant.fidelity, backend_config={**cfg.backend_config, **variant.backend_config},
                               defects=tuple(cfg.defects) + tuple(variant.defects), randomize={}, draws=1,
                               max_memory=cfg.max_memory / max(1, n_variants))


def build_components(cfg: RunConfig, registry) -> Components:
    """The live pieces of a run: its executor and the episode built by :func:`gaitlab.engine.episode.build_episode`.

    A run on several engines or physics draws gets one episode, backend and executor per variant
    (:func:`gaitlab.engine.multi.run_variants`), combined by a :class:`~gaitlab.engine.multi.MultiEvaluator`;
    the Components then hold the first variant's backend, model and controller, and the defects of the
    scenario (without any physics draw), which is what the run's gaits are recorded for."""
    import dataclasses as _dc

    from gaitlab.engine.multi import is_multi

    if is_multi(cfg):
        return _build_multi(cfg, registry)

    if cfg.scenario is not None:  # a scenario written for other legs: say so before building anything
        from gaitlab.engine.scenarios import check_scenario

        check_scenario(cfg.scenario, build_robot(cfg.robot, registry), registry)
    backend_cls = registry.get("backend", cfg.backend)
    be_cfg = run_backend_config(cfg, registry)
    executor = make_executor(registry, cfg.executor, cfg.workers, cfg.executor_config, backend_cls)
    spec = episode_spec(cfg, registry, executor.backend_config(backend_cls, be_cfg))
    try:
        if executor.remote:  # workers rebuild the same episode from its (picklable, engine-free) spec
            executor.bind(_dc.replace(spec, backend_config=executor.worker_backend_config(backend_cls, be_cfg)))
        ep = build_episode(spec, registry, executor=executor)
        if executor.remote:
            try:
                executor.start()  # e.g. reach the Dask scheduler now, before a run folder is made
            except BaseException:
                ep.close()
                raise
    except BaseException:
        executor.close()
        raise
    return Components(ep.robot, ep.backend, ep.model, ep.controller, ep.fitness, ep.evaluator, ep.defects, executor)


def _build_multi(cfg: RunConfig, registry) -> Components:
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.multi import MultiEvaluator, run_variants

    optimizer_cls = registry.get("optimizer", cfg.optimizer)
    if isinstance(optimizer_cls, type) and issubclass(optimizer_cls, EpisodicLearner):
        raise ConfigError(f"optimizer {cfg.optimizer!r} learns on one engine's step interface: it cannot score on "
                          "several backends or randomised physics")
    variants = run_variants(cfg)
    parts: list[Components] = []
    try:
        for v in variants:
            parts.append(build_components(variant_config(cfg, v, len(variants)), registry))
        defects = build_defects(cfg.defect_specs(), build_robot(cfg.robot, registry), registry)
        evaluator = MultiEvaluator(variants, [p.evaluator for p in parts], cfg.aggregate)
    except BaseException:
        for p in parts:
            p.close()
        raise
    first = parts[0]
    return Components(defects.robot, first.backend, first.model, first.controller, first.fitness, evaluator, defects,
                      first.executor, others=parts[1:])


def make_optimizer(cfg: RunConfig, registry, controller):
    """The run's optimizer, seeded from the master seed, starting from the controller's tripod preset."""
    from gaitlab.engine.damage import check_not_trained_on

    cls = registry.get("optimizer", cfg.optimizer)
    with plugin_code(cls, "optimizer"):
        training = cls.training_damages(cfg.optimizer_config)
    check_not_trained_on(cfg.defect_specs(), training, f"optimizer {cfg.optimizer!r}")
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
    with plugin_code(controller):
        presets = controller.presets()
    initial = presets.get("tripod")
    with plugin_code(cls, "optimizer"):
        if isinstance(cls, type) and issubclass(cls, EpisodicLearner):
            return cls(controller.space, cfg.optimizer_config, rng=rng, controller=controller)
        return cls(controller.space, cfg.optimizer_config, rng=rng, initial=initial)
