"""The Drake backend: the same robot as on MuJoCo and PyBullet (mass, kinematics, standing height), the tripod
walks, every defect of the catalogue acts on Drake, episodes are deterministic, and the backend contract holds."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from gaitlab.api.interfaces import Controller  # noqa: E402
from gaitlab.api.types import ParamSpace  # noqa: E402
from gaitlab.controllers.sincos import SinCosController  # noqa: E402
from gaitlab.engine.damage import build_defects, parse_defect  # noqa: E402
from gaitlab.engine.episode import EpisodeSpec, build_episode  # noqa: E402
from gaitlab.engine.evaluate import Evaluator  # noqa: E402
from gaitlab.engine.registry import get_registry  # noqa: E402
from gaitlab.fitnesses.distance import DistanceFitness  # noqa: E402

CATALOGUE = "gaitlab.defects.catalogue"


@pytest.fixture(scope="module")
def drake_backend():
    from gaitlab.backends.drake import DrakeBackend

    with DrakeBackend() as be:
        yield be


@pytest.fixture(scope="module")
def registry():
    return get_registry()


def damaged(robot, registry, *specs):
    return build_defects([parse_defect(s) for s in specs], robot, registry)


def play(backend, defects, duration=2.0, params=None):
    """The tripod preset (or ``params``) on the damaged robot -> (scores, rollout)."""
    robot = defects.robot
    ctrl = SinCosController(robot)
    p = ctrl.preset("tripod")[None] if params is None else params
    res = Evaluator(backend, backend.build(robot), ctrl, DistanceFitness(), duration=duration, defects=defects)(p)
    return res.scores, res.rollout


# ------------------------------------------------------------------------------------- same robot
def link_masses(backend, robot) -> dict[str, float]:
    """Link name -> mass [kg] as the engine compiled ``robot``."""
    model = backend.build(robot)
    if backend.name == "drake":
        plant = model.plant
        return {plant.get_body(i).name(): plant.get_body(i).default_mass()
                for i in plant.GetBodyIndices(model.instance)}
    if backend.name == "mujoco":
        m = model.model
        return {m.body(i).name: float(m.body_mass[i]) for i in range(1, m.nbody)}
    p, cid = backend._p, backend._client
    out = {"torso": p.getDynamicsInfo(model.body, -1, physicsClientId=cid)[0]}
    for j in range(p.getNumJoints(model.body, physicsClientId=cid)):
        name = p.getJointInfo(model.body, j, physicsClientId=cid)[12].decode()
        out[name] = p.getDynamicsInfo(model.body, j, physicsClientId=cid)[0]
    return out


def drake_feet(backend, robot, q) -> np.ndarray:
    """(L', 3) foot positions of the present legs at joint angles q (J,), base at the spawn pose, Drake."""
    model = backend.build(robot)
    plant, pc = model.plant, model.plant_context
    full = plant.GetPositions(pc)
    full[model.q_index] = np.asarray(q)[robot.joint_present]
    plant.SetPositions(pc, full)
    return np.array([plant.EvalBodyPoseInWorld(pc, body).translation() for body in model.feet])


def other_feet(backend, robot, q) -> np.ndarray:
    """The same on MuJoCo (foot sites) or PyBullet (foot links)."""
    model = backend.build(robot)
    present = robot.joint_present
    if backend.name == "mujoco":
        import mujoco

        physics = model.physics
        for name, value in zip(np.array(robot.joint_names)[present], np.asarray(q)[present]):
            physics.named.data.qpos[name] = value
        mujoco.mj_kinematics(model.model, physics.data.ptr)
        return np.array([physics.named.data.site_xpos[f"{leg.name}.foot"] for leg in robot.legs if leg.present])
    p, cid = backend._p, backend._client
    for j, value in zip(model.joints, np.asarray(q)[present]):
        p.resetJointState(model.body, j, value, 0.0, physicsClientId=cid)
    return np.array([p.getLinkState(model.body, f, computeForwardKinematics=1, physicsClientId=cid)[4]
                     for f in model.feet])


@pytest.fixture(scope="module")
def variants(robot, registry):
    """The intact robot and structurally damaged ones (a payload, a lost and a cut leg)."""
    return {"intact": robot,
            "payload": damaged(robot, registry, "payload:mass=0.5,x=0.05").robot,
            "structural": damaged(robot, registry, "remove-leg:leg=1",
                                  "shorten-leg:leg=0,fraction=0.4,segments=tibia+femur").robot}


def test_total_and_link_masses_equal_mujoco_and_pybullet(variants, drake_backend, mujoco_backend, pybullet_backend):
    for label, r in variants.items():
        dk = link_masses(drake_backend, r)
        assert drake_backend.model_mass(drake_backend.build(r)) == pytest.approx(r.total_mass, abs=1e-9), label
        assert sum(dk.values()) == pytest.approx(r.total_mass, abs=1e-9), label
        for other in (mujoco_backend, pybullet_backend):
            ref = link_masses(other, r)
            assert set(ref) == set(dk), (label, other.name, set(ref) ^ set(dk))
            for name, mass in ref.items():
                assert dk[name] == pytest.approx(mass, abs=1e-9), (label, other.name, name)


def test_forward_kinematics_equal_at_random_angles(variants, drake_backend, mujoco_backend, pybullet_backend):
    rng = np.random.default_rng(11)
    for label in ("intact", "structural"):
        r = variants[label]
        lim = r.joint_limits
        for _ in range(4):
            q = rng.uniform(lim[:, 0], lim[:, 1])
            dk = drake_feet(drake_backend, r, q)
            ref = r.foot_positions(q, (0.0, 0.0, r.spawn_height()))[r.present]
            assert np.max(np.abs(dk - ref)) < 1e-6, (label, "RobotSpec.foot_positions")
            for other in (mujoco_backend, pybullet_backend):
                assert np.max(np.abs(dk - other_feet(other, r, q))) < 1e-3, (label, other.name)
        assert np.ptp(ref[:, 2]) > 0.01  # not the standing pose


class HoldController(Controller):
    """Every joint held at zero: the standing pose."""

    name = "hold"

    def __init__(self, robot):
        super().__init__(robot)
        self.space = ParamSpace(("unused",), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))

    def _trajectory(self, params, t):
        return np.zeros((params.shape[0], t.size, self.n_joints))


