"""Replay of gaits already scored in a run: the same gait and episode length are not played twice.

An episode is deterministic: the same parameters played for the same length on the same robot, defects
and engine give the same Rollout, whatever the batch it is played in or the number of workers (tested in
tests/test_executors.py). Optimizers ask for gaits they have scored before: the study's GA keeps the top
half of its population and scores it again each generation, a GA child can equal its parent, and
``map-ga`` screens elites it may ask for again. :class:`ScoreCache` plays only the rows of a batch that the
run has not seen (once each, even when a batch repeats a row) and fills in the others from what the run
recorded: score, failure reason, behaviour measures and per-variant scores. Results are identical to
playing every row (tests/test_score_cache.py); only the physics time goes.

The cache lives in the run's process for one session of the run (a resumed run starts it empty, so it
plays the survivors once more and gets the same scores) and holds the newest ``capacity`` rows.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from gaitlab.engine.evaluate import EvalResult

#: Rows a run's cache holds by default (the newest): many generations of the study's population.
DEFAULT_CAPACITY = 4096


class ScoreCache:
    """Per-row results of the gaits a run has scored, keyed by (parameters, episode length)."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY):
        if capacity < 0:
            raise ValueError(f"capacity must be >= 0, got {capacity}")
        self.capacity = capacity
        self.rows: OrderedDict[bytes, tuple] = OrderedDict()
        self.played = 0  # episodes evaluated through this cache
        self.replayed = 0  # rows answered from it

    @staticmethod
    def key(row: np.ndarray, duration: float | None) -> bytes:
        """The identity of one episode: the exact bytes of its (P,) float64 parameters and its length."""
        return np.ascontiguousarray(row, dtype=np.float64).tobytes() + repr(duration).encode()

    def __call__(self, evaluate: Callable[..., EvalResult], params: np.ndarray, duration: float | None) -> EvalResult:
        """``evaluate(params, duration, with_rollout=False)`` for (B, P) ``params``, playing each unseen row once."""
        params = np.atleast_2d(np.asarray(params, dtype=float))
        keys = [self.key(r, duration) for r in params]
        todo: dict[bytes, int] = {}  # unseen key -> its first row
        for i, k in enumerate(keys):
            if k not in self.rows and k not in todo:
                todo[k] = i
        fresh: dict[bytes, tuple] = {}
        if todo:
            idx = np.fromiter(todo.values(), dtype=np.int64, count=len(todo))
            res = evaluate(params[idx], duration, with_rollout=False)
            self.played += len(idx)
            for j, k in enumerate(todo):
                fresh[k] = (float(res.scores[j]), res.failures[j], np.array(res.measures[j], dtype=float),
                            None if res.variant_scores is None else {v: float(s[j]) for v, s in res.variant_scores.items()})
        out = [fresh[k] if k in fresh else self.rows[k] for k in keys]
        self.replayed += len(keys) - len(todo)
        for k in keys:  # newest last; forget the oldest beyond capacity
            if k in self.rows:
                self.rows.move_to_end(k)
            elif k in fresh and self.capacity:
                self.rows[k] = fresh[k]
        while len(self.rows) > self.capacity:
            self.rows.popitem(last=False)
        variants = None
        if out and out[0][3] is not None:
            variants = {v: np.array([o[3][v] for o in out]) for v in out[0][3]}
        m = out[0][2].shape[0] if out else 0
        return EvalResult(scores=np.array([o[0] for o in out], dtype=float), rollout=None,
                          failures=[o[1] for o in out],
                          measures=np.stack([o[2] for o in out]) if out else np.zeros((0, m)),
                          variant_scores=variants)
