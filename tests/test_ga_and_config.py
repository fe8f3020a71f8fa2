"""The study's GA operators and the config validation every component relies on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pytest

from gaitlab.api.config import build_config, parse_kv
from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import OrderError
from gaitlab.controllers.sincos import SinCosController
from gaitlab.optimizers.ga import GeneticAlgorithm


@pytest.fixture
def space(robot):
    return SinCosController(robot).space


def test_sincos_space_is_the_studys(space):
    assert space.size == 126 and space.chromosome == 7
    names = space.names
    assert names[:7] == tuple(f"FR.coxa.{g}" for g in "ABCDEFG")
    pop = space.sample(np.random.default_rng(0), 500)
    a = pop[:, 0]
    assert a.min() >= 0 and a.max() <= 0.5
    assert set(np.unique(pop[:, 1])) == {0.0, 2.0, 4.0, 6.0}  # B
    g_coxa, g_femur = pop[:, 6], pop[:, 13]
    assert g_coxa.min() < -0.5 and g_femur.min() >= 0.0


def test_ga_keeps_the_top_half_and_breeds_the_rest(space):
    ga = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(3))
    pop = ga.ask()
    assert pop.shape == (8, 126)
    scores = np.arange(8, dtype=float)[::-1]  # individual 0 is best
    ga.tell(pop, scores)
    nxt = ga.ask()
    np.testing.assert_array_equal(nxt[:4], pop[:4])  # truncation selection: the top half survives
    parents = pop[:4]
    for child in nxt[4:]:
        # each gene comes from one of the parents, or was redrawn by mutation (about 5 %)
        inherited = np.any(np.isclose(child[None], parents), axis=0)
        assert inherited.mean() > 0.8


def test_single_point_crossover_cuts_each_joint_chromosome_once(space):
    ga = GeneticAlgorithm(space, {"init": "random", "crossover": "single-point", "mutation_rate": 0.0},
                          rng=np.random.default_rng(4))
    a, b = np.zeros(126), np.ones(126)
    for _ in range(20):
        child = ga._crossover(a, b).reshape(18, 7)
        for chrom in child:
            switches = np.count_nonzero(np.diff(chrom))
            assert switches <= 1 and (switches == 0 or chrom[0] == 0.0)


def test_tripod_init_starts_from_the_preset(space, robot):
    tripod = SinCosController(robot).preset("tripod")
    ga = GeneticAlgorithm(space, {"init": "tripod"}, rng=np.random.default_rng(0), initial=tripod)
    pop = ga.ask()
    np.testing.assert_array_equal(pop[0], tripod)
    assert all(np.any(p != tripod) for p in pop[1:])
    assert np.mean(pop[1:] == tripod) > 0.9  # mutants, not random gaits


def test_ga_order_and_config_errors(space):
    ga = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(0))
    with pytest.raises(OrderError):
        ga.tell(np.zeros((8, 126)), np.zeros(8))
    p = ga.ask()
    with pytest.raises(OrderError):
        ga.ask()
    ga.tell(p, np.full(8, np.nan))  # NaN scores are failures, not crashes
    assert ga.evaluations == 8
    for bad, field in [({"pop_size": 6}, "pop_size"), ({"mutation_rate": 1.5}, "mutation_rate"),
                       ({"crossover": "triple"}, "crossover"), ({"pop": 8}, "unknown option 'pop'")]:
        with pytest.raises(ConfigError, match=field):
            GeneticAlgorithm(space, bad)
    with pytest.raises(ConfigError, match="tripod"):
        GeneticAlgorithm(space, {"init": "tripod"})


def test_ga_state_round_trip_continues_exactly(space):
    def run(ga, gens, rng_scores):
        out = []
        for _ in range(gens):
            p = ga.ask()
            ga.tell(p, rng_scores.normal(size=len(p)))
            out.append(p)
        return out

    a = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(9))
    run(a, 3, np.random.default_rng(1))
    state = a.state_dict()
    b = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(12345))
    b.load_state_dict(state)
    sa, sb = np.random.default_rng(2), np.random.default_rng(2)
    for pa, pb in zip(run(a, 3, sa), run(b, 3, sb)):
        np.testing.assert_array_equal(pa, pb)
    assert a.best_score == b.best_score


@dataclass(frozen=True)
class Demo:
    rate: float = 0.1
    n: int = 3
    mode: Literal["a", "b"] = "a"
    flag: bool = False
    sizes: tuple[float, ...] = (1.0,)


def test_build_config_checks_keys_and_types():
    assert build_config(Demo, {"rate": 1, "sizes": [1, 2]}, "x") == Demo(rate=1.0, sizes=(1.0, 2.0))
    for bad, msg in [({"rte": 1}, "unknown option 'rte'"), ({"n": 1.5}, "expected an integer"),
                     ({"n": True}, "expected an integer"), ({"rate": "fast"}, "expected a number"),
                     ({"rate": float("nan")}, "finite"), ({"mode": "c"}, "not one of"),
                     ({"flag": 1}, "true or false"), ({"sizes": 3}, "expected a list")]:
        with pytest.raises(ConfigError, match=msg):
            build_config(Demo, bad, "demo")
    with pytest.raises(ConfigError, match="expected a mapping"):
        build_config(Demo, [1, 2], "demo")


def test_parse_kv():
    assert parse_kv("rate=0.1,init=random,elite=true,n=3", "o") == {"rate": 0.1, "init": "random", "elite": True, "n": 3}
    with pytest.raises(ConfigError, match="key=value"):
        parse_kv("rate", "o")


def test_tmax_is_jittered_every_other_generation(space):
    ga = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(0))
    durations = []
    for _ in range(8):
        p = ga.ask()
        durations.append(ga.episode_duration(10.0))
        ga.tell(p, np.random.default_rng(len(durations)).normal(size=8))
    even, odd = durations[0::2], durations[1::2]
    assert even == [10.0] * 4
    assert all(9.0 <= d <= 12.0 for d in odd) and len(set(odd)) == 4
    off = GeneticAlgorithm(space, {"init": "random", "tmax_jitter": False}, rng=np.random.default_rng(0))
    off.ask()
    off.tell(np.zeros((8, 126)) + space.low, np.zeros(8))
    off.ask()
    assert off.episode_duration(10.0) == 10.0


def test_tournament_elitism_and_gaussian_mutation(space):
    ga = GeneticAlgorithm(space, {"init": "random", "selection": "tournament", "elite": 2, "mutation": "gaussian",
                                  "mutation_rate": 1.0, "mutation_sigma": 0.01}, rng=np.random.default_rng(5))
    pop = ga.ask()
    ga.tell(pop, np.arange(8.0))
    nxt = ga.ask()
    np.testing.assert_array_equal(nxt[:2], pop[[7, 6]])  # the two best survive unchanged
    assert np.all(nxt >= space.low) and np.all(nxt <= space.high)
    # gaussian mutation with a small sigma keeps children close to some parent mix
    width = space.high - space.low
    assert np.all(np.abs(nxt[2:] - np.clip(nxt[2:], pop.min(0) - 0.05 * width, pop.max(0) + 0.05 * width)) < 1e-9)


def test_score_limit_stops_the_search(space):
    ga = GeneticAlgorithm(space, {"init": "random", "score_limit": 1.0}, rng=np.random.default_rng(0))
    p = ga.ask()
    ga.tell(p, np.full(8, 0.5))
    assert ga.stop() == {}
    p = ga.ask()
    ga.tell(p, np.full(8, 1.2))
    assert ga.stop() == {"score_limit": True}


def test_jittered_generations_do_not_set_the_best(space):
    ga = GeneticAlgorithm(space, {"init": "random"}, rng=np.random.default_rng(0))
    p = ga.ask()
    assert ga.episode_duration(10.0) == 10.0
    ga.tell(p, np.full(8, 1.0))
    p = ga.ask()
    assert ga.episode_duration(10.0) != 10.0  # generation 1 is jittered
    ga.tell(p, np.full(8, 5.0))  # longer episodes, larger distances: not comparable
    assert ga.best_score == 1.0
    p = ga.ask()
    assert ga.episode_duration(10.0) == 10.0
    ga.tell(p, np.full(8, 2.0))
    assert ga.best_score == 2.0