@pytest.mark.slow
def test_standing_height_equals_the_other_engines(robot, drake_backend, mujoco_backend, pybullet_backend):
    heights = {}
    for be in (drake_backend, mujoco_backend, pybullet_backend):
        ro = Evaluator(be, be.build(robot), HoldController(robot), DistanceFitness(), duration=1.5)(np.zeros((1, 1))).rollout
        z = ro.base_pos[0, -30:, 2]
        assert np.ptp(z) < 1e-3 and not ro.flipped[0], f"{be.name}: robot has not settled"
        heights[be.name] = float(z.mean())
    print("standing height [m]:", {k: round(v, 5) for k, v in heights.items()})
    for other in ("mujoco", "pybullet"):
        assert abs(heights["drake"] - heights[other]) < 0.005, heights


# ------------------------------------------------------------------------------------------ walking
@pytest.mark.slow
def test_tripod_walks_forward_on_all_three_engines(robot, drake_backend, mujoco_backend, pybullet_backend,
                                                    record_property):
    ctrl = SinCosController(robot)
    dist = {}
    for be in (drake_backend, mujoco_backend, pybullet_backend):
        res = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration=10.0)(ctrl.preset("tripod")[None])
        dist[be.name] = float(res.scores[0])
        if be is drake_backend:
            ro = res.rollout
            assert not ro.flipped[0] and not ro.unstable[0]
            duty = ro.foot_contact[0].mean(axis=0)
            assert np.all((duty > 0.2) & (duty < 0.9)), duty  # it walks: feet alternate between floor and air
            tau_max = np.array([s.torque_limit for leg in robot.legs for s in leg.servos])
            assert np.all(np.abs(ro.joint_torque) <= tau_max + 1e-6)
    print("tripod distance in 10 s [m]:", {k: round(v, 3) for k, v in dist.items()})
    record_property("tripod_distance", dist)
    assert dist["drake"] >= 0.5
    assert abs(dist["drake"] - dist["mujoco"]) / max(dist.values()) < 0.3, dist


