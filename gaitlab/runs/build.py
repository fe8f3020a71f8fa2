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
class RunPlan:
    """What a run builds once and every later step reuses: the intact robot description (from its
    registered factory), the variants it scores each gait on (:func:`gaitlab.engine.multi.run_variants`:
    one for a plain run) and one executor per variant. Engine-free: nothing here imports a physics
    engine, so the budget check runs on it before any simulator exists.

    Attributes:
        robot: the intact robot (a :class:`~gaitlab.api.robot.LeggedRobot`); defects damage copies of it.
        variants: the V variants, in order.
        executors: V executors, one per variant (closed by :meth:`close` until
            :func:`build_components` hands them to the Components, which then close them).
    """

    robot: Any
    variants: list
    executors: list

    def close(self) -> None:
        for executor in self.executors:
            executor.close()


def plan_run(cfg: RunConfig, registry) -> RunPlan:
    """Build ``cfg``'s robot description, its variants and their executors, once for the whole run."""
    from gaitlab.engine.multi import Variant, is_multi, run_variants

    robot = build_robot(cfg.robot, registry)
    variants = run_variants(cfg) if is_multi(cfg) else [Variant(key=cfg.backend, backend=cfg.backend)]
    executors: list = []
    try:
        for v in variants:
            executors.append(make_executor(registry, cfg.executor, cfg.workers, cfg.executor_config,
                                           registry.get("backend", v.backend)))
    except BaseException:
        for executor in executors:
            executor.close()
        raise
    return RunPlan(robot, variants, executors)


@dataclass
class Components:
    """The live pieces of a run; ``robot`` is the damaged robot as built, ``intact`` the robot before damage."""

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
    #: The intact robot description the episode was built from (shared by every variant).
    intact: Any = None
    #: An episodic learner's environment on the step interface, made on its first generation and reused.
    env: Any = None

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


def check_budget(cfg: RunConfig, registry, plan: RunPlan | None = None) -> BatchPlan:
    """The plan of one generation's batch of ``cfg`` within its memory and time budgets, from numbers alone:
    nothing is built but the robot description and the controller (for its parameter count); no engine
    is imported. BudgetError (a ConfigError: one line, exit 2) names the estimate and the option to change.
    A run on several variants (engines, physics draws) checks each, with an equal share of the memory
    budget (they run side by side); the plan with the largest memory is returned.

    ``plan``: the run's :class:`RunPlan` (robot, variants, executors), reused; default: one made (and
    closed) here.
    """
    if plan is None:
        plan = plan_run(cfg, registry)
        try:
            return check_budget(cfg, registry, plan)
        finally:
            plan.close()
    n = len(plan.variants)
    if n == 1:
        return _check_one(cfg, registry, plan.robot, plan.executors[0])
    plans = [_check_one(variant_config(cfg, v, n), registry, plan.robot, ex)
             for v, ex in zip(plan.variants, plan.executors)]
    return max(plans, key=lambda p: p.memory)


def _check_one(cfg: RunConfig, registry, robot, executor) -> BatchPlan:
    """:func:`check_budget` of one variant, on the run's ``robot`` and this variant's ``executor``."""
    from gaitlab.engine.evaluate import control_times

    backend_cls = registry.get("backend", cfg.backend)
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
    remote = executor.remote
    lanes = executor.n_workers if remote else 1
    be_cfg = (executor.worker_backend_config if remote else executor.backend_config)(backend_cls,
                                                                                    run_backend_config(cfg, registry))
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


