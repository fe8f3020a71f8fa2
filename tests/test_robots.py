"""Robots other than the hexapod (issue 15): the parametric quadruped and octopod, sizes from the command line,
gaits, scenarios and measures for any number of legs, and models imported from MJCF / URDF files that ship
in installed packages (pybullet_data's Unitree A1, Gymnasium's ant), on both engines."""

from __future__ import annotations

import json
import math
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gaitlab.api.errors import ConfigError
from gaitlab.api.robot import mirror_legs
from gaitlab.controllers.gaits import gait_phases
from gaitlab.engine.robots import build_robot, parse_robot
from gaitlab.robots import hexapod, octopod, quadruped

DATA = Path(sysconfig.get_paths()["purelib"])
A1 = DATA / "pybullet_data" / "a1" / "a1.urdf"
ANT = DATA / "gymnasium" / "envs" / "mujoco" / "assets" / "ant.xml"
A1_POSE = ":pose=[0,0.8,-1.6]"
needs_a1 = pytest.mark.skipif(not A1.is_file(), reason="pybullet_data's a1.urdf is not installed")
needs_ant = pytest.mark.skipif(not ANT.is_file(), reason="gymnasium's MuJoCo assets are not installed")


# ------------------------------------------------------------------------------------------ parametric
@pytest.mark.parametrize("make, names", [
    (quadruped, ("FR", "RR", "RL", "FL")),
    (octopod, ("R1", "R2", "R3", "R4", "L4", "L3", "L2", "L1")),
    (hexapod, ("FR", "MR", "RR", "RL", "ML", "FL")),
])
def test_leg_layouts_and_alternating_groups(make, names):
    robot = make()
    assert robot.leg_names == names and robot.n_joints == 3 * len(names)
    mounts = np.array([leg.mount for leg in robot.legs])
    # mirror symmetric: leg i and leg L-1-i are mirror images (around-the-body numbering)
    assert np.allclose(mounts[::-1] * [1, -1, 1], mounts)
    assert mirror_legs(robot) == list(range(len(names)))[::-1]
    phi = gait_phases(robot, "tripod")
    group = np.isclose(np.cos(phi), -1.0)  # True: half a cycle behind leg 0
    assert list(group) == [i % 2 == 1 for i in range(len(names))]  # the even/odd groups of 'poses'
    # contralateral pairs and neighbours on a side step in antiphase
    for i in range(len(names) // 2):
        assert group[i] != group[len(names) - 1 - i]
    wave = gait_phases(robot, "wave")
    assert len(set(np.round(wave, 9))) == len(names)  # one leg at a time


def test_robot_options_and_their_errors():
    assert build_robot("hexapod") == hexapod()
    r = build_robot("quadruped:tibia=0.1,mass=3.0,kp=5")
    assert r.legs[2].tibia.length == 0.1 and math.isclose(r.total_mass, 3.0) and r.legs[0].servos[1].kp == 5
    assert parse_robot("/x/ant.xml:kp=50") == ("imported", {"path": "/x/ant.xml", "kp": 50})
    for bad, msg in (("octopod:tibia=-1", "'tibia' must be a positive number"),
                     ("octopod:size=2", "unknown option 'size'"), ("hexapod:foo=1", "unknown option"),
                     ("spider", "unknown robot 'spider'"), ("/nowhere/robot.urdf", "does not exist")):
        with pytest.raises(ConfigError, match=msg) as exc:
            build_robot(bad)
        assert "\n" not in str(exc.value)


def test_scenarios_follow_the_legs(capsys):
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.scenarios import check_scenario, get_scenario

    reg = get_registry()
    oct_ = octopod()
    damage = build_defects(list(get_scenario("leg-loss:R2+L3").defects), oct_, reg)
    assert list(damage.robot.present) == [True, False, True, True, True, False, True, True]
    check_scenario("S1", quadruped())  # FR exists on the quadruped
    with pytest.raises(ConfigError, match=r"scenario 'S2' .* names leg\(s\) MR, ML, which robot 'quadruped'"):
        check_scenario("S2", quadruped())
    from gaitlab.cli import main

    assert main(["run", "--robot", "octopod", "--scenario", "study-heavy", "--generations", "1"]) == 2
    err = capsys.readouterr().err
    assert "names leg(s) MR, RL, FR, which robot 'octopod'" in err and err.count("\n") == 1


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_small_runs_on_the_octopod_with_per_leg_measures(tmp_path, engine):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run
    from gaitlab.runs.store import RunStore

    cfg = RunConfig(robot="octopod", backend=engine, generations=2, duration=0.5, scenario="leg-loss:R1",
                    optimizer_config={"pop_size": 4}, measures=("duty-factor",), executor="serial")
    res = start_run(cfg, out=tmp_path / "r")
    rows = RunStore(res.path).read_evaluations()
    assert len(rows) == 8 and np.isfinite(res.best_score)
    assert rows[0]["measure_labels"] == [f"duty.{n}" for n in octopod().leg_names]
    assert all(r["measures"][0] == 0.0 for r in rows)  # R1 removed: never on the floor


# -------------------------------------------------------------------------------------------- imported
def _urdf_mass(path: Path) -> float:
    return sum(float(m.get("value")) for m in ET.parse(path).getroot().iter("mass"))


@needs_a1
def test_import_a1_urdf():
    from gaitlab.robots.imported import import_robot

    r = import_robot(str(A1), pose=[0, 0.8, -1.6])
    assert r.leg_names == ("FR", "RR", "RL", "FL") and r.format == "urdf" and r.base == "trunk"
    assert [len(leg.joints) for leg in r.legs] == [3, 3, 3, 3] and r.legs[0].foot == "FR_toe"
    assert math.isclose(r.mass, _urdf_mass(A1), rel_tol=1e-9)
    limits = {j.get("name"): j.find("limit") for j in ET.parse(A1).getroot().iter("joint") if j.find("limit") is not None}
    for j in r.joints:
        lim = limits[j.file_name]
        assert j.limits == (float(lim.get("lower")), float(lim.get("upper")))
        assert j.torque_limit == float(lim.get("effort")) and j.servo_source == "URDF effort"
    assert np.allclose(r.initial_joint_angles(), np.tile([0, 0.8, -1.6], 4))


@needs_a1
def test_leg_map_and_defects_on_imported_robots(tmp_path):
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.registry import get_registry

    legmap = tmp_path / "legs.toml"
    legmap.write_text('[legs]\nleft = ["FL_hip_joint", "FL_upper_joint", "FL_lower_joint"]\n'
                      'right = ["FR_hip_joint", "FR_upper_joint"]\n[feet]\nright = "FR_lower"\n')
    r = build_robot(f"{A1}:legs={json.dumps(str(legmap))}")
    assert r.leg_names == ("left", "right") and [leg.foot for leg in r.legs] == ["FL_toe", "FR_lower"]
    assert len(r.joints) == 5 and {n for n, _ in r.rigid} >= {"RR_hip_joint", "FR_lower_joint"}
    with pytest.raises(ConfigError, match="defect 'remove-leg' edits the parametric robot description"):
        build_defects([{"name": "remove-leg", "leg": "left"}], r, get_registry())
    assert build_defects([{"name": "noise", "std": 0.01}], r, get_registry()).robot is r
    legmap.write_text('[legs]\nFR = ["no_such_joint"]\n')
    with pytest.raises(ConfigError, match="no joint 'no_such_joint'"):
        build_robot(f"{A1}:legs={json.dumps(str(legmap))}")


@needs_a1
def test_a1_on_both_engines_same_model_and_a_short_evolution(tmp_path):
    from gaitlab.engine.episode import make_backend
    from gaitlab.engine.registry import get_registry
    from gaitlab.reports.validation.report import model_summary
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    robot = build_robot(f"{A1}{A1_POSE}")
    summary = {}
    for engine in ("mujoco", "pybullet"):
        with make_backend(get_registry(), engine) as be:
            summary[engine] = model_summary(be, robot)
    m, p = summary["mujoco"], summary["pybullet"]
    assert math.isclose(m["mass_kg"], _urdf_mass(A1), rel_tol=1e-6) and math.isclose(p["mass_kg"], m["mass_kg"], rel_tol=1e-6)
    assert m["joints"] == p["joints"] == 12
    assert 0.2 < m["standing_height_m"] and abs(m["standing_height_m"] - p["standing_height_m"]) < 0.01
    for engine in ("mujoco", "pybullet"):
        cfg = RunConfig(robot=f"{A1}{A1_POSE}", controller="sine", backend=engine, generations=2, duration=0.5,
                        optimizer_config={"init": "random", "pop_size": 4}, executor="serial")
        res = start_run(cfg, out=tmp_path / engine)
        assert np.isfinite(res.best_score) and res.evaluations == 8


@needs_ant
def test_ant_mjcf_on_mujoco_and_approximated_on_pybullet(tmp_path):
    from gaitlab.engine.episode import make_backend
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    ant = build_robot(str(ANT))
    assert ant.leg_names == ("FR", "RR", "RL", "FL") and ant.n_joints == 8 and ant.format == "mjcf"
    hips = [j for j in ant.joints if "hip" in j.file_name]
    assert all(np.allclose(j.limits, np.radians([-30, 30])) for j in hips)  # degrees in the file
    assert all(j.servo_source == "file motor" and j.torque_limit == 150.0 for j in ant.joints)  # gear 150
    with make_backend(get_registry(), "pybullet") as be:  # loaded, its armature approximated
        assert any("armature approximated" in n for n in be.model_approximations(be.build(ant)))
    res = start_run(RunConfig(robot=str(ANT), controller="sine", generations=2, duration=0.5,
                              optimizer_config={"init": "random", "pop_size": 4}), out=tmp_path / "r")
    assert np.isfinite(res.best_score)
    with pytest.raises(ConfigError, match="controller 'sincos' drives parametric legs of three joints"):
        start_run(RunConfig(robot=str(ANT), generations=1), out=tmp_path / "s")


@needs_a1
def test_inspect_command(capsys):
    from gaitlab.cli import cli, main

    res = CliRunner().invoke(cli, ["robot", "inspect", str(A1), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["n_legs"] == 4 and data["n_joints"] == 12 and data["legs"][0]["foot"] == "FR_toe"
    assert data["legs"][0]["joints"][0]["servo"] == "URDF effort"
    assert main(["inspect", str(DATA / "pybullet_data" / "quadruped" / "minitaur.urdf")]) == 2
    err = capsys.readouterr().err
    assert "no legs found" in err and "leg map" in err and err.count("\n") == 1
    res = CliRunner().invoke(cli, ["inspect", "octopod"])
    assert res.exit_code == 0 and "8 legs, 24 joints" in res.output


def test_a_leg_without_a_mirror_image_is_named():
    from dataclasses import replace

    from gaitlab.controllers.sincos import SinCosController

    robot = hexapod()
    legs = list(robot.legs)
    legs[5] = replace(legs[5], mount=(0.12, 0.06, 0.0))  # FL moved forward: FR and FL lose their images
    lopsided = replace(robot, legs=tuple(legs))
    assert mirror_legs(lopsided) == [None, 4, 3, 2, 1, None]
    with pytest.raises(ConfigError, match="mirror image of leg FL"):
        SinCosController(lopsided, {"symmetry": "mirror"})