# ------------------------------------------------------------------------------------------ defects
def _stance_slip(ro) -> float:
    v = np.linalg.norm(ro.foot_vel[0, :, :, :2], axis=-1)
    return float(v[ro.foot_contact[0]].mean())


def _combined_friction(backend, robot) -> list[float]:
    """The friction coefficient Drake combines for each present foot against the floor."""
    from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties

    model = backend.build(robot)
    sg = next(s for s in model.diagram.GetSystems() if s.get_name() == "scene_graph")
    insp = sg.model_inspector()
    floor = next(g for g in insp.GetAllGeometryIds() if insp.GetName(g).endswith("floor"))
    mu_floor = insp.GetProximityProperties(floor).GetProperty("material", "coulomb_friction")
    out = []
    for body in model.feet:
        g = model.plant.GetCollisionGeometriesForBody(body)[0]
        mu = insp.GetProximityProperties(g).GetProperty("material", "coulomb_friction")
        out.append(CalcContactFrictionFromSurfaceProperties(mu_floor, mu).dynamic_friction())
    return out


@pytest.fixture(scope="module")
def intact_run(robot, registry, drake_backend):
    return play(drake_backend, damaged(robot, registry))


def check_shorten_leg(be, robot, registry, intact):
    d = damaged(robot, registry, "shorten-leg:leg=0,fraction=0.5")
    q = np.zeros(robot.n_joints)
    assert drake_feet(be, d.robot, q)[0, 2] - drake_feet(be, robot, q)[0, 2] == pytest.approx(0.06, abs=1e-6)
    assert be.model_mass(be.build(d.robot)) == pytest.approx(robot.total_mass - 0.025, abs=1e-9)


def check_remove_leg(be, robot, registry, intact):
    d = damaged(robot, registry, "remove-leg:leg=ML")
    assert be.model_mass(be.build(robot)) - be.model_mass(be.build(d.robot)) == pytest.approx(robot.legs[4].mass,
                                                                                             abs=1e-9)
    _, ro = play(be, d, duration=1.0)
    assert not ro.foot_contact[0, :, 4].any() and np.all(ro.joint_torque[0, :, 12:15] == 0)


def check_lock_joint(be, robot, registry, intact):
    _, ro = play(be, damaged(robot, registry, "lock-joint:leg=0,joint=femur,angle=0.3"))
    assert np.max(np.abs(ro.joint_pos[0, :, 1] - 0.3)) < 0.01
    assert np.ptp(intact[1].joint_pos[0, :, 1]) > 0.3  # the intact femur swings


def check_free_joint(be, robot, registry, intact):
    d = damaged(robot, registry, "free-joint:leg=1,joint=femur")
    _, ro = play(be, d)
    target = SinCosController(robot).trajectory(SinCosController(robot).preset("tripod"), 0.01 * np.arange(200))
    assert np.all(ro.joint_torque[0, :, 4] == 0.0)
    assert np.abs(ro.joint_pos[0, :, 4] - target[:, 4]).mean() > 0.1


def check_weak_motor(be, robot, registry, intact):
    _, ro = play(be, damaged(robot, registry, "weak-motor:leg=0,joint=all,factor=0.2"))
    tau = np.abs(ro.joint_torque[0, :, 0:3])
    assert 0.2 * 1.5 * 0.95 < tau.max() <= 0.2 * 1.5 + 1e-6  # the weakness binds
    assert np.abs(ro.joint_torque[0, :, 3:]).max() > 0.5


def check_friction(be, robot, registry, intact):
    d = damaged(robot, registry, "friction:factor=0.1")
    assert _combined_friction(be, d.robot) == pytest.approx([0.1] * 6, abs=1e-12)
    one = damaged(robot, registry, "friction:factor=3,leg=2")  # a grippy foot: beyond Drake's 2 x floor
    assert _combined_friction(be, one.robot) == pytest.approx([1, 1, 3, 1, 1, 1], abs=1e-12)
    _, ro = play(be, d)
    assert _stance_slip(ro) > 1.5 * _stance_slip(intact[1])


