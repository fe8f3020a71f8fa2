"""Controllers: the contract on every registered controller, presets that walk on both engines,
tripod foot contacts, and CPG phase locking."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.controllers.gaits import gait_phases, wrap_angle
from gaitlab.engine.evaluate import Evaluator
from gaitlab.engine.registry import get_registry
from gaitlab.fitnesses.distance import DistanceFitness
from gaitlab.testing import check_controller

REGISTRY = get_registry()
CONTROLLERS = REGISTRY.names("controller")
ENGINES = ("mujoco", "pybullet")
MIN_DISTANCE = 0.5  # [m] in 10 s
DURATION = 10.0  # [s]
TRIPOD_DURATION = 5.0  # [s]: the contact pattern after the first second holds several gait cycles


def make(name: str, robot, config=None):
    return REGISTRY.get("controller", name)(robot, config)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_contract(name, robot):
    check_controller(make(name, robot))


def test_check_controller_catches_a_broken_controller(robot):
    from gaitlab.controllers.sine import SineController

    class Wrong(SineController):
        name = "wrong"

        def _trajectory(self, params, t):
            return super()._trajectory(params, t)[:, :-1]

    with pytest.raises(AssertionError, match="'wrong'.*shape"):
        check_controller(Wrong(robot))

    class BadPreset(SineController):
        name = "bad-preset"

        def presets(self):
            p = self.tripod()
            p[1] = 99.0  # leg0.coxa.B above its bound
            return {"tripod": p, "short": p[:-1]}

    with pytest.raises(AssertionError, match="'bad-preset'.*preset 'tripod'.*outside its bounds"):
        check_controller(BadPreset(robot))

    class Noisy(SineController):
        name = "noisy"

        def _trajectory(self, params, t):
            out = super()._trajectory(params, t)
            return out + 1e-3 * np.random.default_rng().standard_normal(out.shape)

    with pytest.raises(AssertionError, match="'noisy'.*deterministic"):
        check_controller(Noisy(robot))


def play_presets(request, robot, choose, duration):
    """{(engine, controller): (preset names, EvalResult)}: the presets ``choose(name, presets)`` picks of every
    controller, one batched call per engine and controller (the session's backends, from conftest)."""
    out = {}
    for engine in ENGINES:
        pytest.importorskip(engine)
        backend = request.getfixturevalue(f"{engine}_backend")
        model = backend.build(robot)
        for name in CONTROLLERS:
            ctrl = make(name, robot)
            presets = choose(name, ctrl.presets())
            if not presets:
                continue
            ev = Evaluator(backend, model, ctrl, DistanceFitness(), duration=duration)
            out[engine, name] = (list(presets), ev(np.stack(list(presets.values()))))
    return out


@pytest.fixture(scope="module")
def rollouts(request, robot):
    """Every preset of every controller, 10 s."""
    return play_presets(request, robot, lambda name, presets: presets, DURATION)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_presets_walk_forward(rollouts, engine, name):
    if (engine, name) not in rollouts:
        pytest.skip(f"{name} has no presets")
    names, result = rollouts[engine, name]
    for i, preset in enumerate(names):
        assert not result.rollout.flipped[i], f"{name}.{preset} flipped on {engine}"
        assert not result.rollout.unstable[i], f"{name}.{preset} diverged on {engine}"
        assert result.scores[i] >= MIN_DISTANCE, (
            f"{name}.{preset} walked {result.scores[i]:.3f} m on {engine} in {DURATION} s, "
            f"expected >= {MIN_DISTANCE} m")


@pytest.fixture(scope="module")
def tripods(request, robot):
    """The tripod preset of every controller that has one (not ``square``, whose steps are impacts that bounce
    the feet: tests/test_square.py checks its own tripod), 5 s."""
    return play_presets(request, robot, lambda name, presets: {k: v for k, v in presets.items()
                                                               if k == "tripod" and name != "square"},
                        TRIPOD_DURATION)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_tripod_alternates(tripods, engine, name):
    """In steady state the two tripods {0, 2, 4} and {1, 3, 5} take turns on the floor."""
    if name == "square":
        pytest.skip("square's tripod lands its steps as impacts (tests/test_square.py)")
    if (engine, name) not in tripods:
        pytest.skip(f"{name} has no tripod preset")
    contact = tripods[engine, name][1].rollout.foot_contact[0].astype(float)  # (T, L)
    steady = contact[contact.shape[0] // 5:]  # skip the first fifth
    share_a = steady[:, [0, 2, 4]].mean(axis=1)
    share_b = steady[:, [1, 3, 5]].mean(axis=1)
    corr = np.corrcoef(share_a, share_b)[0, 1]
    assert corr < -0.6, f"{name}.tripod on {engine}: tripod contact shares correlate at {corr:.2f}"
    # each tripod carries the body alone for a good part of the cycle, and then the other is mostly up
    for down, up, label in ((share_a, share_b, "{0, 2, 4}"), (share_b, share_a, "{1, 3, 5}")):
        full = down == 1
        assert full.mean() > 0.25, f"{name}.tripod on {engine}: tripod {label} fully down {full.mean():.0%} of the time"
        assert up[full].mean() < 0.3, (
            f"{name}.tripod on {engine}: while tripod {label} is down, {up[full].mean():.0%} of the other's feet touch")


# ------------------------------------------------------------------------------------------ CPG
@pytest.mark.parametrize("gait", ["tripod", "ripple", "wave"])
def test_cpg_locks_to_the_preset_biases(robot, gait):
    ctrl = make("cpg", robot)
    params = np.tile(ctrl.presets()[gait], (5, 1))
    phi0 = np.random.default_rng(7).uniform(0, 2 * np.pi, size=(5, robot.n_legs))
    t = 0.01 * np.arange(1000)
    phi = ctrl.phases(params, t, phi0)  # (5, T, L)
    assert phi.shape == (5, t.size, robot.n_legs)
    np.testing.assert_allclose(phi[:, 0], phi0, atol=1e-12)
    bias = gait_phases(robot, gait)
    diff = wrap_angle(phi[:, -100:] - phi[:, -100:, :1] - bias)  # the last second
    assert np.abs(diff).max() < 0.1, f"cpg.{gait}: phase error {np.abs(diff).max():.3f} rad after 9 s"
    # the oscillators still run at the intrinsic frequency
    omega = ctrl.unpack(params)["omega"][0]
    rate = (phi[:, -1] - phi[:, -101]) / 1.0
    np.testing.assert_allclose(rate, omega, rtol=1e-3)


def test_cpg_walks_from_random_phases(robot, mujoco_backend):
    """The locked gait emerges on the robot too: the tripod started from random phases still walks."""
    model = mujoco_backend.build(robot)
    rng = np.random.default_rng(3)
    for _ in range(2):
        ctrl = make("cpg", robot, {"initial_phases": tuple(rng.uniform(0, 2 * np.pi, robot.n_legs))})
        result = Evaluator(mujoco_backend, model, ctrl, DistanceFitness(), duration=DURATION)(ctrl.tripod())
        assert result.scores[0] >= MIN_DISTANCE, f"cpg.tripod from {ctrl.config.initial_phases}: {result.scores[0]:.3f} m"


def test_cpg_initial_phases_from_config(robot):
    ctrl = make("cpg", robot, {"initial_phases": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]})
    phi = ctrl.phases(ctrl.tripod(), np.array([0.0, 0.5]))
    np.testing.assert_allclose(phi[0], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    # by default the network starts locked at the biases, where the tripod's joints match sincos's
    default = make("cpg", robot)
    np.testing.assert_allclose(default.phases(default.tripod(), np.zeros(1))[0], gait_phases(robot, "tripod"))
    t = 0.01 * np.arange(300)
    sincos = make("sincos", robot)
    np.testing.assert_allclose(default.trajectory(default.tripod(), t), sincos.trajectory(sincos.tripod(), t),
                               atol=1e-9)
    with pytest.raises(ConfigError, match="initial_phases"):
        make("cpg", robot, {"initial_phases": [0.0, 1.0]})
    with pytest.raises(ValueError, match=">= 0"):
        default.phases(default.tripod(), np.array([-0.1, 0.0]))


def test_gait_phase_patterns(robot):
    pi = np.pi
    np.testing.assert_allclose(gait_phases(robot, "tripod"), [0, pi, 0, pi, 0, pi])
    # ripple and wave: on each side the rear leg leads the middle leg, which leads the front leg
    for gait, lag in (("ripple", 2 * pi / 3), ("wave", 2 * pi / 6)):
        phi = gait_phases(robot, gait)
        for rear, mid, front in ((2, 1, 0), (3, 4, 5)):
            np.testing.assert_allclose(wrap_angle(phi[rear] - phi[mid]), lag, atol=1e-12)
            np.testing.assert_allclose(wrap_angle(phi[mid] - phi[front]), lag, atol=1e-12)
