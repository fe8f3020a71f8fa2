"""Contract checks for Optimizer plugins.

Call :func:`check_optimizer` from a plugin's test suite::

    from gaitlab.testing import check_optimizer
    from my_plugin import MyOptimizer

    def test_contract():
        check_optimizer(MyOptimizer)

Every broken rule raises ``AssertionError`` with a message naming the optimizer and the rule. The
checks run a few generations on a small synthetic :class:`~gaitlab.api.types.ParamSpace` with a
cheap deterministic score, so they take milliseconds for a typical optimizer.
"""

from __future__ import annotations

import dataclasses
import random
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import FAILED_SCORE, Optimizer, OrderError
from gaitlab.api.types import ParamSpace

#: Generations run by the determinism check.
DETERMINISM_GENERATIONS = 3


def synthetic_space() -> ParamSpace:
    """A small (P = 6) space with mixed scales and signs, init ranges strictly inside the bounds and
    one discrete gene; two chromosomes of three genes."""
    return ParamSpace(
        names=("j0.a", "j0.b", "j0.c", "j1.a", "j1.b", "j1.c"),
        low=np.array([-1.0, 0.0, -5.0, -1.0, 0.0, 10.0]),
        high=np.array([1.0, 6.0, 5.0, 1.0, 6.0, 20.0]),
        init_low=np.array([-0.5, 0.0, -2.0, -0.5, 0.0, 12.0]),
        init_high=np.array([0.5, 6.0, 2.0, 0.5, 6.0, 18.0]),
        choices={1: (0.0, 2.0, 4.0, 6.0)},
        chromosome=3,
    )


def _score_fn(space: ParamSpace):
    """A deterministic score (B, P) -> (B,): minus the squared normalised distance to a point
    inside the init ranges (maximum 0)."""
    target = space.init_low + 0.3 * (space.init_high - space.init_low)
    scale = np.where(space.high > space.low, space.high - space.low, 1.0)

    def score(params: np.ndarray) -> np.ndarray:
        return -np.sum(((params - target) / scale) ** 2, axis=1)

    return score


def synthetic_measures(space: ParamSpace, params: np.ndarray, m: int = 2) -> np.ndarray:
    """(B, m) behaviour measures in [0, 1] for (B, P) ``params``: the first ``m`` genes, bound-normalised.

    What the contract check passes to ``tell`` (with :func:`synthetic_info`), so optimizers that archive
    on measures (MAP-Elites) are checked like the others."""
    params = np.atleast_2d(params)
    k = min(m, space.size)
    span = np.where(space.high > space.low, space.high - space.low, 1.0)
    out = np.zeros((params.shape[0], m))
    out[:, :k] = (params[:, :k] - space.low[:k]) / span[:k]
    return np.clip(out, 0.0, 1.0)


def synthetic_info(n: int, duration: float = 10.0) -> dict:
    """The ``info`` of ``tell`` for n episodes that neither flipped nor diverged."""
    return {"failures": [None] * n, "duration": duration, "flipped": np.zeros(n, bool), "unstable": np.zeros(n, bool)}


def _tell(opt, params, scores) -> None:
    opt.tell(params, scores, synthetic_measures(opt.space, params), synthetic_info(len(params)))


def check_optimizer(cls: type[Optimizer], space: ParamSpace | None = None, config: Any = None,
                    initial: np.ndarray | None = None) -> None:
    """Check that ``cls`` honours the Optimizer contract.

    Args:
        cls: an :class:`~gaitlab.api.optimizer.Optimizer` subclass.
        space: the space to run on; default :func:`synthetic_space`.
        config: the config mapping (or ``Config`` instance) to build it with.
        initial: optional (P,) or (N, P) starting parameters, for optimizers that need a preset.

    Checks: class attributes (``name``, a frozen-dataclass ``Config``, unknown options rejected with
    ConfigError), ask shape (B, P) with finite values inside ``space.low/high``, counters,
    determinism by seed (two instances seeded ``default_rng(0)``, interleaved, with numpy's and
    Python's global RNGs disturbed between calls, give identical asks), tell before ask and a
    second ask before tell raise OrderError, NaN / inf scores are handled as failures, state
    round-trip (after a tell and in the middle of a generation, through the plain-data encoding that
    checkpoints use -- JSON and numpy arrays, no pickle: :func:`gaitlab.formats.plaindata.roundtrip` --
    into a fresh instance with another seed) continues identically, and the best-so-far is monotone and equals
    the best finite score told.

    Raises:
        AssertionError: naming the optimizer and the broken rule.
    """
    space = space if space is not None else synthetic_space()
    score = _score_fn(space)
    label = f"optimizer {cls.name or cls.__name__!r}"

    def make(seed: int = 0) -> Optimizer:
        return cls(space, config, rng=np.random.default_rng(seed), initial=initial)

    _check_class(cls, space, label, initial)
    _check_ask(make(), space, label)
    _check_order(make(), score, label)
    _check_determinism(make, score, label)
    _check_nan(make, space, score, label)
    _check_state(make, score, label)
    _check_best(make(), space, score, label)