def check_physics(be, robot, registry, intact):
    d = damaged(robot, registry, "physics:torque=0.5,mass=1.5,friction=0.5")
    assert be.model_mass(be.build(d.robot)) == pytest.approx(robot.total_mass + 0.6, abs=1e-9)
    assert _combined_friction(be, d.robot) == pytest.approx([0.5] * 6, abs=1e-12)
    _, ro = play(be, d, duration=1.0)
    assert np.abs(ro.joint_torque).max() <= 0.75 + 1e-6


def check_latency(be, robot, registry, intact):
    _, ro1 = play(be, damaged(robot, registry, "latency:delay=0.1"))
    a = intact[1].joint_pos[0, 50:150, 0]
    err = [np.abs(ro1.joint_pos[0, 50 + k:150 + k, 0] - a).mean() for k in range(20)]
    assert int(np.argmin(err)) == pytest.approx(10, abs=1)


def check_noise(be, robot, registry, intact):
    _, ro = play(be, damaged(robot, registry, "noise:std=0.05,seed=1"))
    assert np.abs(ro.joint_pos - intact[1].joint_pos).mean() > 0.01


def check_push(be, robot, registry, intact):
    _, ro = play(be, damaged(robot, registry, "push:at=1.0,impulse=1.0,direction=90"))
    dy = ro.base_pos[0, :, 1] - intact[1].base_pos[0, :, 1]
    assert np.all(dy[:99] == 0.0) and dy[104] > 0.005  # nothing before the shove, ~0.4 m/s left after it


def check_payload(be, robot, registry, intact):
    d = damaged(robot, registry, "payload:mass=0.5,x=0.05,z=0.03")
    model = be.build(d.robot)
    assert be.model_mass(model) == pytest.approx(robot.total_mass + 0.5, abs=1e-9)
    com = model.plant.CalcCenterOfMassPositionInWorld(model.plant_context)
    from gaitlab.testing.defects import engine_mass_properties

    ref = engine_mass_properties(d.robot, engines=("mujoco",))["mujoco"][1]
    assert np.max(np.abs(com - ref)) < 1e-6
    _, ro = play(be, d, duration=1.0)
    assert ro.base_pos[0, -1, 2] < intact[1].base_pos[0, 99, 2]  # the load presses the body down


def check_fault_at(be, robot, registry, intact):
    d = damaged(robot, registry, "fault-at:at=1.0,defect=weak-motor,leg=0,factor=0.1",
                "fault-at:at=1.0,defect=lock-joint,leg=3,joint=coxa,angle=0.2")
    _, ro = play(be, d)
    t = ro.t
    tau = np.abs(ro.joint_torque[0, :, 0:3])
    assert tau[t < 1.0].max() > 0.5 and tau[t > 1.05].max() <= 0.15 + 1e-6
    q = ro.joint_pos[0, :, 9]
    assert np.ptp(q[t < 1.0]) > 0.3 and np.max(np.abs(q[t > 1.3] - 0.2)) < 0.01
    np.testing.assert_array_equal(ro.base_pos[0, :99], intact[1].base_pos[0, :99])


DEFECT_CHECKS = {"shorten-leg": check_shorten_leg, "remove-leg": check_remove_leg, "lock-joint": check_lock_joint,
                 "free-joint": check_free_joint, "weak-motor": check_weak_motor, "friction": check_friction,
                 "physics": check_physics, "latency": check_latency, "noise": check_noise, "push": check_push,
                 "payload": check_payload, "fault-at": check_fault_at}


def test_every_catalogue_defect_is_checked(registry):
    catalogue = {n for n in registry.names("defect")
                 if str(registry.spec("defect", n).target).startswith(CATALOGUE + ":")}
    assert catalogue and catalogue <= set(DEFECT_CHECKS), catalogue - set(DEFECT_CHECKS)


#: the defects the fast subset checks on Drake (one model edit, one contact change, one servo change)
FAST_DEFECTS = ("remove-leg", "friction", "lock-joint")


@pytest.mark.parametrize("name", [n if n in FAST_DEFECTS else pytest.param(n, marks=pytest.mark.slow)
                                  for n in sorted(DEFECT_CHECKS)])
