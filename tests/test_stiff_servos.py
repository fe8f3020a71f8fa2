"""Stiff servos on light segments: MuJoCo integrates a robot whose stiffest servo mode is too fast for the step
in sub-steps, so a shortened leg no longer makes the simulation diverge, and a robot that does not need them
(the intact hexapod at every shipped step) is played exactly as before."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gaitlab.backends.mujoco import MujocoBackend
from gaitlab.backends.substeps import MAX_DIVIDE, servo_frequency, step_divisions
from gaitlab.engine import registry as plugins
from gaitlab.engine.damage import build_defects
from gaitlab.robots import hexapod

SHORT = {"name": "shorten-leg", "leg": "FR", "fraction": 0.3, "segments": "tibia+femur"}
FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_contact", "unstable")

PENDULUM = """
<mujoco><option timestep="0.002"/>
  <worldbody><body name="arm"><joint name="hinge" type="hinge" axis="0 1 0" armature="{armature}"/>
    <inertial pos="0 0 0" mass="1" diaginertia="0.01 {inertia} 0.01"/></body></worldbody>
  <actuator><general joint="hinge" gainprm="{kp}" biasprm="0 -{kp} -0.1" biastype="affine"/></actuator>
</mujoco>"""


def test_servo_frequency_of_one_hinge_is_sqrt_kp_over_its_inertia_and_armature():
    m = mujoco.MjModel.from_xml_string(PENDULUM.format(kp=8.0, inertia=2e-4, armature=3e-4))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    omega, joint = servo_frequency(m, d)
    assert joint == "hinge"
    assert omega == pytest.approx(np.sqrt(8.0 / 5e-4), rel=1e-9)


def test_step_divisions():
    assert step_divisions(206.0, 0.005, 1.1) == 1  # the intact hexapod at the draft step
    assert step_divisions(1029.0, 0.002, 1.1) == 2
    assert step_divisions(1029.0, 0.002, 0.0) == 1  # off
    assert step_divisions(1e6, 0.002, 1.1) == MAX_DIVIDE


def _short_robot():
    return build_defects([SHORT], hexapod(), plugins.get_registry()).robot


@pytest.mark.parametrize("timestep", [0.001, 0.002, 0.005])
def test_the_intact_hexapod_is_integrated_at_the_step_asked_for(timestep):
    backend = MujocoBackend({"timestep": timestep})
    model = backend.build(hexapod())
    assert model.divide == 1 and model.model.opt.timestep == timestep
    assert 0.4 < model.servo_omega * 0.002 < 0.45  # 206 rad/s
    assert backend.model_approximations(model) == ()


def _tripod_and_mutants(controller, n: int = 3) -> np.ndarray:
    tripod = controller.preset("tripod")
    rng = np.random.default_rng(3)
    span = controller.space.high - controller.space.low
    return np.vstack([tripod, controller.space.clip(tripod + rng.normal(0, 0.1, (n - 1, tripod.size)) * span)])


def test_a_shortened_leg_at_2_ms_plays_exactly_as_a_1_ms_backend():
    robot = _short_robot()
    coarse, fine = MujocoBackend({"timestep": 0.002}), MujocoBackend({"timestep": 0.001})
    off = MujocoBackend({"timestep": 0.002, "servo_step_limit": 0})
    a, b, c = coarse.build(robot), fine.build(robot), off.build(robot)
    assert (a.divide, b.divide, c.divide) == (2, 1, 1)
    assert a.model.opt.timestep == 0.001
    assert "2 sub-steps" in coarse.model_approximations(a)[0] and "FR.tibia" in coarse.model_approximations(a)[0]
    controller = plugins.get_registry().get("controller", "sincos")(robot)
    targets = controller.trajectory(_tripod_and_mutants(controller), 0.01 * np.arange(1, 101))
    ra, rb, rc = coarse.rollout(a, targets, 0.01), fine.rollout(b, targets, 0.01), off.rollout(c, targets, 0.01)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f), err_msg=f)
    assert not np.array_equal(ra.base_pos, rc.base_pos)  # the limit is what changed the physics
    coarse.close(), fine.close(), off.close()


def test_the_session_and_a_fault_take_the_sub_steps_too():
    """A closed-loop session steps the sub-steps, and a mid-episode fault on a divided robot keeps them: both
    give the 1 ms backend's episode."""
    registry = plugins.get_registry()
    d = build_defects([SHORT, {"name": "fault-at", "at": 0.5, "defect": "weak-motor", "leg": "MR", "factor": 0.5}],
                      hexapod(), registry)
    coarse, fine = MujocoBackend({"timestep": 0.002}), MujocoBackend({"timestep": 0.001})
    controller = registry.get("controller", "sincos")(d.robot)
    targets = controller.trajectory(controller.preset("tripod")[None], 0.01 * np.arange(1, 101))
    model = coarse.build(d.robot)
    ro = coarse.rollout(model, targets, 0.01, fault=d.fault())
    ref = fine.rollout(fine.build(d.robot), targets, 0.01, fault=d.fault())
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ro, f), getattr(ref, f), err_msg=f)
    session = coarse.session(model)
    for k in range(100):
        if k == 50:
            session.apply_fault(d.fault().robot)
        obs = session.step(targets[0, k], coarse.substeps(0.01))
    np.testing.assert_array_equal(obs["base_pos"], ro.base_pos[0, -1])
    assert obs["time"] == pytest.approx(1.0)
    coarse.close(), fine.close()


