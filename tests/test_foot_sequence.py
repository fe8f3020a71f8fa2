"""The foot-sequence controller: analytic leg IK against the robots' and both engines' forward kinematics,
its parameter layout, its presets walking, and a short GA run that improves."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.controllers import legik
from gaitlab.controllers.foot_sequence import FootSequenceController, catmull_rom_periodic
from gaitlab.engine.damage import build_defects
from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.robots.spec import hexapod, octopod, quadruped, quat_to_matrix


def reachable_points(robot, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(n, L, 3) body-frame foot points the legs can reach (FK of random angles well inside the limits)
    and those (n, L, 3) angles."""
    rng = np.random.default_rng(seed)
    geom = legik.LegGeometry.of(robot)
    q = rng.uniform([-0.8, -1.0, -1.0], [0.8, 1.0, 1.0], size=(4 * n, robot.n_legs, 3))
    # keep the feet outside the coxa axis (a foot behind the hip's vertical has a second coxa solution)
    r = geom.coxa + geom.femur * np.cos(q[..., 1]) - geom.tibia * np.sin(q[..., 1] - q[..., 2])
    good = r > 0.02  # (4 n, L)
    q = np.stack([q[good[:, i], i][:n] for i in range(robot.n_legs)], axis=1)
    return legik.forward(geom, q), q


def shortened() -> object:
    """The hexapod with leg RR's femur and tibia cut to 60 % by the ``shorten-leg`` defect."""
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    return build_defects([{"name": "shorten-leg", "leg": 2, "fraction": 0.6, "segments": "tibia+femur"}], hexapod(), registry).robot


ROBOTS = {"hexapod": hexapod(), "quadruped": quadruped(), "octopod": octopod(), "shortened": shortened()}


@pytest.mark.parametrize("robot", list(ROBOTS.values()), ids=list(ROBOTS))
def test_ik_inverts_the_robots_forward_kinematics(robot):
    geom = legik.LegGeometry.of(robot)
    p, q = reachable_points(robot, 50)
    q_ik, clipped = legik.inverse(geom, p)
    assert not clipped.any()
    np.testing.assert_allclose(q_ik, q, atol=1e-9)  # the branch of the zero pose (|tibia| < pi / 2)
    for k in range(3):  # the robot description's own forward kinematics agrees
        np.testing.assert_allclose(robot.foot_positions(q_ik[k].reshape(-1)), p[k], atol=1e-12)


def test_unreachable_targets_are_moved_onto_the_workspace():
    robot = hexapod()
    geom = legik.LegGeometry.of(robot)
    far = geom.mount + np.array([0.0, 0.0, -1.0])  # a metre below every hip
    q, clipped = legik.inverse(geom, far)
    assert clipped.all() and np.all(np.isfinite(q))
    reach = np.linalg.norm(legik.forward(geom, q) - geom.mount, axis=1)
    stretched = np.hypot(geom.coxa + 0.0, 0.0)  # the foot straight below the femur joint at full stretch
    assert np.all(reach < geom.coxa + geom.femur + geom.tibia) and np.all(reach > stretched)
    np.testing.assert_allclose(np.hypot(np.linalg.norm(legik.forward(geom, q)[:, :2] - geom.mount[:, :2], axis=1)
                                        - geom.coxa, legik.forward(geom, q)[:, 2]),
                               geom.femur + geom.tibia - legik.REACH_MARGIN, atol=1e-9)


def _body_frame(obs) -> np.ndarray:
    """(L, 3) feet of a session observation in the body frame [m]."""
    rot = quat_to_matrix(obs["base_quat"])
    return (obs["foot_pos"] - obs["base_pos"]) @ rot


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("name", list(ROBOTS))
def test_ik_matches_the_engines_forward_kinematics(engine, name):
    """Joints put at the IK angles in the real engine put the foot centres at the requested points (1 mm),
    a shortened leg's too (the IK uses the lengths of the robot as built)."""
    robot = ROBOTS[name]
    ctrl = FootSequenceController(robot)
    rng = np.random.default_rng(1)
    targets = ctrl.neutral + rng.uniform([-0.05, -0.03, -0.03], [0.05, 0.03, 0.06], size=(4, robot.n_legs, 3))
    q, clipped = legik.inverse(ctrl.geometry, targets)
    assert not clipped.any() and np.all(np.abs(q) < 1.0)
    from gaitlab.engine.registry import get_registry

    with get_registry().get("backend", engine)() as be:
        model = be.build(robot)
        session = be.session(model)
        for k in range(len(targets)):
            obs = _pose(be, model, session, q[k].reshape(-1))
            np.testing.assert_allclose(_body_frame(obs), targets[k], atol=1e-3)
            assert obs["foot_contact"].shape == (robot.n_legs,) and obs["foot_contact"].dtype == bool


