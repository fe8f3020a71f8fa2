"""gaitlab/Walk-v0: Gymnasium's env checker on both engines, rewards that add up to the fitness's score of
the same gait played open loop, registration, and a short training run."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gaitlab.envs  # noqa: F401  (registers gaitlab/Walk-v0)
from gaitlab.api.errors import ConfigError
from gaitlab.engine.episode import EpisodeSpec, build_episode


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("action_type", ["targets", "discrete"])
def test_env_checker_passes_on_both_engines(engine, action_type):
    env = gym.make("gaitlab/Walk-v0", backend=engine, scenario="study-light", action_type=action_type, duration=0.6)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the checker's warnings too
            check_env(env.unwrapped, skip_render_check=True)
        j = env.unwrapped.n_joints
        assert env.observation_space.shape == (3 * j + 6 + 8,)
        assert env.unwrapped.observation_slices["foot_contact"] == slice(3 * j + 8, 3 * j + 14)
    finally:
        env.close()


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_return_is_the_fitness_score_of_the_same_gait_open_loop(engine):
    """A discrete episode's rewards sum to the distance fitness (with terms) of its actions as an 'angles' gait
    evaluated open loop, on a damaged robot (legs removed, a locked joint)."""
    fitness_config = {"yaw": 0.5, "tilt": 0.2, "contact": 0.1}
    env = gym.make("gaitlab/Walk-v0", backend=engine, scenario="study-heavy", action_type="discrete", duration=2.0,
                   fitness_config=fitness_config).unwrapped
    try:
        actions = env.controller.preset("tripod")
        env.reset(seed=0)
        total, k, done = 0.0, 0, False
        while not done:
            _, r, term, trunc, info = env.step(int(actions[k]))
            total += r
            k += 1
            done = term or trunc
        assert k == 10 and not term
        ep = build_episode(EpisodeSpec(controller="angles", backend=engine, duration=2.0, fitness_config=fitness_config,
                                       defects=tuple(env.defects.specs())))
        try:
            score = ep.evaluator(actions[None], 2.0).scores[0]
        finally:
            ep.close()
        assert total == pytest.approx(score, abs=1e-6)
        assert total == pytest.approx(info["score"])
    finally:
        env.close()


def _fresh(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip()


def test_make_with_the_module_prefix_registers_it_in_a_fresh_process():
    """Gymnasium 1.x's convention: 'module:id' imports the module that registers the id, then makes it."""
    code = ("import gymnasium as gym; assert 'gaitlab/Walk-v0' not in gym.registry; "
            "env = gym.make('gaitlab.envs:gaitlab/Walk-v0', duration=0.2); "
            "print(type(env.unwrapped).__name__, env.spec.id); env.close()")
    assert _fresh(code) == "WalkEnv gaitlab/Walk-v0"


def test_import_gaitlab_imports_no_gymnasium_and_installs_no_import_hook():
    code = ("import sys; hooks = list(sys.meta_path); import gaitlab, gaitlab.cli; "
            "print('gymnasium' in sys.modules, sys.meta_path == hooks)")
    assert _fresh(code) == "False True"


def test_the_gymnasium_entry_point_registers_in_its_namespace():
    """Gymnasium 0.29 loads the 'gymnasium.envs' entry points on import: each one's function is called in
    the namespace named by the entry point. The entry point pyproject.toml declares does that here."""
    tomllib = pytest.importorskip("tomllib")
    from pathlib import Path

    from gymnasium.envs import registration

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    ((name, target),) = project["entry-points"]["gymnasium.envs"].items()
    assert (name, target) == ("gaitlab", "gaitlab.envs:register_envs")
    fn = registration.load_env_creator(target)  # 'module:attribute', as the entry point resolves
    spec = registration.registry.pop(gaitlab.envs.ENV_ID)
    try:
        with registration.namespace(name):
            fn()
            fn()  # idempotent: the module's import registered it under 0.29 already
        assert registration.registry[gaitlab.envs.ENV_ID].entry_point == "gaitlab.envs.walk:make_walk_env"
    finally:
        registration.registry[gaitlab.envs.ENV_ID] = spec


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError, match="action_type"):
        gym.make("gaitlab/Walk-v0", action_type="torques")
    with pytest.raises(ConfigError, match="fitness"):
        gym.make("gaitlab/Walk-v0", fitness="slip")
    with pytest.raises(ConfigError, match="multiple"):
        gym.make("gaitlab/Walk-v0", step_time=0.055)


@pytest.mark.slow
def test_hill_climbing_trains_a_few_hundred_steps():
    """A tiny learner on the environment: (1+1) hill climbing over discrete action sequences, 30 episodes of 10
    steps (300 environment steps, 6 s of simulated walking on MuJoCo); it must find a sequence that walks
    forward and better than its first."""
    env = gym.make("gaitlab/Walk-v0", backend="mujoco", action_type="discrete", duration=2.0)
    rng = np.random.default_rng(0)

    def episode(actions):
        env.reset(seed=0)
        total = 0.0
        for a in actions:
            _, r, term, trunc, _ = env.step(int(a))
            total += r
            if term or trunc:
                break
        return total

    try:
        n_actions = env.action_space.n
        best = rng.integers(n_actions, size=10)
        first = best_return = episode(best)
        steps = 10
        for _ in range(29):
            cand = best.copy()
            cand[rng.integers(10, size=2)] = rng.integers(n_actions, size=2)
            r = episode(cand)
            steps += 10
            if r > best_return:
                best, best_return = cand, r
        assert steps == 300
        assert best_return > first + 0.02 and best_return > 0.05  # metres in 2 s
    finally:
        env.close()