def build_components(cfg: RunConfig, registry, plan: RunPlan | None = None) -> Components:
    """The live pieces of a run: its executor and the episode built by :func:`gaitlab.engine.episode.build_episode`.

    A run on several engines or physics draws gets one episode, backend and executor per variant
    (:func:`gaitlab.engine.multi.run_variants`), combined by a :class:`~gaitlab.engine.multi.MultiEvaluator`;
    the Components then hold the first variant's backend, model and controller, and the defects of the
    scenario (without any physics draw), which is what the run's gaits are recorded for.

    ``plan``: the run's :class:`RunPlan`, whose robot, variants and executors are used (the Components own
    the executors from then on, also when this raises); default: one made here."""
    from gaitlab.engine.multi import is_multi

    plan = plan_run(cfg, registry) if plan is None else plan
    try:  # executors are closed on a failure (closing one twice is harmless)
        if cfg.scenario is not None:  # a scenario written for other legs: say so before building anything
            from gaitlab.engine.scenarios import check_scenario

            check_scenario(cfg.scenario, plan.robot, registry)
        if is_multi(cfg):
            return _build_multi(cfg, registry, plan)
        return _build_one(cfg, registry, plan.robot, plan.executors[0])
    except BaseException:
        plan.close()
        raise


def _build_one(cfg: RunConfig, registry, intact, executor) -> Components:
    """The Components of a one-variant ``cfg`` on ``intact`` with ``executor`` (the caller closes it if this
    raises)."""
    backend_cls = registry.get("backend", cfg.backend)
    be_cfg = run_backend_config(cfg, registry)
    spec = episode_spec(cfg, registry, executor.backend_config(backend_cls, be_cfg))
    if executor.remote:  # workers rebuild the same episode from its (picklable, engine-free) spec
        executor.bind(dataclasses.replace(spec, backend_config=executor.worker_backend_config(backend_cls, be_cfg)))
    ep = build_episode(spec, registry, executor=executor, intact=intact)
    if executor.remote:
        try:
            executor.start()  # e.g. reach the Dask scheduler now, before a run folder is made
        except BaseException:
            ep.close()
            raise
    return Components(ep.robot, ep.backend, ep.model, ep.controller, ep.fitness, ep.evaluator, ep.defects, executor,
                      intact=intact)


def _build_multi(cfg: RunConfig, registry, plan: RunPlan) -> Components:
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.multi import MultiEvaluator

    optimizer_cls = registry.get("optimizer", cfg.optimizer)
    if isinstance(optimizer_cls, type) and issubclass(optimizer_cls, EpisodicLearner):
        raise ConfigError(f"optimizer {cfg.optimizer!r} learns on one engine's step interface: it cannot score on "
                          "several backends or randomised physics")
    n = len(plan.variants)
    parts: list[Components] = []
    try:
        for v, executor in zip(plan.variants, plan.executors):
            parts.append(_build_one(variant_config(cfg, v, n), registry, plan.robot, executor))
        defects = build_defects(cfg.defect_specs(), plan.robot, registry)
        evaluator = MultiEvaluator(plan.variants, [p.evaluator for p in parts], cfg.aggregate)
    except BaseException:
        for p in parts:
            p.close()
        raise
    first = parts[0]
    return Components(defects.robot, first.backend, first.model, first.controller, first.fitness, evaluator, defects,
                      first.executor, others=parts[1:], intact=plan.robot)


def make_optimizer(cfg: RunConfig, registry, controller):
    """The run's optimizer, seeded from the master seed, starting from the controller's ``start_preset``
    (the tripod of the built-in controllers) where it has one. A run on a damage the optimizer's prior was
    trained on is refused; the optimizer is then told the run's damage (:meth:`Optimizer.leave_out`)."""
    from gaitlab.engine.damage import check_not_trained_on, parse_defect

    cls = registry.get("optimizer", cfg.optimizer)
    with plugin_code(cls, "optimizer"):
        training = cls.training_damages(cfg.optimizer_config)
    check_not_trained_on(cfg.defect_specs(), training, f"optimizer {cfg.optimizer!r}")
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
    with plugin_code(controller):
        presets = controller.presets()
    initial = presets.get(controller.start_preset)
    damage = tuple(parse_defect(s) if isinstance(s, str) else dict(s) for s in cfg.defect_specs())
    with plugin_code(cls, "optimizer"):
        if isinstance(cls, type) and issubclass(cls, EpisodicLearner):
            optimizer = cls(controller.space, cfg.optimizer_config, rng=rng, controller=controller)
        else:
            optimizer = cls(controller.space, cfg.optimizer_config, rng=rng, initial=initial)
        optimizer.leave_out(damage)
    return optimizer