def test_defect_acts_on_drake(name, robot, registry, drake_backend, intact_run):
    DEFECT_CHECKS[name](drake_backend, robot, registry, intact_run)


# ------------------------------------------------------------------------------- contract, determinism
def test_episodes_are_deterministic(robot, drake_backend):
    ctrl = SinCosController(robot)
    targets = ctrl.trajectory(ctrl.preset("tripod")[None], 0.01 * np.arange(100))
    model = drake_backend.build(robot)
    a = drake_backend.rollout(model, targets, 0.01)
    b = drake_backend.rollout(drake_backend.build(robot), np.concatenate([targets, targets]), 0.01)
    for f in ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel", "foot_contact"):
        np.testing.assert_array_equal(getattr(a, f)[0], getattr(b, f)[0], err_msg=f)
        np.testing.assert_array_equal(getattr(b, f)[0], getattr(b, f)[1], err_msg=f)


def test_session_fault_matches_rollout(robot, registry, drake_backend):
    d = damaged(robot, registry, "fault-at:at=0.5,defect=weak-motor,leg=0,factor=0.1")
    ctrl = SinCosController(robot)
    targets = ctrl.trajectory(ctrl.preset("tripod")[None], 0.01 * np.arange(100))
    model = drake_backend.build(d.robot)
    ro = drake_backend.rollout(model, targets, 0.01, fault=d.fault())
    session = drake_backend.session(model)
    for k in range(100):
        if k == 50:
            session.apply_fault(d.fault().robot)
        obs = session.step(targets[0, k], 5)
    np.testing.assert_array_equal(obs["base_pos"], ro.base_pos[0, -1])
    np.testing.assert_array_equal(obs["joint_torque"], ro.joint_torque[0, -1])
    assert np.allclose(session.reset()["base_pos"], ro.base_start[0])


GOLDEN = Path(__file__).parent / "golden" / "drake_rollouts.json"
GOLDEN_CASES = {"intact": [], "push": ["push:at=0.4,impulse=1.0,direction=90"],
                "fault": ["fault-at:at=0.5,defect=weak-motor,leg=0,factor=0.1", "lock-joint:leg=3,joint=coxa,angle=0.2"]}


def golden_record(backend, robot, registry) -> dict:
    """Scores and Rollout sums of three gaits (the tripod and two mutants) for 1 s, intact, pushed and with a
    mid-episode fault: what tests/golden/drake_rollouts.json holds. Regenerate only for an intended change of
    results: ``json.dumps({"drake": VERSION, "platform": [platform.system(), platform.machine()],
    **golden_record(DrakeBackend(), hexapod(), get_registry())})``."""
    ctrl = SinCosController(robot)
    rng = np.random.default_rng(5)
    tripod = ctrl.preset("tripod")
    params = np.vstack([tripod, ctrl.space.clip(tripod + rng.normal(0, 0.05, (2, tripod.size))
                                                * (ctrl.space.high - ctrl.space.low))])
    cases = {}
    for name, specs in GOLDEN_CASES.items():
        d = damaged(robot, registry, *specs)
        res = Evaluator(backend, backend.build(d.robot), ctrl, DistanceFitness(), duration=1.0, defects=d)(params)
        ro = res.rollout
        cases[name] = {"scores": res.scores.tolist(),
                       **{f: float(np.abs(getattr(ro, f)).sum()) for f in ("base_pos", "base_quat", "joint_pos",
                                                                          "joint_vel", "joint_torque", "foot_pos",
                                                                          "foot_vel")},
                       "foot_contact": int(ro.foot_contact.sum()), "unstable": ro.unstable.tolist()}
    return {"cases": cases}


def test_rollouts_match_the_golden_record(robot, registry, drake_backend):
    """The Drake episode loop's scores and records are those recorded before its per-step overhead was cut
    (bit-identical on the Drake release they were recorded with)."""
    import importlib.metadata
    import platform

    golden = json.loads(GOLDEN.read_text())
    if importlib.metadata.version("drake") != golden["drake"]:
        pytest.skip(f"recorded on drake {golden['drake']}, this is {importlib.metadata.version('drake')}")
    if (platform.system(), platform.machine()) != tuple(golden["platform"]):  # other CPUs round differently
        pytest.skip(f"recorded on {' '.join(golden['platform'])}, this is {platform.system()} {platform.machine()}")
    assert golden_record(drake_backend, robot, registry) == {"cases": golden["cases"]}


