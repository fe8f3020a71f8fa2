"""The closed-loop seam (gaitlab/core/closedloop.py) and the reflex controller on both engines: the step path
plays the physics of rollout, defects apply or are refused, scores are deterministic whatever the workers,
and a short GA run improves."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.api.defects import Defect
from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import ClosedLoopController
from gaitlab.controllers.reflex import ReflexController, neighbour_matrices
from gaitlab.controllers.sincos import SinCosController
from gaitlab.engine.damage import DefectSet, build_defects
from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.engine.evaluate import Evaluator
from gaitlab.engine.executors import ProcessExecutor
from gaitlab.engine.registry import get_registry
from gaitlab.fitnesses.distance import DistanceFitness
from gaitlab.robots.spec import hexapod, octopod, quadruped

FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "foot_pos", "foot_vel")


class Replay(ClosedLoopController):
    """Plays an open-loop controller's targets through the closed-loop path (ignores the observation)."""

    name = "replay"

    def __init__(self, inner):
        super().__init__(inner.robot)
        self.inner = inner
        self.space = inner.space

    def reset(self, params, t):
        return self.inner.trajectory(params, t)

    def act(self, obs, k, state):
        assert obs["joint_pos"].shape == (state.shape[0], self.robot.n_joints)
        assert obs["foot_contact"].shape == (state.shape[0], self.robot.n_legs) and obs["foot_contact"].dtype == bool
        return state[:, k], state


DEFECT_CASES = {
    "intact": (),
    "latency+noise+lock": ({"name": "latency", "delay": 0.03}, {"name": "noise", "std": 0.05, "seed": 3},
                           {"name": "lock-joint", "leg": 2, "joint": "femur"}),
    "removed+fault": ({"name": "remove-leg", "leg": 4},
                      {"name": "fault-at", "at": 0.4, "defect": "weak-motor", "leg": 0, "joint": "femur",
                       "factor": 0.2}),
}


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("case", list(DEFECT_CASES))
def test_the_step_path_plays_the_physics_of_rollout(engine, case):
    """An open-loop gait replayed closed loop gives the open-loop Rollout bit for bit (base, joints, feet),
    defects included (run-time edits, a removed leg, a mid-episode fault)."""
    registry = get_registry()
    robot = hexapod()
    defects = build_defects(list(DEFECT_CASES[case]), robot, registry)
    with registry.get("backend", engine)() as be:
        model = be.build(defects.robot)
        inner = SinCosController(defects.robot)
        params = np.stack([inner.preset("tripod"), inner.preset("ripple")])
        open_loop = Evaluator(be, model, inner, DistanceFitness(), duration=0.8, defects=defects)(params)
        closed = Evaluator(be, model, Replay(inner), DistanceFitness(), duration=0.8, defects=defects)(params)
    assert closed.scores.tobytes() == open_loop.scores.tobytes()
    for f in FIELDS:
        assert np.array_equal(getattr(closed.rollout, f), getattr(open_loop.rollout, f)), f
    if engine == "pybullet":  # contacts and torques too (MuJoCo's rollout reads them under the next targets)
        assert np.array_equal(closed.rollout.foot_contact, open_loop.rollout.foot_contact)
        assert np.array_equal(closed.rollout.joint_torque, open_loop.rollout.joint_torque)
    else:
        assert np.mean(closed.rollout.foot_contact == open_loop.rollout.foot_contact) > 0.95


def test_defects_that_cannot_apply_closed_loop_are_refused():
    robot = hexapod()
    registry = get_registry()

    class Acausal(Defect):
        name = "acausal"

        def modify_targets(self, targets, t, robot):
            return targets[:, ::-1].copy()

    with registry.get("backend", "mujoco")() as be:
        model = be.build(robot)
        ctrl = ReflexController(robot)
        with pytest.raises(ConfigError, match="causal"):
            Evaluator(be, model, ctrl, DistanceFitness(), duration=0.5, defects=DefectSet([Acausal()], robot))
        push = build_defects([{"name": "push", "at": 0.1}], robot, registry)
        with pytest.raises(ConfigError, match="push"):
            Evaluator(be, model, ctrl, DistanceFitness(), duration=0.5, defects=push)
    with pytest.raises(ConfigError, match="closed loop"):
        ctrl.trajectory(ctrl.preset("tripod"), np.arange(3) * 0.01)


