"""The distance fitness's terms: heading error, tilt, lateral drift, foot-contact share, with CLI weights."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.api.config import build_config
from gaitlab.api.errors import ConfigError
from gaitlab.api.types import Rollout
from gaitlab.engine.metrics import score_distance
from gaitlab.fitnesses.distance import DistanceConfig, DistanceFitness
from gaitlab.fitnesses.terms import (
    contact_share,
    final_heading_error,
    lateral_drift,
    term_values,
    tilt_rms,
    yaw_error,
)


def quat_z(angle):
    """Quaternion (w, x, y, z) of a rotation by ``angle`` [rad] about world z."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def quat_x(angle):
    return np.array([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0])


def rollout(quats, xy_end=(1.0, 0.0), contact=None):
    """A (1, T) Rollout whose body moves in a straight line from (0, 0) to ``xy_end`` with the given
    orientations (T, 4); feet touching as ``contact`` (T, 6)."""
    quats = np.asarray(quats, dtype=float)
    t_n = len(quats)
    u = np.linspace(1.0 / t_n, 1.0, t_n)
    pos = np.stack([u * xy_end[0], u * xy_end[1], np.full(t_n, 0.1)], axis=-1)[None]
    z = np.zeros((1, t_n, 18))
    feet = np.zeros((1, t_n, 6, 3))
    c = np.zeros((1, t_n, 6), dtype=bool) if contact is None else np.asarray(contact, dtype=bool)[None]
    return Rollout(t=0.01 * np.arange(1, t_n + 1), base_pos=pos, base_quat=quats[None], base_start=np.array([[0, 0, 0.1]]),
                   joint_pos=z, joint_vel=z, joint_torque=z, foot_pos=feet, foot_vel=feet, foot_contact=c,
                   unstable=np.zeros(1, dtype=bool))


def test_terms_measure_what_they_say():
    # a body that turns steadily to 0.4 rad: RMS yaw of a linear ramp is 0.4 / sqrt(3) (for many samples)
    yaw = np.linspace(0.0, 0.4, 2001)
    ro = rollout([quat_z(a) for a in yaw], xy_end=(1.0, -0.3))
    assert yaw_error(ro)[0] == pytest.approx(0.4 / np.sqrt(3), rel=1e-3)
    assert final_heading_error(ro)[0] == pytest.approx(0.4)
    assert tilt_rms(ro)[0] == pytest.approx(0.0, abs=1e-7)  # turning about z does not tilt
    assert lateral_drift(ro)[0] == pytest.approx(0.3)
    # rocking +-0.2 rad about the forward axis: tilt RMS 0.2, no yaw
    ro = rollout([quat_x(0.2 * (-1) ** k) for k in range(100)])
    assert tilt_rms(ro)[0] == pytest.approx(0.2)
    assert yaw_error(ro)[0] == pytest.approx(0.0, abs=1e-9)
    # yaw wraps: a body facing backwards has a heading error of pi, not 2 pi
    assert final_heading_error(rollout([quat_z(np.pi - 1e-6)] * 3))[0] == pytest.approx(np.pi, abs=1e-5)
    contact = np.zeros((10, 6), dtype=bool)
    contact[:, :3] = True  # three of six feet always down
    assert contact_share(rollout([quat_z(0)] * 10, contact=contact))[0] == pytest.approx(0.5)


def test_weights_subtract_their_terms_and_default_is_the_plain_distance():
    ro = rollout([quat_z(a) for a in np.linspace(0, 0.3, 50)], xy_end=(1.2, 0.2),
                 contact=np.ones((50, 6), dtype=bool))
    plain = DistanceFitness()(ro)
    assert np.array_equal(plain, score_distance(ro))  # bit-identical
    assert plain[0] == pytest.approx(1.2)
    terms = term_values(ro)
    w = {"yaw": 0.5, "tilt": 0.2, "drift": 1.0, "contact": 0.1}
    got = DistanceFitness(w)(ro)[0]
    assert got == pytest.approx(1.2 - sum(w[k] * terms[k][0] for k in w))
    assert got < plain[0]
    # a flipped episode still scores flipped_score whatever the terms
    flipped = rollout([quat_x(np.pi * 0.9)] * 5)
    assert DistanceFitness({"yaw": 1.0, "flipped_score": -7.0})(flipped)[0] == -7.0


def test_bad_weights_are_config_errors():
    with pytest.raises(ConfigError, match="yaw weight"):
        build_config(DistanceConfig, {"yaw": -1.0}, "fitness 'distance'")
    with pytest.raises(ConfigError):
        build_config(DistanceConfig, {"heading": 1.0}, "fitness 'distance'")


def test_weights_from_the_command_line(tmp_path):
    from gaitlab.cli import main

    out = tmp_path / "run"
    rc = main(["run", "--fitness", "distance", "--fitness-opt", "yaw=0.5,tilt=0.2", "--generations", "1",
               "--pop-size", "4", "--duration", "0.5", "--seed", "3", "--executor", "serial", "--out", str(out)])
    assert rc == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["config"]["fitness_config"] == {"yaw": 0.5, "tilt": 0.2}
