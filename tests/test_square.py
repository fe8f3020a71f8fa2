"""The square controller (Cully et al. 2015's smoothed square waves): the wave against hand-worked values,
the parameter layout, and a map of its gaits on MuJoCo (the generic contract and walking tests of
tests/test_controllers.py cover it as a registered controller)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.controllers.square import HALF_WIDTH, KERNEL, SAMPLES, SquareController, square_waves


def test_the_filter_is_a_normalised_gaussian_of_three_samples():
    assert KERNEL.shape == (2 * HALF_WIDTH + 1,)
    assert KERNEL.sum() == pytest.approx(1.0)
    # exp(-d^2 / 18): one sample off the centre weighs exp(-1/18) of it, three samples exp(-1/2)
    assert KERNEL[HALF_WIDTH + 1] / KERNEL[HALF_WIDTH] == pytest.approx(math.exp(-1 / 18))
    assert KERNEL[HALF_WIDTH - 3] / KERNEL[HALF_WIDTH] == pytest.approx(math.exp(-0.5))


def test_a_square_wave_holds_its_levels_and_crosses_zero_at_its_edges():
    w = square_waves(1.0, 0.0, 0.5)  # high on samples [0, 50), low on [50, 100), smoothed
    assert w.shape == (SAMPLES,)
    np.testing.assert_allclose(w[15:35], 1.0, atol=1e-6)  # more than HALF_WIDTH samples from an edge
    np.testing.assert_allclose(w[65:85], -1.0, atol=1e-6)
    # at an edge the filter averages a symmetric window: half high, half low, less the centre sample's
    # weight (the centre is the first low sample at 50, the last high one at 49)
    assert w[50] == pytest.approx(-KERNEL[HALF_WIDTH])
    assert w[49] == pytest.approx(KERNEL[HALF_WIDTH])
    assert w.mean() == pytest.approx(0.0, abs=1e-12)  # a circular filter keeps the mean: 2 duty - 1


@pytest.mark.parametrize("duty", [0.0, 0.29, 0.5, 0.8, 1.0])
def test_the_duty_sets_the_share_of_the_period_high(duty):
    w = square_waves(0.7, 0.0, duty)
    assert w.mean() == pytest.approx(0.7 * (2 * math.floor(100 * duty + 1e-9) / 100 - 1), abs=1e-12)


def test_the_phase_shifts_the_wave_and_the_amplitude_scales_it():
    base = square_waves(1.0, 0.0, 0.3)
    np.testing.assert_allclose(square_waves(1.0, 0.25, 0.3), np.roll(base, -25), atol=1e-12)
    np.testing.assert_allclose(square_waves(0.4, 0.0, 0.3), 0.4 * base, atol=1e-12)
    batch = square_waves(np.array([[1.0, 0.4]]), np.array([[0.25, 0.0]]), np.array([[0.3, 0.3]]))
    assert batch.shape == (1, 2, SAMPLES)
    np.testing.assert_allclose(batch[0, 1], 0.4 * base, atol=1e-12)


def test_layout_femur_and_tibia_share_a_signal_and_the_period_repeats(robot):
    ctrl = SquareController(robot)
    assert ctrl.space.size == 6 * robot.n_legs == 36
    assert ctrl.space.names[:6] == ("FR.coxa.amp", "FR.coxa.phase", "FR.coxa.duty",
                                    "FR.femur.amp", "FR.femur.phase", "FR.femur.duty")
    params = ctrl.space.sample(np.random.default_rng(0), 3)
    t = 0.01 * np.arange(1, 301)  # 3 s at the control rate
    q = ctrl.trajectory(params, t)  # (3, 300, 18)
    assert q.shape == (3, 300, 18)
    np.testing.assert_array_equal(q[:, :, 1::3], q[:, :, 2::3])  # tibia = femur: the shank stays vertical
    np.testing.assert_allclose(q[:, :100], q[:, 100:200])  # 1 s period
    assert np.all(np.abs(q[:, :, 0::3]) <= math.pi / 8 + 1e-12) and np.all(np.abs(q[:, :, 1::3]) <= math.pi / 4 + 1e-12)
    # leg 1's coxa at t is its wave's sample floor(100 t) mod 100 times pi / 8
    g = params[0, 6:9]
    wave = square_waves(g[0], g[1], g[2]) * math.pi / 8
    np.testing.assert_allclose(q[0, :, 3], wave[np.floor(100 * t + 1e-9).astype(int) % 100])


def test_a_longer_period_and_bad_options(robot):
    slow = SquareController(robot, {"period": 2.0})
    p = slow.preset("tripod")
    t = 0.01 * np.arange(400)
    q = slow.trajectory(p, t)
    np.testing.assert_allclose(q[:200], q[200:])
    assert not np.allclose(q[:100], q[100:200])
    with pytest.raises(ConfigError, match="period"):
        SquareController(robot, {"period": 0.0})
    with pytest.raises(ConfigError, match="coxa_range"):
        SquareController(robot, {"coxa_range": 2.0})


def test_the_tripod_preset_moves_the_two_groups_half_a_period_apart(robot):
    ctrl = SquareController(robot)
    q = ctrl.trajectory(ctrl.preset("tripod"), 0.01 * np.arange(100))  # (100, 18)
    coxa, femur = q[:, 0::3], q[:, 1::3]
    np.testing.assert_allclose(coxa[:, [0, 2, 4]], np.roll(coxa[:, [1, 3, 5]], 50, axis=0), atol=1e-12)
    # each leg's foot is lifted (femur < 0) while its coxa steps forward (the rise of its coxa wave)
    rise = np.argmax(np.diff(coxa, axis=0), axis=0)  # (L,) sample of the steepest forward step
    assert np.all(femur[rise, np.arange(6)] < 0)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_the_tripod_walks_with_the_groups_in_antiphase(engine):
    from gaitlab.engine.episode import EpisodeSpec, build_episode

    pytest.importorskip(engine)
    ep = build_episode(EpisodeSpec(controller="square", backend=engine, duration=5.0))
    try:
        result = ep.evaluator(ep.controller.preset("tripod")[None])
    finally:
        ep.close()
    assert result.scores[0] > 0.8  # [m] in 5 s (measured: 1.16 on MuJoCo, 1.31 on PyBullet)
    contact = result.rollout.foot_contact[0, 100:].astype(float)  # (T, L) after the first second
    a, b = contact[:, [0, 2, 4]].mean(axis=1), contact[:, [1, 3, 5]].mean(axis=1)
    assert np.corrcoef(a, b)[0, 1] < -0.2  # measured: -0.30 on MuJoCo, -0.80 on PyBullet