def test_layout_bounds_and_neighbours():
    robot = hexapod()
    ctrl = ReflexController(robot)
    assert ctrl.space.size == 11 and ReflexController(robot, {"rhythm": "cpg"}).space.size == 14
    ipsi, contra, rear = neighbour_matrices(robot)
    # hexapod: 0 FR, 1 MR, 2 RR, 3 RL, 4 ML, 5 FL; MR's side neighbours FR and RR, its opposite ML
    assert set(np.flatnonzero(ipsi[1])) == {0, 2} and set(np.flatnonzero(contra[1])) == {4}
    assert set(np.flatnonzero(rear[0])) == {1} and not rear[2].any()
    for r in (quadruped(), octopod()):
        i, c, _ = neighbour_matrices(r)
        assert np.array_equal(i, i.T) and np.array_equal(c, c.T) and c.sum(1).max() == 1
    params = ctrl.space.sample(np.random.default_rng(0), 3)
    assert np.all(params >= ctrl.space.low) and np.all(params <= ctrl.space.high)
    t = 0.01 * np.arange(10)
    state = ctrl.reset(params, t)
    obs = {"joint_pos": np.zeros((3, 18)), "foot_contact": np.ones((3, 6), dtype=bool)}
    targets, state = ctrl.act(obs, 0, state)
    assert targets.shape == (3, 18) and np.all(np.isfinite(targets))
    # a leg in stance behind its lift-off point lifts off (its femur target rises by femur_lift)
    obs["joint_pos"][:, 0] = -0.95
    targets, state = ctrl.act(obs, 1, state)
    p = ctrl.unpack(params)
    np.testing.assert_allclose(targets[:, 1], (p["femur_stance"] - p["femur_lift"])[:, 0])


@pytest.mark.parametrize("engine", ["mujoco", pytest.param("pybullet", marks=pytest.mark.slow)])
def test_reflex_walks_forward_and_is_deterministic(engine):
    spec = EpisodeSpec(controller="reflex", backend=engine, duration=2.0, defects=({"name": "remove-leg", "leg": 1},))
    ep = build_episode(spec)
    try:
        params = np.stack([ep.controller.preset("tripod"), ep.controller.space.sample(np.random.default_rng(1), 1)[0]])
        a = ep.evaluator(params)
        b = ep.evaluator(params[::-1].copy())
    finally:
        ep.close()
    assert a.scores.tobytes() == b.scores[::-1].tobytes()
    assert a.scores[0] > 0.06  # [m] in 2 s with a leg gone, starting from standing (measured: MuJoCo 0.12)
    assert np.all(a.rollout.joint_torque[:, :, 3:6] == 0) and not a.rollout.foot_contact[:, :, 1].any()


@pytest.mark.slow
def test_processes_executor_gives_the_same_scores_with_1_and_2_workers():
    spec = EpisodeSpec(controller="reflex", backend="pybullet", duration=0.6)
    params = ReflexController(hexapod()).space.sample(np.random.default_rng(2), 3)
    ep = build_episode(spec)
    try:
        ref = ep.evaluator(params).scores
    finally:
        ep.close()
    for workers in (1, 2):
        with ProcessExecutor(workers=workers).bind(spec) as ex:
            assert ex.evaluate(params).scores.tobytes() == ref.tobytes(), workers


@pytest.mark.slow
def test_a_short_ga_run_improves(tmp_path):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    cfg = RunConfig(controller="reflex", generations=5, duration=1.5, seed=0, early_stop=True,
                    optimizer_config={"init": "random", "pop_size": 4}, workers=1)
    start_run(cfg, out=tmp_path / "run")
    m = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert m[-1]["best_so_far"] > m[0]["best_score"] + 0.05
