"""Imported robots from the command line with no option but the controller: the default start (the sine
controller's phase-pattern preset from the detected legs) on both engines, for a URDF (pybullet_data's
Unitree A1) and an MJCF with joint armature (Gymnasium's ant), whose PyBullet model says what it approximates."""

from __future__ import annotations

import json
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

DATA = Path(sysconfig.get_paths()["purelib"])
A1 = DATA / "pybullet_data" / "a1" / "a1.urdf"
ANT = DATA / "gymnasium" / "envs" / "mujoco" / "assets" / "ant.xml"

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")


@pytest.mark.parametrize("model", [pytest.param(A1, id="urdf-a1"), pytest.param(ANT, id="mjcf-ant")])
@pytest.mark.parametrize("engine", ["mujoco", pytest.param("pybullet", marks=pytest.mark.slow)])
def test_run_an_imported_robot_from_the_default_start(tmp_path, model, engine):
    if not model.is_file():
        pytest.skip(f"{model.name} is not installed")
    from gaitlab.cli import cli

    out = tmp_path / "run"
    res = CliRunner().invoke(cli, ["run", "--robot", str(model), "--controller", "sine", "--backend", engine,
                                   "--generations", "1", "--pop-size", "4", "--duration", "0.3", "--executor", "serial",
                                   "--no-report", "--quiet", "--out", str(out)])
    assert res.exit_code == 0, res.output
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["optimizer_config"].get("init", "tripod") == "tripod"
    best = json.loads((out / "best_gait.json").read_text())
    assert np.isfinite(best["scores"][engine])


def test_the_default_start_is_a_phase_pattern_of_the_detected_legs():
    if not ANT.is_file():
        pytest.skip("ant.xml is not installed")
    from gaitlab.controllers.gaits import gait_phases
    from gaitlab.controllers.sine import SineController
    from gaitlab.engine.robots import build_robot

    ant = build_robot(str(ANT))
    ctrl = SineController(ant)
    presets = ctrl.presets()
    assert set(presets) == {"tripod", "ripple", "wave"}
    p = presets["tripod"].reshape(ant.n_joints, 3)  # [A, B, C] per joint
    ctrl.space.validate(presets["tripod"], "tripod")
    phi = gait_phases(ant, "tripod")
    for leg, idx in enumerate(ant.leg_joints):
        assert np.isclose(p[idx[0], 2], phi[leg] % (2 * np.pi))  # the first joint swings at the leg's phase
        assert np.allclose(p[list(idx[1:]), 2], (phi[leg] + 1.5 * np.pi) % (2 * np.pi))
    assert np.all(p[:, 0] > 0) and np.all(p[:, 0] <= 0.4 * np.ptp(ant.joint_limits, axis=1) + 1e-12)
    # diagonal pairs step together, neighbours in antiphase (a trot)
    assert np.isclose(abs(phi[0] - phi[1]), np.pi) and np.isclose(phi[0], phi[2])


def test_pybullet_armature_is_added_about_the_joint_axis():
    if not ANT.is_file():
        pytest.skip("ant.xml is not installed")
    import pybullet

    from gaitlab.backends.pybullet_import import ARMATURE_NOTE, add_armature
    from gaitlab.engine.episode import make_backend
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.robots import build_robot

    ant = build_robot(str(ANT))
    assert all(j.armature == 1.0 and j.damping == 1.0 for j in ant.joints)  # the file's joint defaults
    with make_backend(get_registry(), "pybullet") as be:
        model = be.build(ant)
        notes = be.model_approximations(model)
        assert any(n.startswith(ARMATURE_NOTE) for n in notes) and any("link masses" in n for n in notes)
        assert np.isclose(be.model_mass(model), ant.mass, rtol=1e-3)
        assert np.allclose(model.kv, [j.kv + 1.0 for j in ant.joints])  # the file's damping joins the servo's

    # the inertia about the joint axis gains exactly the armature, on a fresh load
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = [b for b in pybullet.loadMJCF(str(ANT), physicsClientId=cid)
                if pybullet.getBodyInfo(b, physicsClientId=cid)[0] == b"torso"][0]
        names = {pybullet.getJointInfo(body, k, physicsClientId=cid)[1].decode(): k
                 for k in range(pybullet.getNumJoints(body, physicsClientId=cid))}
        joints = [names[j] for j in ant.file_joint_names]

        def about_axis(j: int) -> float:
            info = [pybullet.getJointInfo(body, k, physicsClientId=cid)
                    for k in range(pybullet.getNumJoints(body, physicsClientId=cid))]
            link = j
            while pybullet.getDynamicsInfo(body, link, physicsClientId=cid)[0] <= 0:
                link = [i[0] for i in info if i[16] == link][0]
            frame = pybullet.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)[5]
            inertial = pybullet.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=cid)[1]
            axis = np.asarray(info[j][13], float)
            world = np.reshape(pybullet.getMatrixFromQuaternion(frame), (3, 3)) @ (axis / np.linalg.norm(axis))
            a = np.reshape(pybullet.getMatrixFromQuaternion(inertial), (3, 3)).T @ world
            diag = np.asarray(pybullet.getDynamicsInfo(body, link, physicsClientId=cid)[2], float)
            return float(a @ (diag * a))

        before = [about_axis(j) for j in joints]
        assert add_armature(pybullet, cid, body, joints, [0.25] * len(joints)) == 0.25
        after = [about_axis(j) for j in joints]
        assert np.allclose(np.subtract(after, before), 0.25, rtol=1e-6)
    finally:
        pybullet.disconnect(cid)


def test_eval_of_a_preset_on_an_imported_robot_needs_no_controller():
    """``--preset`` without ``--controller`` takes the robot's default controller: sine on the ant, whose legs
    are not the coxa-femur-tibia chain, sincos on the hexapod."""
    if not ANT.is_file():
        pytest.skip("ant.xml is not installed")
    from gaitlab.cli import cli
    from gaitlab.engine.robots import default_controller

    assert default_controller(str(ANT)) == "sine" and default_controller() == "sincos"
    res = CliRunner().invoke(cli, ["eval", "--preset", "tripod", "--robot", str(ANT), "--duration", "0.3", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["controller"] == "sine"


def test_validate_of_a_preset_on_an_imported_robot_needs_no_controller(tmp_path):
    if not ANT.is_file():
        pytest.skip("ant.xml is not installed")
    from gaitlab.cli import cli

    out = tmp_path / "report"
    res = CliRunner().invoke(cli, ["validate", "--preset", "tripod", "--robot", str(ANT), "--backends", "mujoco",
                                   "--seeds", "1", "--duration", "0.3", "--no-sweeps", "--no-clip", "--quiet",
                                   "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "sine-tripod" in (out / "report.md").read_text()