@pytest.mark.slow
def test_backend_contract(drake_backend):
    from gaitlab.testing.backends import check_backend

    check_backend(drake_backend)


@pytest.mark.slow  # the default point contact is what the fast subset checks
def test_hydroelastic_contact_stands_and_walks(robot):
    from gaitlab.backends.drake import DrakeBackend

    be = DrakeBackend({"contact": "hydroelastic"})
    ctrl = SinCosController(robot)
    res = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration=2.0)(ctrl.preset("tripod")[None])
    assert not res.rollout.unstable[0] and res.rollout.foot_contact[0].any(axis=0).all() and res.scores[0] > 0.1


def test_config_is_validated():
    from gaitlab.backends.drake import DrakeBackend

    with pytest.raises(Exception, match="contact"):
        DrakeBackend({"contact": "soft"})
    with pytest.raises(Exception, match="timestep"):
        DrakeBackend({"timestep": 0.0})


@pytest.mark.slow
def test_cli_run_on_drake(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "GAITLAB_NO_REPORT": "1"}
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--backend", "drake", "--generations", "2",
                           "--pop-size", "4", "--duration", "0.5", "--quiet", "--out", str(out)],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "metrics.jsonl").is_file() or any(out.iterdir())


# ---------------------------------------------------------------------------------------------- rendering
def _torso_pixels(frame: np.ndarray) -> np.ndarray:
    """(N, 2) (row, column) of the pixels of the torso's colour (its chromaticity, any lighting)."""
    from gaitlab.robots.marks import TORSO

    px = frame.astype(float) + 1e-9
    chroma = px / px.sum(axis=2, keepdims=True)
    return np.argwhere(np.all(np.abs(chroma - np.array(TORSO[:3]) / sum(TORSO[:3])) < 0.06, axis=2)
                       & (px.sum(axis=2) > 90))


def drake_renders():
    """Skip where Drake's VTK engine has no offscreen GL (the render tests' guard, as for MuJoCo's)."""
    from gaitlab.engine.render import RenderOptions, RenderUnavailable, render_episodes

    ep = build_episode(EpisodeSpec(backend="drake", duration=0.02))
    try:
        render_episodes([ep], ep.controller.preset("tripod"), RenderOptions(width=16, height=16, fps=50))
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    finally:
        ep.close()


def test_drake_renders_the_evaluated_episode_headless():
    from gaitlab.engine.render import RenderOptions, render_episodes
    from gaitlab.robots.marks import LOCKED

    drake_renders()
    ep = build_episode(EpisodeSpec(backend="drake", duration=0.5))
    try:
        params = ep.controller.preset("tripod")
        before = ep.evaluator(params[None]).scores[0]
        # a fixed camera looking along +y: the robot walks across the picture
        (clip,) = render_episodes([ep], params, RenderOptions(width=128, height=96, fps=10, follow=False, azimuth=90))
        after = ep.evaluator(params[None]).scores[0]
    finally:
        ep.close()
    frames = clip.frames
    assert frames.shape == (5, 96, 128, 3) and frames.dtype == np.uint8
    assert clip.engine == "drake" and clip.score == before == after  # the evaluation's score, physics untouched
    assert all(f.std() > 10 for f in frames), "blank frame"
    assert np.abs(frames[1:].astype(int) - frames[:-1]).mean(axis=(1, 2, 3)).min() > 0.1, "frames repeat"
    torso = [_torso_pixels(f) for f in frames]
    assert all(len(t) > 50 for t in torso)
    shift = torso[-1].mean(axis=0) - torso[0].mean(axis=0)  # (row, column) [px]
    assert shift[1] > 3 and abs(shift[0]) < shift[1], f"the robot's pixels moved {shift} px"
    red = np.all(np.abs(frames[0].astype(float) - 255 * np.array(LOCKED[:3])) < 40, axis=2).sum()
    assert red < 3  # nothing marked on the intact robot


