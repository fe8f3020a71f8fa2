"""Tabular Q-learning: the study's FrozenLake result, the update rule, exploration and resume."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gaitlab.api.errors import ConfigError  # noqa: E402
from gaitlab.formats.plaindata import roundtrip  # noqa: E402
from gaitlab.optimizers.qlearning import TabularQLearning  # noqa: E402

SEEDS = (0, 1, 2)


def frozen_lake():
    return gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)


@pytest.mark.slow
def test_frozenlake_success_rate():
    """10,000 episodes per seed; success over the last 1,000 >= 0.65 on average (the study: 0.71)."""
    rates = []
    for seed in SEEDS:
        env = frozen_lake()
        agent = TabularQLearning.for_env(env, rng=seed)
        returns = agent.train(env, 10_000, seed=seed)
        env.close()
        assert returns.shape == (10_000,)
        rates.append(float(returns[-1000:].mean()))
    assert np.mean(rates) >= 0.65, f"success rates over the last 1000 episodes per seed: {rates}"


class Chain(gym.Env):
    """s=10 -> s=11 (reward 0) -> s=12 terminal (reward 1), whatever the action; Discrete offsets."""

    observation_space = gym.spaces.Discrete(3, start=10)
    action_space = gym.spaces.Discrete(2, start=-1)

    def __init__(self, truncate: bool = False):
        self.truncate = truncate
        self.s = 10

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = 10
        return self.s, {}

    def step(self, action):
        assert action in (-1, 0)
        self.s += 1
        if self.s == 11:
            return self.s, 0.0, False, self.truncate, {}
        return self.s, 1.0, True, False, {}


def test_update_rule_and_bootstrap():
    agent = TabularQLearning(3, 2, {"alpha": 0.5, "gamma": 0.9}, rng=0)
    agent.q[2] = 5.0  # the terminal state must bootstrap 0, never its table row
    agent.train(Chain(), 1)
    assert sorted(agent.q[1]) == [0.0, 0.5]  # 0.5 * (1 + 0) + 0.5 * 0: no bootstrap from Q[terminal] = 5
    assert np.all(agent.q[0] == 0.0)  # 0.5 * (0 + 0.9 * max Q[1] = 0), before Q[1] was updated
    agent.train(Chain(), 1)
    assert np.isclose(agent.q[0].max(), 0.5 * 0.9 * 0.5)
    # a truncated (time-limited) step still bootstraps from Q[s']
    agent = TabularQLearning(3, 2, {"alpha": 1.0, "gamma": 0.9}, rng=0)
    agent.q[1] = 2.0
    returns = agent.train(Chain(truncate=True), 1)
    assert returns.tolist() == [0.0] and np.isclose(agent.q[0].max(), 0.9 * 2.0)
    assert agent.greedy_policy().shape == (3,)


def test_epsilon_schedule_and_ties():
    agent = TabularQLearning(4, 4, rng=0)
    assert agent.epsilon() == 1.0
    assert math.isclose(agent.epsilon(1000), 0.01 + 0.99 * math.exp(-1.0))
    actions = {agent.act(0) for _ in range(200)}  # an all-zero row: every action is a greedy tie
    assert actions == {0, 1, 2, 3}
    agent.q[0, 2] = 1.0
    assert {agent.act(0) for _ in range(50)} == {2}


def test_state_round_trip_continues_exactly():
    env = frozen_lake()
    agent = TabularQLearning.for_env(env, rng=7)
    agent.train(env, 200)
    state = roundtrip(agent.state_dict())
    expected = agent.train(env, 200)  # env seed drawn from the agent's RNG: reproducible from its state
    fresh = TabularQLearning.for_env(frozen_lake(), rng=99)
    fresh.load_state_dict(state)
    assert fresh.episodes == 200
    got = fresh.train(frozen_lake(), 200)
    assert np.array_equal(got, expected) and np.array_equal(fresh.q, agent.q)
    assert agent.episodes == fresh.episodes == 400


def test_rejects_bad_envs_and_configs():
    with pytest.raises(ConfigError, match="Discrete observation"):
        TabularQLearning.for_env(gym.make("CartPole-v1"))
    agent = TabularQLearning(5, 4)
    with pytest.raises(ConfigError, match="states"):
        agent.train(frozen_lake(), 1)
    for bad in ({"alpha": 0.0}, {"gamma": 1.5}, {"epsilon_min": -0.1}, {"epsilon_decay": -1.0}, {"beta": 1}):
        with pytest.raises(ConfigError):
            TabularQLearning(2, 2, bad)