def test_the_map_elites_that_diverged_on_a_shortened_leg_stay_stable():
    """The default map's elites on a leg cut to 30 % at 2 ms: without the sub-steps some diverge (scored as a
    flip), with them none does."""
    from gaitlab.optimizers.maps import load_map
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig

    bmap = load_map(None)
    params = bmap.solutions[np.argsort(-bmap.objectives, kind="stable")[:40]]
    failures = {}
    for limit in (0.0, 1.1):
        cfg = RunConfig(backend="mujoco", backend_config={"timestep": 0.002, "servo_step_limit": limit},
                        controller=bmap.controller, controller_config=dict(bmap.controller_config),
                        fitness=bmap.fitness, fitness_config=dict(bmap.fitness_config), robot=bmap.robot,
                        duration=bmap.duration, control_dt=bmap.control_dt, defects=(SHORT,), executor="serial")
        comps = build_components(cfg, plugins.get_registry())
        try:
            failures[limit] = comps.evaluator(params, with_rollout=False).failures.count("unstable")
        finally:
            comps.close()
    assert failures[0.0] >= 3, failures
    assert failures[1.1] == 0, failures


def test_a_coarse_step_is_divided_until_the_servos_are_stable():
    backend = MujocoBackend({"timestep": 0.05})  # omega h = 10.3 for the intact hexapod
    model = backend.build(hexapod())
    assert model.divide == 10 and model.model.opt.timestep == pytest.approx(0.005)
    assert model.servo_omega * model.model.opt.timestep <= backend.config.servo_step_limit


# ------------------------------------------------------------------------------------------------ PyBullet
def test_the_explicit_servo_step_grows_past_the_jury_bound():
    """One hinge, inertia 1: the explicit step is stable iff (omega h)^2 + 2 c h < 4 (and c h < 2)."""
    from gaitlab.backends.substeps import servo_step_radius

    one = np.ones((1, 1))
    h = 0.01
    for omega, c in ((150.0, 0.0), (100.0, 100.0), (199.0, 0.0), (50.0, 180.0), (100.0, 160.0), (10.0, 210.0),
                     (190.0, 20.0)):
        bound = (omega * h) ** 2 + 2 * c * h
        radius = servo_step_radius(one, np.array([omega ** 2]), np.array([c]), h)
        assert (radius <= 1 + 1e-12) == (bound < 4), (omega, c, radius)
    assert servo_step_radius(one, np.array([201.0 ** 2]), np.array([0.0]), h) > 1


def test_pybullet_divides_a_shortened_leg_and_plays_it_as_a_backend_at_the_smaller_step():
    from gaitlab.backends.pybullet import PybulletBackend

    for h in (0.001, 0.002, 0.005):
        with PybulletBackend({"timestep": h}) as intact:
            assert intact.build(hexapod()).divide == 1
    robot = _short_robot()
    coarse = PybulletBackend({"timestep": 0.002})
    model = coarse.build(robot)
    k = model.divide
    assert k > 1 and "sub-steps" in coarse.model_approximations(model)[-1]
    fine = PybulletBackend({"timestep": 0.002 / k})
    off = PybulletBackend({"timestep": 0.002, "stable_servos": False})
    controller = plugins.get_registry().get("controller", "sincos")(robot)
    targets = controller.trajectory(controller.preset("tripod")[None], 0.01 * np.arange(1, 301))
    ra = coarse.rollout(model, targets, 0.01)
    fm = fine.build(robot)
    assert fm.divide == 1
    rb = fine.rollout(fm, targets, 0.01)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f), err_msg=f)
    rc = off.rollout(off.build(robot), targets, 0.01)
    # the tripod on a leg cut to 30 %: its chattering shortened leg throws the robot over at the step asked for
    assert rc.up_z.min() < 0 < ra.up_z.min(), (rc.up_z.min(), ra.up_z.min())
    session = coarse.session(coarse.build(robot))
    for t in range(300):
        obs = session.step(targets[0, t], coarse.substeps(0.01))
    np.testing.assert_array_equal(obs["base_pos"], ra.base_pos[0, -1])
    coarse.close(), fine.close(), off.close()


def test_a_fault_that_needs_more_sub_steps_plays_the_whole_episode_with_them(absurd_gains):
    """A mid-episode fault whose robot is stiffer than the one before it (test-only ``absurd-gains`` at kp 120:
    omega h 1.6 at 2 ms, so 2 sub-steps): ``rollout`` plays both phases at the finer step, as a 1 ms backend
    does."""
    registry = plugins.get_registry()
    d = build_defects([{"name": "fault-at", "at": 0.3, "defect": "absurd-gains", "kp": 120.0}], hexapod(), registry)
    coarse, fine = MujocoBackend({"timestep": 0.002}), MujocoBackend({"timestep": 0.001})
    model = coarse.build(d.robot)
    assert model.divide == 1 and coarse._fault_model(model, d.fault().robot).divide == 2
    controller = registry.get("controller", "sincos")(d.robot)
    targets = controller.trajectory(_tripod_and_mutants(controller, 2), 0.01 * np.arange(1, 61))
    ro = coarse.rollout(model, targets, 0.01, fault=d.fault())
    ref = fine.rollout(fine.build(d.robot), targets, 0.01, fault=d.fault())
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ro, f), getattr(ref, f), err_msg=f)
    coarse.close(), fine.close()
