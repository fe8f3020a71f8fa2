"""The run's score cache: a gait already scored for the same episode length is not played again, and the
run's results are identical to playing every row (issue 16: less physics, the same answers)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.engine.evaluate import EvalResult, Evaluator
from gaitlab.engine.score_cache import ScoreCache
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import start_run


class FakeEvaluate:
    """Scores a row by its sum (+ the duration); records the rows it was asked to play."""

    def __init__(self, variants: bool = False):
        self.calls: list[np.ndarray] = []
        self.variants = variants

    def __call__(self, params, duration, with_rollout=False):
        assert with_rollout is False
        self.calls.append(params.copy())
        s = params.sum(axis=1) + duration
        return EvalResult(scores=s, rollout=None, failures=["flipped" if x < 0 else None for x in s],
                          measures=np.stack([s, 2 * s], axis=1),
                          variant_scores={"a#0": s, "a#1": s + 1} if self.variants else None)


def test_each_unseen_row_is_played_once_and_results_come_back_in_order():
    f, cache = FakeEvaluate(variants=True), ScoreCache(capacity=10)
    x = np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0], [-9.0, 0.0]])
    r1 = cache(f, x, 1.0)
    assert [len(c) for c in f.calls] == [3]  # the repeated row played once
    assert np.array_equal(r1.scores, [4.0, 8.0, 4.0, -8.0]) and r1.failures == [None, None, None, "flipped"]
    assert np.array_equal(r1.measures[:, 1], 2 * r1.scores)
    assert np.array_equal(r1.variant_scores["a#1"], r1.scores + 1)
    r2 = cache(f, np.array([[3.0, 4.0], [5.0, 5.0], [1.0, 2.0]]), 1.0)
    assert len(f.calls) == 2 and np.array_equal(f.calls[1], [[5.0, 5.0]])  # only the new gait
    assert np.array_equal(r2.scores, [8.0, 11.0, 4.0]) and np.array_equal(r2.variant_scores["a#0"], r2.scores)
    assert (cache.played, cache.replayed) == (4, 3)
    cache(f, np.array([[1.0, 2.0]]), 2.0)  # another episode length is another episode
    assert len(f.calls) == 3


def test_the_cache_forgets_its_oldest_rows_and_zero_capacity_keeps_none():
    f, cache = FakeEvaluate(), ScoreCache(capacity=2)
    for v in (1.0, 2.0, 3.0):
        cache(f, np.array([[v]]), 1.0)
    cache(f, np.array([[3.0], [1.0]]), 1.0)  # 3 is kept, 1 was forgotten
    assert np.array_equal(f.calls[-1], [[1.0]])
    f0, none = FakeEvaluate(), ScoreCache(capacity=0)
    none(f0, np.array([[1.0]]), 1.0)
    none(f0, np.array([[1.0]]), 1.0)
    assert len(f0.calls) == 2
    with pytest.raises(ValueError):
        ScoreCache(capacity=-1)


def _records(path):
    evals = [json.loads(x) for x in (path / "evaluations.jsonl").read_text().splitlines()]
    metrics = [{k: v for k, v in json.loads(x).items() if k != "wall_s"}
               for x in (path / "metrics.jsonl").read_text().splitlines()]
    return evals, metrics


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_a_ga_run_with_the_cache_equals_one_without_and_plays_fewer_episodes(tmp_path, monkeypatch, engine):
    played = []
    real = Evaluator.__call__

    def counting(self, params, duration=None, *, with_rollout=True):
        played.append(len(np.atleast_2d(params)))
        return real(self, params, duration, with_rollout=with_rollout)

    monkeypatch.setattr(Evaluator, "__call__", counting)
    base = dict(backend=engine, generations=4, seed=5, duration=1.0, executor="serial",
                optimizer_config={"tmax_jitter": False}, scenario="study-light")
    start_run(RunConfig(**base, score_cache=False), out=tmp_path / "all")
    n_all, played[:] = sum(played), []
    start_run(RunConfig(**base), out=tmp_path / "cached")
    n_cached = sum(played)
    assert n_all == 4 * 8
    assert n_cached < n_all  # the kept half was not played again
    assert _records(tmp_path / "cached") == _records(tmp_path / "all")
