"""Every defect changes the simulated robot, and means the same on MuJoCo and PyBullet."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError, GaitlabError
from gaitlab.controllers.sincos import SinCosController
from gaitlab.defects.scenarios import FAMILIES, SCENARIOS, get_scenario
from gaitlab.engine.damage import build_defects, parse_defect
from gaitlab.engine.evaluate import Evaluator
from gaitlab.engine.registry import get_registry
from gaitlab.fitnesses.distance import DistanceFitness

ENGINES = ["mujoco", "pybullet"]


@pytest.fixture(scope="module")
def registry():
    return get_registry()


def damaged(robot, registry, *specs):
    return build_defects([parse_defect(s) if isinstance(s, str) else s for s in specs], robot, registry)


def play(backend, defects, params=None, duration=4.0):
    """Run the tripod preset (or ``params``) on the damaged robot; returns (scores, rollout)."""
    robot = defects.robot
    ctrl = SinCosController(robot)
    p = ctrl.preset("tripod")[None] if params is None else params
    ev = Evaluator(backend, backend.build(robot), ctrl, DistanceFitness(), duration=duration, defects=defects)
    res = ev(p)
    return res.scores, res.rollout


def engine_mass(backend, robot):
    model = backend.build(robot)
    if backend.name == "mujoco":
        return float(np.sum(model.model.body_mass))
    p, cid = backend._p, backend._client
    n = p.getNumJoints(model.body, physicsClientId=cid)
    return sum(p.getDynamicsInfo(model.body, j, physicsClientId=cid)[0] for j in range(-1, n))


def test_remove_leg_removes_its_mass_on_both_engines(robot, registry, mujoco_backend, pybullet_backend):
    d = damaged(robot, registry, "remove-leg:leg=ML")
    leg_mass = robot.legs[4].mass
    for be in (mujoco_backend, pybullet_backend):
        assert engine_mass(be, robot) - engine_mass(be, d.robot) == pytest.approx(leg_mass, abs=1e-9)
    _, ro = play(mujoco_backend, d, duration=1.0)
    assert not ro.foot_contact[0, :, 4].any()  # the missing foot never touches


def _feet(backend, robot, q):
    from test_same_robot import mujoco_feet, pybullet_feet

    return (mujoco_feet if backend.name == "mujoco" else pybullet_feet)(backend, robot, q)


def test_structural_defects_give_the_same_kinematics_on_both_engines(robot, registry, mujoco_backend,
                                                                     pybullet_backend):
    d = damaged(robot, registry, "remove-leg:leg=1", "shorten-leg:leg=0,fraction=0.4,segments=tibia+femur")
    r = d.robot
    q = np.random.default_rng(2).uniform(r.joint_limits[:, 0], r.joint_limits[:, 1]) * 0.5
    base = (0.0, 0.0, r.spawn_height())
    ref = r.foot_positions(q, base)
    present = r.present
    mj = _feet(mujoco_backend, r, q)
    pb = _feet(pybullet_backend, r, q)
    assert mj.shape == (5, 3) and pb.shape == (5, 3)
    np.testing.assert_allclose(mj, ref[present], atol=1e-6)
    np.testing.assert_allclose(pb, ref[present], atol=1e-3)
    # the shortened leg's foot is closer to its mount than an intact leg's
    intact = robot.foot_positions(q, base)
    assert np.linalg.norm(ref[0] - intact[0]) > 0.05
    assert r.total_mass < robot.total_mass


@pytest.mark.parametrize("engine", ENGINES)
def test_locked_joint_stays_within_a_hundredth_of_a_radian(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    d = damaged(robot, registry, "lock-joint:leg=0,joint=femur,angle=0.3")
    _, ro = play(be, d)
    q = ro.joint_pos[0, :, 1]  # FR.femur
    assert np.max(np.abs(q - 0.3)) < 0.01, np.max(np.abs(q - 0.3))
    _, ro_intact = play(be, damaged(robot, registry))
    assert np.ptp(ro_intact.joint_pos[0, :, 1]) > 0.3  # the intact femur swings


@pytest.mark.parametrize("engine", ENGINES)
def test_weak_motor_never_exceeds_its_new_limit(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    d = damaged(robot, registry, "weak-motor:leg=0,joint=all,factor=0.2")
    _, ro = play(be, d)
    tau = np.abs(ro.joint_torque[0, :, 0:3])
    assert tau.max() <= 0.2 * 1.5 + 1e-6
    assert tau.max() > 0.2 * 1.5 * 0.95  # it is saturated: the weakness binds
    assert np.abs(ro.joint_torque[0, :, 3:]).max() > 0.5  # other servos keep their strength


@pytest.mark.parametrize("engine", ENGINES)
def test_free_joint_exerts_no_torque_and_stops_tracking(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    d = damaged(robot, registry, "free-joint:leg=1,joint=femur")
    ctrl = SinCosController(d.robot)
    target = ctrl.trajectory(ctrl.preset("tripod"), 0.01 * np.arange(400))
    _, ro = play(be, d)
    assert np.all(ro.joint_torque[0, :, 4] == 0.0)
    tracking_error = np.abs(ro.joint_pos[0, :, 4] - target[:, 4]).mean()
    assert tracking_error > 0.1


@pytest.mark.parametrize("engine", ENGINES)
def test_slippery_floor_makes_feet_slide(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")

    def stance_slip(ro):
        v = np.linalg.norm(ro.foot_vel[0, :, :, :2], axis=-1)
        return v[ro.foot_contact[0]].mean()

    s_intact, ro_intact = play(be, damaged(robot, registry))
    s_slip, ro_slip = play(be, damaged(robot, registry, "friction:factor=0.1"))
    assert stance_slip(ro_slip) > 1.5 * stance_slip(ro_intact)


@pytest.mark.parametrize("engine", ENGINES)
def test_latency_delays_the_joints(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    _, ro0 = play(be, damaged(robot, registry))
    _, ro1 = play(be, damaged(robot, registry, "latency:delay=0.1"))
    a, b = ro0.joint_pos[0, 100:300, 0], ro1.joint_pos[0, 100:300, 0]
    lags = range(0, 20)
    err = [np.abs(ro1.joint_pos[0, 100 + k:300 + k, 0] - a).mean() for k in lags]
    assert int(np.argmin(err)) == pytest.approx(10, abs=1)  # 0.1 s = 10 control steps
    assert np.abs(a - b).mean() > 0.05


def test_noise_is_repeatable_by_seed_and_changes_targets(robot, registry):
    d1 = damaged(robot, registry, "noise:std=0.05,seed=1")
    d2 = damaged(robot, registry, "noise:std=0.05,seed=2")
    ctrl = SinCosController(robot)
    t = 0.01 * np.arange(100)
    x = ctrl.trajectory(ctrl.preset("tripod")[None], t)
    y1, y1b, y2 = d1.modify_targets(x, t), d1.modify_targets(x, t), d2.modify_targets(x, t)
    np.testing.assert_array_equal(y1, y1b)
    assert 0.03 < np.std(y1 - x) < 0.07 and np.abs(y1 - y2).mean() > 0.01


@pytest.mark.parametrize("engine", ENGINES)
def test_fault_at_switches_a_defect_on_mid_episode(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    d = damaged(robot, registry, "fault-at:at=2.0,defect=weak-motor,leg=0,factor=0.1",
                "fault-at:at=2.0,defect=lock-joint,leg=3,joint=coxa,angle=0.2")
    _, ro = play(be, d)
    t = ro.t
    before, after = t < 2.0, t > 2.1
    tau = np.abs(ro.joint_torque[0, :, 0:3])
    assert tau[before].max() > 0.5 and tau[after].max() <= 0.15 + 1e-6
    q = ro.joint_pos[0, :, 9]  # RL.coxa
    assert np.ptp(q[before]) > 0.3 and np.max(np.abs(q[t > 2.3] - 0.2)) < 0.01


def test_fault_at_lock_without_angle_holds_the_commanded_angle(robot, registry, mujoco_backend):
    d = damaged(robot, registry, "fault-at:at=1.5,defect=lock-joint,leg=0,joint=coxa,angle=null")
    ctrl = SinCosController(robot)
    t = 0.01 * np.arange(300)
    x = ctrl.trajectory(ctrl.preset("tripod")[None], t)
    y = d.modify_targets(x, t)
    k = 150
    np.testing.assert_array_equal(y[0, :k], x[0, :k])
    assert np.all(y[0, k:, 0] == x[0, k, 0]) and np.ptp(x[0, k:, 0]) > 0.3


@pytest.mark.parametrize("spec, words", [
    ("remove-leg:leg=7", ["remove-leg", "leg 7 does not exist"]),
    ("shorten-leg:leg=0,fraction=1.5", ["shorten-leg", "fraction"]),
    ("lock-joint:leg=0,joint=knee", ["lock-joint", "joint"]),
    ("lock-joint:leg=0,joint=tibia,angle=3", ["lock-joint", "angle"]),
    ("weak-motor:leg=XX", ["weak-motor", "no leg 'XX'"]),
    ("weak-motor:factor=fast", ["weak-motor", "factor"]),
    ("friction:factor=-1", ["friction", "factor"]),
    ("latency:delay=-0.1", ["latency", "delay"]),
    ("noise:sigma=0.1", ["noise", "unknown option 'sigma'"]),
    ("fault-at:at=1,defect=remove-leg,leg=0", ["fault-at", "structure"]),
    ("fault-at:at=-1,defect=weak-motor", ["fault-at", "at"]),
    ("explode", ["unknown defect 'explode'"]),
])
def test_invalid_defects_name_the_defect_and_the_field(robot, registry, spec, words):
    with pytest.raises(GaitlabError) as exc:
        damaged(robot, registry, spec)
    for w in words:
        assert w in str(exc.value)


def test_conflicting_defects_are_rejected(robot, registry):
    with pytest.raises(ConfigError, match="lock-joint.*conflicts.*FR.tibia"):
        damaged(robot, registry, "lock-joint:leg=0,joint=tibia,angle=0.1", "lock-joint:leg=FR,joint=tibia,angle=0.2")
    with pytest.raises(ConfigError, match="removed"):
        damaged(robot, registry, "remove-leg:leg=2", "weak-motor:leg=2")
    # the same lock twice is not a conflict
    damaged(robot, registry, "lock-joint:leg=0,joint=tibia,angle=0.1", "lock-joint:leg=0,joint=tibia,angle=0.1")


def test_scenarios_are_complete():
    assert {"intact", "study-light", "study-heavy", "S1", "S2", "S3", "S4"} <= set(SCENARIOS)
    family = FAMILIES["all-leg-loss"]
    assert len(family) == 21 and len({s.name for s in family}) == 21
    assert sum(len(s.defects) == 1 for s in family) == 6
    assert get_scenario("leg-loss:FR+MR").defects == get_scenario("S4").defects
    with pytest.raises(ConfigError, match="family of 21"):
        get_scenario("all-leg-loss")


def test_every_scenario_builds(robot, registry):
    for s in list(SCENARIOS.values()) + [s for family in FAMILIES.values() for s in family]:
        d = build_defects(list(s.defects), robot, registry)
        assert d.robot.present.sum() >= 4


def test_the_training_families_lose_no_leg_and_share_no_defect_with_the_leg_losses(robot, registry):
    """The damage-aware priors' training sets keep every leg, so no test damage of ``all-leg-loss`` informs a
    prior built on them; the mirrored set is closed under the robot's mirror image; the mixed set holds the
    shortened legs and, on the same legs and pairs, weak motors, and a seized femur on each leg."""
    from gaitlab.engine.damage import canonical_spec

    losses = {canonical_spec(dict(d)) for s in FAMILIES["all-leg-loss"] for d in s.defects}
    for name in ("prior-training", "prior-training-mirrored", "prior-training-mixed", "prior-training-pairs",
                 "prior-training-lifted", "prior-training-raised"):
        for s in FAMILIES[name]:
            assert build_defects(list(s.defects), robot, registry).robot.present.all(), s.name
            assert not {canonical_spec(dict(d)) for d in s.defects} & losses, s.name
    mixed = [s.name for s in FAMILIES["prior-training-mixed"]]
    assert mixed[:12] == [s.name for s in FAMILIES["prior-training"]] and len(set(mixed)) == 30
    kinds = [s.name.split(":")[0] for s in FAMILIES["prior-training-mixed"]]
    assert (kinds.count("shortened"), kinds.count("weak"), kinds.count("locked")) == (12, 12, 6)
    # the mirrored set is closed under the robot's mirror image (FR <-> FL, MR <-> ML, RR <-> RL)
    mirror = dict(zip(robot.leg_names, reversed(robot.leg_names)))
    legsets = {frozenset(d["leg"] for d in s.defects) for s in FAMILIES["prior-training-mirrored"]}
    assert len(legsets) == 16 and {frozenset(mirror[leg] for leg in ls) for ls in legsets} == legsets
    assert frozenset({"ML", "FL"}) in legsets and frozenset({"FR", "MR"}) in legsets
    # the lifted and raised sets: the mirrored set's legs, each femur and tibia seized; a raised foot sits higher
    for name in ("prior-training-lifted", "prior-training-raised"):
        held = FAMILIES[name]
        assert [s.name.split(":")[1] for s in held] == [s.name.split(":")[1] for s in FAMILIES["prior-training-mirrored"]]
        assert all(len(s.defects) == 2 * len(s.name.split(":")[1].split("+")) and {d["name"] for d in s.defects} ==
                   {"lock-joint"} for s in held)
    feet = {}
    for kind in ("lifted", "raised"):
        held = build_defects(list(get_scenario(f"{kind}:FR").defects), robot, registry).robot
        q = np.array([leg.locked[j] if leg.locked[j] is not None else 0.0 for leg in held.legs for j in range(3)])
        feet[kind] = held.foot_positions(q)[0, 2] - held.foot_positions(np.zeros(robot.n_joints))[0, 2]
    assert 0.15 < feet["lifted"] < feet["raised"] - 0.1, feet
    # the pairs set: the mirrored set first, then every other pair, so every leg and pair of the 21 losses
    pairs = [s.name for s in FAMILIES["prior-training-pairs"]]
    assert pairs[:16] == [s.name for s in FAMILIES["prior-training-mirrored"]] and len(set(pairs)) == 21
    lost = {frozenset(d["leg"] for d in s.defects) for s in FAMILIES["all-leg-loss"]}
    assert {frozenset(d["leg"] for d in s.defects) for s in FAMILIES["prior-training-pairs"]} == lost
    weak = build_defects(list(get_scenario("weak:FR+RL").defects), robot, registry).robot
    assert weak.legs[0].servos[1].torque_limit == pytest.approx(0.2 * robot.legs[0].servos[1].torque_limit)


@pytest.mark.parametrize("engine", ENGINES)
def test_study_light_damage_slows_the_tripod(robot, registry, request, engine):
    be = request.getfixturevalue(f"{engine}_backend")
    s_intact, _ = play(be, damaged(robot, registry), duration=10.0)
    s_light, ro = play(be, build_defects(list(get_scenario("study-light").defects), robot, registry), duration=10.0)
    assert not ro.flipped[0]
    assert s_light[0] < 0.9 * s_intact[0], (s_light[0], s_intact[0])


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_cli_runs_the_study_scenarios(tmp_path, engine):
    import json
    import subprocess
    import sys

    for scenario, init in (("study-light", "tripod"), ("study-heavy", "random")):
        out = tmp_path / f"{scenario}-{engine}"
        cmd = ["run", "--backend", engine, "--scenario", scenario, "--init", init, "--generations", "2",
               "--pop-size", "4", "--duration", "2", "--out", str(out), "--quiet"]
        proc = subprocess.run([sys.executable, "-m", "gaitlab", *cmd], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        config = json.loads((out / "config.json").read_text())["config"]
        assert config["scenario"] == scenario
        gait = json.loads((out / "best_gait.json").read_text())
        assert gait["defects"] == [dict(d) for d in get_scenario(scenario).defects]
        assert len((out / "metrics.jsonl").read_text().splitlines()) == 2


def test_damage_diagram_shows_removed_and_locked_parts(robot, registry):
    from gaitlab.robots.diagram import draw_robot

    d = build_defects(list(get_scenario("study-heavy").defects), robot, registry)
    fig = draw_robot(d.robot, reference=robot, title="study-heavy")
    top = fig.axes[0]
    dashed = [ln for ln in top.get_lines() if ln.get_linestyle() == "--"]
    squares = [ln for ln in top.get_lines() if ln.get_marker() == "s"]
    assert len(dashed) == 2 and len(squares) == 1


def test_a_frozen_servo_stays_frozen_whatever_the_order(robot, registry):
    ctrl = SinCosController(robot)
    t = 0.01 * np.arange(200)
    x = ctrl.trajectory(ctrl.preset("tripod")[None], t)
    for specs in (["lock-joint:leg=0,joint=coxa,angle=null", "noise:std=0.05"],
                  ["noise:std=0.05", "lock-joint:leg=0,joint=coxa,angle=null"]):
        y = damaged(robot, registry, *specs).modify_targets(x, t)
        assert np.ptp(y[0, :, 0]) == 0.0 and np.ptp(y[0, :, 1]) > 0.05


def test_payload_edits_both_engines_models_alike():
    """A model-level defect: a 1 kg load 10 cm behind and 5 cm left of the body centre. Both engines compile
    the described mass, the centre of mass moves by m d / M, and the tripod's distance changes alike."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.robots import hexapod
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig
    from gaitlab.testing import check_defect
    from gaitlab.testing.defects import engine_mass_properties

    registry = get_registry()
    payload = registry.get("defect", "payload")({"mass": 1.0, "x": -0.1, "y": 0.05})
    robot = hexapod()
    damaged = check_defect(payload, robot)  # includes check_model_edits: mass and COM agree on both engines
    assert damaged.total_mass == pytest.approx(robot.total_mass + 1.0)
    before, after = engine_mass_properties(robot), engine_mass_properties(damaged)
    for engine in ("mujoco", "pybullet"):
        shift = after[engine][1] - before[engine][1]
        assert shift[:2] == pytest.approx([-0.1 / damaged.total_mass, 0.05 / damaged.total_mass], abs=1e-6)
    scores = {}
    for engine in ("mujoco", "pybullet"):
        for label, defects in (("intact", ()), ("payload", ({"name": "payload", "mass": 1.0, "x": -0.1},))):
            comps = build_components(RunConfig(backend=engine, defects=defects, duration=4.0, executor="serial"),
                                     registry)
            try:
                scores[engine, label] = float(comps.evaluator(comps.controller.preset("tripod")[None]).scores[0])
            finally:
                comps.close()
    for engine in ("mujoco", "pybullet"):
        assert scores[engine, "payload"] != scores[engine, "intact"]
    change = {e: scores[e, "payload"] - scores[e, "intact"] for e in ("mujoco", "pybullet")}
    assert np.sign(change["mujoco"]) == np.sign(change["pybullet"]), (scores, change)
    with pytest.raises(ConfigError, match="one per robot"):
        payload.modify_robot(damaged)


def test_push_shoves_the_body_alike_on_both_engines():
    """A 1 N s shove to the left at t = 1 s of the robot standing still: both engines move the body left by
    the same ~1 cm within 0.1 s, and nothing before the push changes."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig

    registry = get_registry()
    moved = {}
    for engine in ("mujoco", "pybullet"):
        paths = []
        for defects in ((), ({"name": "push", "at": 1.0, "impulse": 1.0, "direction": 90.0, "duration": 0.05},)):
            comps = build_components(RunConfig(backend=engine, defects=defects, duration=1.2, executor="serial"),
                                     registry)
            try:
                standing = np.zeros((1, comps.controller.space.size))
                paths.append(comps.evaluator(standing).rollout.base_pos[0])
            finally:
                comps.close()
        assert np.array_equal(paths[0][:99], paths[1][:99])  # the push starts at t = 1 s (sample 99)
        moved[engine] = paths[1][106] - paths[0][106]
        assert moved[engine][1] > 0.005 and abs(moved[engine][0]) < 0.3 * moved[engine][1], moved
    assert moved["mujoco"][1] == pytest.approx(moved["pybullet"][1], rel=0.2), moved