def _pose(be, model, session, q: np.ndarray) -> dict:
    """Put the robot's joints at ``q`` (J,) [rad] in the engine (kinematics only) and observe it."""
    session.reset()
    if be.name == "mujoco":
        import mujoco

        session.data.qpos[session._qadr] = q
        mujoco.mj_forward(model.model, session.data)
    else:
        for j, angle in zip(model.joints, q):
            be._p.resetJointState(model.body, j, float(angle), 0.0, physicsClientId=be._client)
    return session.observe()


def test_layout_bounds_and_presets():
    robot = hexapod()
    ctrl = FootSequenceController(robot)
    assert ctrl.space.size == 3 * 4 * 6 + 1 == 73
    assert FootSequenceController(octopod(), {"points": 6}).space.size == 3 * 6 * 8 + 1
    assert set(ctrl.presets()) == {"tripod", "ripple"}
    assert set(FootSequenceController(robot, {"points": 12}).presets()) == {"tripod", "ripple", "wave"}
    for p in ctrl.presets().values():
        assert np.all(p >= ctrl.space.low) and np.all(p <= ctrl.space.high)
    params = ctrl.space.sample(np.random.default_rng(0), 3)
    t = 0.01 * np.arange(200)
    out = ctrl.trajectory(params, t)
    assert out.shape == (3, 200, 18)
    assert np.all(out >= robot.joint_limits[:, 0]) and np.all(out <= robot.joint_limits[:, 1])
    # the key points are passed at phases k / N, and the path closes on itself
    offsets, period = ctrl.unpack(params)
    feet = ctrl.foot_targets(params, period[0] * np.array([0.0, 0.25, 0.5, 0.75, 1.0]))
    np.testing.assert_allclose(feet[0, :4], np.moveaxis(ctrl.neutral[:, None] + offsets[0], 1, 0), atol=1e-12)
    np.testing.assert_allclose(feet[0, 4], feet[0, 0], atol=1e-12)
    with pytest.raises(ConfigError):
        FootSequenceController(robot, {"points": 2})
    # a removed leg: zero targets, the others unchanged
    damaged = robot.with_leg(1, present=False)
    out_d = FootSequenceController(damaged).trajectory(params, t)
    assert np.all(out_d[:, :, 3:6] == 0) and np.array_equal(out_d[:, :, :3], out[:, :, :3])


def test_spline_is_smooth_and_periodic():
    keys = np.random.default_rng(2).normal(size=(5, 3))
    s = np.linspace(0, 1, 2001)
    path = catmull_rom_periodic(keys, s)
    vel = np.diff(path, axis=0)
    assert np.max(np.linalg.norm(np.diff(vel, axis=0), axis=1)) < 20 * np.median(np.linalg.norm(vel, axis=1)) / 2000 * 50
    np.testing.assert_allclose(path[0], path[-1], atol=1e-12)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_tripod_preset_walks_forward(engine):
    ep = build_episode(EpisodeSpec(controller="foot-sequence", backend=engine, duration=3.0))
    try:
        score = ep.evaluator(ep.controller.preset("tripod")[None]).scores[0]
    finally:
        ep.close()
    assert score > 0.2  # [m] in 3 s (measured: ~0.35 on both engines)


@pytest.mark.slow
def test_a_short_ga_run_improves(tmp_path):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    cfg = RunConfig(controller="foot-sequence", generations=6, duration=2.0, seed=0, early_stop=True,
                    optimizer_config={"init": "random"}, workers=1)
    start_run(cfg, out=tmp_path / "run")
    m = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert m[-1]["best_so_far"] > m[0]["best_score"] + 0.05