# ---------------------------------------------------------------------------------------- checks
def _fail(label: str, rule: str, detail: str = "") -> None:
    raise AssertionError(f"{label}: {rule}" + (f" ({detail})" if detail else ""))


def _check_class(cls, space, label, initial) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Optimizer)):
        _fail(label, "must be a subclass of gaitlab.api.optimizer.Optimizer", repr(cls))
    if not isinstance(cls.name, str) or not cls.name:
        _fail(label, "must set a non-empty class attribute `name`")
    if not dataclasses.is_dataclass(cls.Config) or not cls.Config.__dataclass_params__.frozen:
        _fail(label, "`Config` must be a frozen dataclass", repr(cls.Config))
    if not isinstance(cls.state_attrs, tuple) or not all(isinstance(a, str) for a in cls.state_attrs):
        _fail(label, "`state_attrs` must be a tuple of attribute names", repr(cls.state_attrs))
    try:
        cls(space, {"__no_such_option__": 1}, rng=np.random.default_rng(0), initial=initial)
    except ConfigError:
        pass
    except Exception as exc:
        _fail(label, "an unknown config option must raise ConfigError", f"got {type(exc).__name__}: {exc}")
    else:
        _fail(label, "an unknown config option must raise ConfigError, nothing was raised")


def _ask(opt: Optimizer, space: ParamSpace, label: str, gen: int) -> np.ndarray:
    params = opt.ask()
    if not isinstance(params, np.ndarray):
        _fail(label, f"ask() must return a numpy array (generation {gen})", type(params).__name__)
    if params.ndim != 2 or params.shape[1] != space.size or params.shape[0] < 1:
        _fail(label, f"ask() must return shape (B, {space.size}) with B >= 1 (generation {gen})",
              f"got {params.shape}")
    if not np.all(np.isfinite(params)):
        _fail(label, f"ask() returned non-finite parameters (generation {gen})")
    low_bad = params < space.low
    high_bad = params > space.high
    if low_bad.any() or high_bad.any():
        b, p = np.argwhere(low_bad | high_bad)[0]
        _fail(label, f"ask() returned parameters outside space.low/high (generation {gen})",
              f"row {b}, {space.names[p]} = {params[b, p]:.6g} not in [{space.low[p]:.6g}, {space.high[p]:.6g}]")
    return params


def _check_ask(opt, space, label) -> None:
    evaluations = 0
    for gen in range(2):
        if opt.generation != gen:
            _fail(label, "generation must count told generations", f"{opt.generation} != {gen}")
        params = _ask(opt, space, label, gen)
        _tell(opt, params, np.zeros(len(params)))
        evaluations += len(params)
        if opt.evaluations != evaluations:
            _fail(label, "evaluations must count told scores", f"{opt.evaluations} != {evaluations}")


def _check_order(opt, score, label) -> None:
    p = opt.space.size
    try:
        opt.tell(np.zeros((1, p)), np.zeros(1))
    except OrderError:
        pass
    except Exception as exc:
        _fail(label, "tell() before ask() must raise OrderError", f"got {type(exc).__name__}: {exc}")
    else:
        _fail(label, "tell() before ask() must raise OrderError, nothing was raised")
    params = opt.ask()
    try:
        opt.ask()
    except OrderError:
        pass
    except Exception as exc:
        _fail(label, "a second ask() before tell() must raise OrderError", f"got {type(exc).__name__}: {exc}")
    else:
        _fail(label, "a second ask() before tell() must raise OrderError, nothing was raised")
    _tell(opt, params, score(params))  # the pending ask is still valid
    opt.ask()


def _run(opt: Optimizer, score, generations: int, label: str) -> list[np.ndarray]:
    asks = []
    for _ in range(generations):
        params = _ask(opt, opt.space, label, opt.generation)
        asks.append(params)
        _tell(opt, params, score(params))
    return asks


def _same(label: str, rule: str, a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for gen, (x, y) in enumerate(zip(a, b)):
        if x.shape != y.shape or not np.array_equal(x, y):
            diff = "shapes differ" if x.shape != y.shape else f"max |diff| {np.max(np.abs(x - y)):.3g}"
            _fail(label, rule, f"first difference at generation {gen}: {diff}")


def _check_determinism(make, score, label) -> None:
    a, b = make(0), make(0)
    asks_a, asks_b = [], []
    np_state, py_state = np.random.get_state(), random.getstate()
    try:
        for gen in range(DETERMINISM_GENERATIONS):
            # interleave the two and disturb the global RNGs: only ``self.rng`` may be used
            np.random.seed(1000 + gen)
            random.seed(1000 + gen)
            pa = a.ask()
            np.random.seed(2000 + gen)
            random.seed(2000 + gen)
            pb = b.ask()
            asks_a.append(pa)
            asks_b.append(pb)
            _tell(a, pa, score(pa))
            _tell(b, pb, score(pb))
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)
    _same(label, "two instances seeded default_rng(0) told the same scores must ask the same parameters "
                 "(draw randomness only from self.rng)", asks_a, asks_b)


