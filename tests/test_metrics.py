"""Gait metrics against hand-made Rollouts with known answers (no engine needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitlab.api.types import Rollout
from gaitlab.engine.metrics import (
    SLIP_SPEED_THRESHOLD,
    G,
    basic_metrics,
    euler_angles,
    mean_slip_distance,
    mechanical_energy,
    slip_distance,
)
from gaitlab.fitnesses.distance import SlipFitness

DT = 0.01
T = 200  # 2 s
L, J = 6, 18
Z0 = 0.134


def quat_rpy(roll, pitch, yaw):
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def make_rollout(base_pos=None, base_quat=None, foot_vel=None, contact=None, torque=None, joint_vel=None,
                 n: int = T) -> Rollout:
    """A one-episode Rollout: standing still, upright, all feet down, unless told otherwise."""
    t = DT * np.arange(1, n + 1)
    if base_pos is None:
        base_pos = np.tile([0.0, 0.0, Z0], (n, 1))
    if base_quat is None:
        base_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return Rollout(
        t=t, base_pos=np.asarray(base_pos, float)[None], base_quat=np.asarray(base_quat, float)[None],
        base_start=np.array([[0.0, 0.0, Z0]]), joint_pos=np.zeros((1, n, J)),
        joint_vel=np.zeros((1, n, J)) if joint_vel is None else np.asarray(joint_vel, float)[None],
        joint_torque=np.zeros((1, n, J)) if torque is None else np.asarray(torque, float)[None],
        foot_pos=np.zeros((1, n, L, 3)),
        foot_vel=np.zeros((1, n, L, 3)) if foot_vel is None else np.asarray(foot_vel, float)[None],
        foot_contact=np.ones((1, n, L), bool) if contact is None else np.asarray(contact, bool)[None],
        unstable=np.zeros(1, bool), engine="hand-made")


def straight(vx=0.2, vy=0.0):
    t = DT * np.arange(1, T + 1)
    return np.stack([vx * t, vy * t, np.full(T, Z0)], axis=1)


def test_keeps_the_basic_keys():
    m = basic_metrics(make_rollout())
    for key in ("distance_m", "lateral_m", "speed_mps", "height_mean_m", "min_up_z", "duty_factor", "flipped",
                "unstable"):
        assert key in m
    assert m["cot"] is None  # no mass given


def test_base_moving_at_a_known_speed():
    m = basic_metrics(make_rollout(base_pos=straight(0.2)))
    assert m["distance_m"] == pytest.approx(0.4)
    assert m["speed_mps"] == pytest.approx(0.2)
    assert m["lateral_m"] == pytest.approx(0.0)
    assert m["displacement_m"] == pytest.approx(0.4)
    assert m["path_length_m"] == pytest.approx(0.4)
    assert m["straightness"] == pytest.approx(1.0)
    assert m["heading_error_deg"] == pytest.approx(0.0)
    assert m["drift_deg"] == pytest.approx(0.0)
    assert m["height_var_m2"] == pytest.approx(0.0, abs=1e-15)
    assert not m["flipped"] and not m["fell"]


def test_lateral_drift_and_direction():
    m = basic_metrics(make_rollout(base_pos=straight(0.3, -0.1)))
    assert m["distance_m"] == pytest.approx(0.6)
    assert m["lateral_m"] == pytest.approx(-0.2)
    assert m["drift_deg"] == pytest.approx(math.degrees(math.atan2(-0.1, 0.3)))
    assert m["displacement_m"] == pytest.approx(math.hypot(0.6, 0.2))


def test_straightness_of_an_l_shaped_path():
    # 1 s along +x at 1 m/s, then 1 s along +y: displacement sqrt(2), path 2 (sampled every 1 s)
    t = DT * np.arange(1, T + 1)
    x = np.minimum(t, 1.0)
    y = np.maximum(t - 1.0, 0.0)
    pos = np.stack([x, y, np.full(T, Z0)], axis=1)
    m = basic_metrics(make_rollout(base_pos=pos))
    assert m["path_length_m"] == pytest.approx(2.0)
    assert m["straightness"] == pytest.approx(math.sqrt(2) / 2)


def test_euler_angles_round_trip():
    rpy = np.array([0.1, -0.2, 2.5])
    assert euler_angles(quat_rpy(*rpy)) == pytest.approx(rpy)


def test_known_yaw_roll_and_pitch():
    yaw = np.linspace(0.0, math.radians(30), T)  # turning left to 30 deg
    roll = np.full(T, math.radians(10))
    pitch = math.radians(5) * np.sin(2 * np.pi * np.arange(T) / T * 4)  # 4 full periods
    quat = np.stack([quat_rpy(r, p, y) for r, p, y in zip(roll, pitch, yaw)])
    m = basic_metrics(make_rollout(base_quat=quat))
    assert m["heading_error_deg"] == pytest.approx(30.0)
    assert m["roll_rms_deg"] == pytest.approx(10.0)
    assert m["roll_max_deg"] == pytest.approx(10.0)
    assert m["pitch_rms_deg"] == pytest.approx(5 / math.sqrt(2), rel=1e-3)
    assert m["pitch_max_deg"] == pytest.approx(5.0, abs=0.02)  # the samples miss the exact peak
    # heading is wrapped: 190 deg reads as -170
    quat = np.tile(quat_rpy(0, 0, math.radians(190)), (T, 1))
    assert basic_metrics(make_rollout(base_quat=quat))["heading_error_deg"] == pytest.approx(-170.0)


def test_known_duty_factor():
    contact = np.zeros((T, L), bool)
    contact[: int(0.6 * T), 0] = True          # leg 0: 60 %
    contact[::2, 1] = True                      # leg 1: 50 %
    contact[:, 2] = True                        # leg 2: always
    m = basic_metrics(make_rollout(contact=contact))
    assert m["duty_factor"] == pytest.approx([0.6, 0.5, 1.0, 0.0, 0.0, 0.0])
    assert m["duty_factor_mean"] == pytest.approx(np.mean([0.6, 0.5, 1.0]))  # legs that touched


def test_foot_sliding_at_a_known_speed():
    vel = np.zeros((T, L, 3))
    contact = np.ones((T, L), bool)
    vel[:, 0] = [0.1, 0.0, 0.0]                 # leg 0 slides at 0.1 m/s all the time
    vel[:, 1] = [0.0, 0.03, 0.5]                # leg 1 creeps at 3 cm/s (vertical speed ignored)
    contact[T // 2:, 2] = False                 # leg 2 grips, then swings fast in the air
    vel[T // 2:, 2] = [0.5, 0.0, 0.0]
    vel[: T // 2, 3] = [0.06, 0.08, 0.0]        # leg 3 slides at 0.1 m/s half its stance
    r = make_rollout(base_pos=straight(0.2), foot_vel=vel, contact=contact)
    m = basic_metrics(r)
    assert m["slip_speed_mps"] == pytest.approx([0.1, 0.03, 0.0, 0.05, 0.0, 0.0])
    assert 0.03 < SLIP_SPEED_THRESHOLD < 0.1
    assert m["slip_share"] == pytest.approx([1.0, 0.0, 0.0, 0.5, 0.0, 0.0])
    assert m["slip_distance_m"] == pytest.approx([0.2, 0.06, 0.0, 0.1, 0.0, 0.0])
    assert slip_distance(r)[0] == pytest.approx(m["slip_distance_m"])
    # pooled over all 5.5 T contact samples (leg 2 touches half the time)
    assert m["slip_speed_mean_mps"] == pytest.approx((0.1 + 0.03 + 0.05) / 5.5)
    assert m["slip_share_mean"] == pytest.approx(1.5 / 5.5)
    # each foot slid on average 0.36 m / 6 legs = 0.06 m while the body went 0.4 m
    assert m["slip_distance_ratio"] == pytest.approx(0.06 / 0.4)
    assert mean_slip_distance(r)[0] == pytest.approx(0.06)


def test_slip_of_legs_that_never_touch_is_left_out():
    contact = np.zeros((T, L), bool)
    contact[:, 0] = True
    vel = np.zeros((T, L, 3))
    vel[:, :, 0] = 0.1
    r = make_rollout(base_pos=straight(0.2), foot_vel=vel, contact=contact)
    assert mean_slip_distance(r)[0] == pytest.approx(0.2)
    assert basic_metrics(r)["slip_distance_ratio"] == pytest.approx(0.5)


def test_known_cost_of_transport():
    torque = np.zeros((T, J))
    jvel = np.zeros((T, J))
    torque[:, 0], jvel[:, 0] = 1.0, 2.0        # 2 W of positive work
    torque[:, 5], jvel[:, 5] = -0.5, 2.0       # 1 W of negative work, counted as spent
    r = make_rollout(base_pos=straight(0.2), torque=torque, joint_vel=jvel)
    assert mechanical_energy(r)[0] == pytest.approx(6.0)  # 3 W x 2 s
    m = basic_metrics(r, mass=2.0)
    assert m["energy_j"] == pytest.approx(6.0)
    assert m["power_mean_w"] == pytest.approx(3.0)
    assert m["cot"] == pytest.approx(6.0 / (2.0 * G * 0.4))
    # a robot that stays put has no cost of transport
    assert basic_metrics(make_rollout(torque=torque, joint_vel=jvel), mass=2.0)["cot"] is None


def test_height_variance_and_falls():
    z = Z0 + 0.01 * np.sin(2 * np.pi * np.arange(T) / T * 5)
    pos = np.stack([np.zeros(T), np.zeros(T), z], axis=1)
    m = basic_metrics(make_rollout(base_pos=pos))
    assert m["height_var_m2"] == pytest.approx(0.01 ** 2 / 2, rel=1e-3)
    assert m["height_std_m"] == pytest.approx(0.01 / math.sqrt(2), rel=1e-3)
    assert not m["fell"]
    low = pos.copy()
    low[T // 2:, 2] = 0.03                     # the body drops to the floor
    m = basic_metrics(make_rollout(base_pos=low))
    assert m["fell"] and not m["flipped"] and m["min_height_m"] == pytest.approx(0.03)
    upside_down = np.tile(quat_rpy(math.pi, 0, 0), (T, 1))
    m = basic_metrics(make_rollout(base_quat=upside_down))
    assert m["flipped"] and m["fell"] and m["min_up_z"] == pytest.approx(-1.0)


def test_slip_fitness():
    vel = np.zeros((T, L, 3))
    vel[:, :, 0] = 0.05
    r = make_rollout(base_pos=straight(0.2), foot_vel=vel)  # each foot slides 0.1 m, body 0.4 m
    assert SlipFitness()(r) == pytest.approx([0.4 - 0.1])
    assert SlipFitness({"weight": 2.0})(r) == pytest.approx([0.4 - 0.2])
    flipped = make_rollout(base_quat=np.tile(quat_rpy(math.pi, 0, 0), (T, 1)))
    assert SlipFitness()(flipped) == pytest.approx([-10.0])


def test_slip_fitness_is_registered():
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    assert registry.get("fitness", "slip") is SlipFitness


def test_top_gaits_keep_the_k_best_distinct(tmp_path):
    from gaitlab.formats.gait import Gait
    from gaitlab.runs.store import RunStore

    store = RunStore(tmp_path)
    made = []

    def gait_of(params, scores, generation, duration=2.0):
        def make(i):
            made.append((generation, i))
            return Gait(controller="sincos", params=params[i], duration=duration, scores={"mujoco": float(scores[i])},
                        source={"generation": generation}).to_json()
        return make

    p = np.arange(12, dtype=float).reshape(4, 3)
    store.update_top_gaits(p, [0.1, 0.4, np.nan, 0.2], "mujoco", gait_of(p, [0.1, 0.4, np.nan, 0.2], 0), k=3)
    (tmp_path / "top_gaits.json").unlink()  # the store keeps the list: it does not read the file back each generation
    # the elite again, with a better score
    store.update_top_gaits(p[:2], [0.1, 0.5], "mujoco", gait_of(p[:2], [0.1, 0.5], 1, 3.0), k=3)
    assert made == [(0, 0), (0, 1), (0, 3), (1, 1)]  # a gait file only for the rows that enter the list
    gaits = store.read_top_gaits()
    assert [g["scores"]["mujoco"] for g in gaits] == [0.5, 0.2, 0.1]
    assert gaits[0]["params"] == [3.0, 4.0, 5.0] and gaits[0]["source"]["generation"] == 1
    assert [g["duration"] for g in gaits] == [3.0, 2.0, 2.0]  # the episode length each score was measured on