def test_render_command_on_drake_writes_a_video(tmp_path, capsys):
    iio = pytest.importorskip("imageio.v3")
    pytest.importorskip("PIL")
    from gaitlab.cli import main
    from gaitlab.robots.marks import LOCKED

    drake_renders()
    out = tmp_path / "walk.gif"
    rc = main(["render", "--preset", "tripod", "--backend", "drake", "--defect", "lock-joint:leg=0,joint=tibia,angle=0.3",
               "--duration", "0.3", "--fps", "10", "--width", "96", "--height", "72", "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    frames = iio.imread(out)
    assert frames.shape[:3] == (3, 72, 96) and frames[..., :3].std() > 10
    assert "3 frames" in stdout and "score drake" in stdout
    red = np.all(np.abs(frames[0, ..., :3].astype(float) - 255 * np.array(LOCKED[:3])) < 60, axis=2)
    assert red.sum() > 10  # the locked tibia drawn red


# ------------------------------------------------------------------------------------- imported robots
DATA = Path(sysconfig.get_paths()["purelib"])
A1 = DATA / "pybullet_data" / "a1" / "a1.urdf"
ANT = DATA / "gymnasium" / "envs" / "mujoco" / "assets" / "ant.xml"


class HoldPose(Controller):
    """Every joint held at the robot's initial angle (an imported robot's standing pose)."""

    name = "hold-pose"

    def __init__(self, robot):
        super().__init__(robot)
        self.space = ParamSpace(("unused",), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))

    def _trajectory(self, params, t):
        return np.broadcast_to(self.robot.initial_joint_angles(), (params.shape[0], t.size, self.n_joints)).copy()


@pytest.mark.skipif(not A1.is_file(), reason="pybullet_data's a1.urdf is not installed")
def test_imported_urdf_quadruped_on_drake(drake_backend, mujoco_backend):
    """pybullet_data's Unitree A1 through Drake's URDF parser: MuJoCo's mass, stance height within 5 mm, the
    import's servos (torque limits hold), an episode of the sine controller's default start, and its frames."""
    from gaitlab.engine.render import RenderOptions, RenderUnavailable, render_episodes
    from gaitlab.engine.robots import build_robot

    a1 = build_robot(f"{A1}:pose=[0,0.8,-1.6]")
    model = drake_backend.build(a1)
    assert drake_backend.model_mass(model) == pytest.approx(mujoco_backend.model_mass(mujoco_backend.build(a1)),
                                                            abs=1e-9)
    assert model.n_actuators == 12  # the file's transmissions replaced by gaitlab's servos
    heights = {}
    for be in (drake_backend, mujoco_backend):
        ro = Evaluator(be, be.build(a1), HoldPose(a1), DistanceFitness(), duration=1.0)(np.zeros((1, 1))).rollout
        z = ro.base_pos[0, -20:, 2]
        assert np.ptp(z) < 1e-3 and ro.foot_contact[0, -1].all(), f"{be.name}: the A1 has not settled on its feet"
        heights[be.name] = float(z.mean())
    assert abs(heights["drake"] - heights["mujoco"]) < 0.005, heights
    ep = build_episode(EpisodeSpec(robot=f"{A1}:pose=[0,0.8,-1.6]", controller="sine", backend="drake", duration=1.0))
    try:
        params = ep.controller.preset(ep.controller.start_preset)
        res = ep.evaluator(params[None])
        try:
            (clip,) = render_episodes([ep], params, RenderOptions(width=64, height=48, fps=2))  # its meshes, drawn
        except RenderUnavailable:  # no offscreen GL here: the frames are not checked (drake_renders' skip)
            clip = None
    finally:
        ep.close()
    assert clip is None or (clip.frames.shape == (2, 48, 64, 3) and all(f.std() > 10 for f in clip.frames))
    ro = res.rollout
    assert np.isfinite(res.scores[0]) and not ro.unstable[0] and not ro.flipped[0]
    tau_max = np.array([j.torque_limit for j in a1.joints])
    assert np.all(np.abs(ro.joint_torque[0]) <= tau_max + 1e-6) and np.abs(ro.joint_torque[0]).max() > 1.0
    assert np.ptp(ro.joint_pos[0], axis=0).min() > 0.01  # every joint moves
    # the foot points are the toe spheres' centres (radius 2 cm): that high over the floor in stance
    z = ro.foot_pos[0, :, :, 2]
    assert np.all(np.abs(z.min(axis=0) - 0.02) < 0.003) and np.all(z.max(axis=0) > 0.03)


@pytest.mark.skipif(not ANT.is_file(), reason="gymnasium's MuJoCo assets are not installed")
def test_imported_mjcf_through_drakes_mujoco_parser(drake_backend, mujoco_backend):
    """Gymnasium's ant through Drake's MuJoCo-XML parser: MuJoCo's mass, its unnamed foot bodies found, the
    file's floor and motors replaced by gaitlab's; an MJCF gaitlab would have to edit is refused in one line."""
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.robots import build_robot

    ant = build_robot(str(ANT))
    model = drake_backend.build(ant)
    assert drake_backend.model_mass(model) == pytest.approx(mujoco_backend.model_mass(mujoco_backend.build(ant)),
                                                            abs=1e-9)
    assert model.n_actuators == ant.n_joints == 8 and len(model.feet) == 4
    ro = drake_backend.rollout(model, np.zeros((1, 50, 8)), 0.01)
    assert not ro.unstable[0] and ro.foot_contact[0, -1].all()
    # the file's contact margin (MuJoCo's feet touch 1 cm early) is what Drake leaves out, in words
    assert drake_backend.model_approximations(model) == ("contact margin 0.01 m of the MJCF file ignored on Drake",)
    assert drake_backend.model_approximations(drake_backend.build(build_robot("hexapod"))) == ()
    with pytest.raises(ConfigError, match=r"^drake cannot load ant\.xml: gaitlab keeps joint\(s\) hip_1.* rigid"):
        drake_backend.build(dataclasses.replace(ant, rigid=(("hip_1", "not on a leg chain"),)))


@pytest.mark.skipif(not A1.is_file(), reason="pybullet_data's a1.urdf is not installed")
def test_what_drake_cannot_take_is_refused_in_one_line(tmp_path, drake_backend):
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.robots import build_robot

    a1 = build_robot(str(A1))
    text = A1.read_text().replace('filename="meshes/', f'filename="{A1.parent}/meshes/')
    hip = '<joint name="FR_hip_joint" type="revolute">'
    assert hip in text
    for kind, message in (("bogus", r"^drake cannot load a1\.urdf: .*bogus"),
                          ("prismatic", r"^drake cannot load a1\.urdf faithfully: joint\(s\) FR_hip_joint missing "
                                        "or not revolute")):
        path = tmp_path / kind / "a1.urdf"
        path.parent.mkdir()
        path.write_text(text.replace(hip, hip.replace("revolute", kind)))
        with pytest.raises(ConfigError, match=message) as err:
            drake_backend.build(dataclasses.replace(a1, path=str(path)))
        assert "\n" not in str(err.value)


@pytest.mark.slow
def test_cli_run_scored_on_three_engines_with_the_min(tmp_path):
    """``--backend mujoco,pybullet,drake --aggregate min``: every gait scored on the three engines, the
    optimizer sees the worst, each engine's score kept in evaluations.jsonl."""
    import json

    out = tmp_path / "run"
    env = {**os.environ, "GAITLAB_NO_REPORT": "1"}
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--backend", "mujoco,pybullet,drake", "--aggregate",
                           "min", "--generations", "1", "--pop-size", "4", "--duration", "0.5", "--quiet",
                           "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    evals = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    assert len(evals) == 4
    for e in evals:
        assert set(e["scores"]) == {"mujoco", "pybullet", "drake"}
        assert e["score"] == pytest.approx(min(e["scores"].values()), abs=1e-12)
    assert len({round(e["scores"]["drake"] - e["scores"]["mujoco"], 9) for e in evals}) > 1  # different engines
    best = json.loads((out / "best_gait.json").read_text())
    assert "mujoco+pybullet+drake:min" in best["scores"]