def _check_nan(make, space, score, label) -> None:
    # all scores NaN / inf: the generation counts as failures, the search goes on
    opt = make(0)
    params = _ask(opt, space, label, 0)
    bad = np.resize(np.array([np.nan, np.inf, -np.inf]), len(params))
    try:
        _tell(opt, params, bad)
    except Exception as exc:
        _fail(label, "tell() must accept NaN / inf scores (they count as failures)",
              f"got {type(exc).__name__}: {exc}")
    if not np.isfinite(opt.best_score) or opt.best_score > FAILED_SCORE:
        _fail(label, "NaN / inf scores must count as failures", f"best_score {opt.best_score} after only failures")
    # a mix: the best-so-far comes from the finite scores
    params = _ask(opt, space, label, 1)
    scores = score(params)
    mixed = scores.copy()
    mixed[::2] = np.nan
    if len(params) == 1:
        mixed[0] = scores[0]
    _tell(opt, params, mixed)
    expected = float(np.nanmax(mixed))
    if opt.best_score != expected:
        _fail(label, "after NaN scores the best-so-far must be the best finite score",
              f"{opt.best_score} != {expected}")
    for gen in range(2, 4):
        p = _ask(opt, space, label, gen)
        _tell(opt, p, score(p))


def _roundtrip(state: dict, label: str) -> dict:
    from gaitlab.formats.plaindata import roundtrip

    try:
        return roundtrip(state)
    except Exception as exc:
        _fail(label, "state_dict() must be plain data (None, bool, int, float, str, list, tuple, dict, numpy "
                     "arrays: checkpoints are JSON + .npz, never pickle)", f"{type(exc).__name__}: {exc}")
    raise AssertionError  # unreachable


def _check_state(make, score, label) -> None:
    opt = make(0)
    _run(opt, score, 2, label)
    state = _roundtrip(opt.state_dict(), label)
    saved = {attr: getattr(opt, attr) for attr in ("generation", "evaluations", "best_score")}
    expected = _run(opt, score, 2, label)  # continuing must not change the saved state

    fresh = make(12345)  # another seed: the state must carry the RNG
    fresh.load_state_dict(state)
    for attr, value in saved.items():
        if getattr(fresh, attr) != value:
            _fail(label, f"load_state_dict() must restore {attr}", f"{getattr(fresh, attr)} != {value}")
    got = _run(fresh, score, 2, label)
    _same(label, "after load_state_dict() of the state saved after generation 2 the next asks must be "
                 "identical to the uninterrupted run's (list every attribute in state_attrs)", expected, got)

    # mid-generation: saved between ask and tell, the loaded optimizer accepts the pending tell
    params = opt.ask()
    state = _roundtrip(opt.state_dict(), label)
    _tell(opt, params, score(params))
    expected = _run(opt, score, 2, label)
    fresh = make(54321)
    fresh.load_state_dict(state)
    try:
        _tell(fresh, params, score(params))
    except Exception as exc:
        _fail(label, "a state saved between ask() and tell() must accept the pending tell after loading",
              f"{type(exc).__name__}: {exc}")
    got = _run(fresh, score, 2, label)
    _same(label, "a state saved between ask() and tell() must continue identically after loading", expected, got)


def _check_best(opt, space, score, label) -> None:
    told_params, told_scores = [], []
    previous = -np.inf
    for gen in range(6):
        params = _ask(opt, space, label, gen)
        scores = score(params)
        if gen % 2:  # a bad generation must not lower the best-so-far
            scores = scores - 100.0
        _tell(opt, params, scores)
        told_params.append(params)
        told_scores.append(scores)
        best_params, best_score = opt.best
        best_seen = float(np.max(np.concatenate(told_scores)))
        if best_score < previous:
            _fail(label, "the best-so-far score must never decrease", f"{best_score} < {previous} at generation {gen}")
        if best_score != best_seen:
            _fail(label, "the best-so-far score must be the best score told", f"{best_score} != {best_seen}")
        if best_params is None or np.shape(best_params) != (space.size,):
            _fail(label, "best must give (P,) parameters once scores were told", repr(best_params))
        rows = np.concatenate(told_params)[np.concatenate(told_scores) == best_score]
        if not np.any(np.all(rows == np.asarray(best_params), axis=1)):
            _fail(label, "best parameters must be the ones told with the best score", f"generation {gen}")
        previous = best_score
