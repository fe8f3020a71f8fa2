"""Every registered optimizer passes the contract checks and beats random sampling on a cheap function."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from gaitlab.api.episodic import EpisodicLearner
from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer
from gaitlab.api.types import ParamSpace
from gaitlab.engine.registry import get_registry
from gaitlab.formats.plaindata import roundtrip
from gaitlab.testing import check_optimizer
from gaitlab.testing.optimizers import synthetic_info, synthetic_measures, synthetic_space

REGISTRY = get_registry()
# ask/tell optimizers; episodic learners (qlearning) drive their own episodes: tests/test_qlearning_gait.py
# (the usable ones: an optimizer whose extra is not installed, such as 'dqn', is left out)
OPTIMIZERS = [n for n in REGISTRY.names("optimizer") if REGISTRY.spec("optimizer", n).status()[0]
              and not issubclass(REGISTRY.get("optimizer", n), EpisodicLearner)]
#: Configs the built-ins need on a space without a preset gait.
CONFIGS = {"ga": {"init": "random"}, "map-elites": {"batch_size": 16}}
_MAPS = Path(tempfile.mkdtemp(prefix="gaitlab-test-maps-"))


def synthetic_map(space: ParamSpace, score=None, n: int = 200) -> Path:
    """A map file for ``space``: n gaits from its init ranges, scored by ``score`` (or the first gene), at random
    6-D descriptors; written the way a map-elites run writes its map."""
    from gaitlab.formats.artifacts import dump_npz

    rng = np.random.default_rng(3)
    sol = space.sample(rng, n)
    obj = score(sol) if score is not None else sol[:, 0]
    path = _MAPS / f"map-{space.size}-{abs(hash(space.names)) % 10**8}-{score is not None}.npz"
    path.write_bytes(dump_npz({"schema": "gaitlab.map/1", "measure": "duty-factor", "bins": [4] * 6,
                               "ranges": [[0.0, 1.0]] * 6, "index": np.arange(n), "solution": sol,
                               "objective": np.asarray(obj, dtype=float), "measures": rng.uniform(0, 1, (n, 6)),
                               "run": {"controller": "test", "duration": 5.0}}))
    return path


def config_for(name: str, space: ParamSpace, score=None) -> dict | None:
    """The config optimizer ``name`` needs on ``space`` (``ite``: a map of gaits of that space)."""
    if name == "ite":
        return {"map": str(synthetic_map(space, score))}
    if name == "map-ga":
        return {"map": str(synthetic_map(space, score)), "screen": 16}
    return CONFIGS.get(name)


def optimizer_class(name: str) -> type[Optimizer]:
    spec = REGISTRY.spec("optimizer", name)
    ok, reason = spec.status()
    if not ok:
        pytest.skip(f"optimizer {name!r}: {reason}")
    return REGISTRY.get("optimizer", name)


def test_builtins_registered():
    assert {"ga", "random", "cmaes"} <= set(OPTIMIZERS)
    assert REGISTRY.spec("optimizer", "cmaes").requires == ("cma",)
    assert REGISTRY.spec("optimizer", "random").requires == ()


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_contract(name):
    check_optimizer(optimizer_class(name), config=config_for(name, synthetic_space()))


def test_contract_ga_from_a_preset():
    space = synthetic_space()
    preset = 0.5 * (space.init_low + space.init_high)
    check_optimizer(optimizer_class("ga"), initial=preset)


# ------------------------------------------------------------------------ optimisation power
P = 20
GENERATIONS = 30


def sphere_problem():
    """A P = 20 space with asymmetric bounds and a target inside the init ranges; score (B, P) -> (B,)
    is minus the squared distance to the target (maximum 0)."""
    space = ParamSpace(
        names=tuple(f"g{i}" for i in range(P)),
        low=np.full(P, -2.0), high=np.full(P, 3.0),
        init_low=np.full(P, -1.0), init_high=np.full(P, 2.0),
    )
    target = np.random.default_rng(42).uniform(-0.5, 1.5, size=P)

    def score(params):
        return -np.sum((params - target) ** 2, axis=1)

    return space, score


def random_first_generation_best(space, score) -> float:
    cls = optimizer_class("random")
    params = cls(space, rng=np.random.default_rng(0)).ask()
    return float(np.max(score(params)))


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_beats_random_first_generation(name):
    space, score = sphere_problem()
    baseline = random_first_generation_best(space, score)
    opt = optimizer_class(name)(space, config_for(name, space, score), rng=np.random.default_rng(1))
    for _ in range(GENERATIONS):
        params = opt.ask()
        opt.tell(params, score(params), synthetic_measures(space, params), synthetic_info(len(params)))
    assert opt.best_score > baseline, f"{name}: best {opt.best_score:.3f} after {GENERATIONS} generations " \
                                      f"<= random's first generation {baseline:.3f}"


def test_cmaes_beats_random_search_at_equal_evaluations():
    """Catches a sign error (pycma minimises): a flipped CMA-ES still beats one random generation."""
    space, score = sphere_problem()
    cmaes = optimizer_class("cmaes")(space, rng=np.random.default_rng(1))
    for _ in range(GENERATIONS):
        params = cmaes.ask()
        cmaes.tell(params, score(params))
    rs = optimizer_class("random")(space, {"pop_size": cmaes.evaluations}, rng=np.random.default_rng(1))
    params = rs.ask()
    rs.tell(params, score(params))
    assert cmaes.best_score > rs.best_score + 1.0, (cmaes.best_score, rs.best_score)


# --------------------------------------------------------------------------------- random
def test_random_samples_init_ranges():
    cls = optimizer_class("random")
    space = synthetic_space()
    opt = cls(space, {"pop_size": 5}, rng=np.random.default_rng(0))
    params = opt.ask()
    assert params.shape == (5, space.size)
    assert np.all((params >= space.init_low) & (params <= space.init_high))
    assert set(params[:, 1]) <= {0.0, 2.0, 4.0, 6.0}  # the discrete gene
    opt.tell(params, np.arange(5.0))
    assert opt.evaluations == 5 and opt.best_score == 4.0
    with pytest.raises(ConfigError, match="pop_size"):
        cls(space, {"pop_size": 0})


# --------------------------------------------------------------------------------- cmaes
def test_cmaes_starts_at_the_preset_or_the_centre():
    cls = optimizer_class("cmaes")
    space = synthetic_space()
    preset = space.init_low + 0.25 * (space.init_high - space.init_low)
    centre = 0.5 * (space.init_low + space.init_high)
    width = space.high - space.low
    for config, initial, expected in [({"sigma0": 1e-6}, preset, preset),
                                      ({"sigma0": 1e-6}, None, centre),
                                      ({"sigma0": 1e-6, "start": "center"}, preset, centre)]:
        params = cls(space, config, rng=np.random.default_rng(0), initial=initial).ask()
        assert np.all(np.abs(params - expected) <= 1e-4 * width), config


def test_cmaes_options_and_bounds():
    cls = optimizer_class("cmaes")
    space = ParamSpace(names=("a", "b", "fixed"), low=np.array([-1.0, 0.0, 2.0]), high=np.array([1.0, 10.0, 2.0]),
                       init_low=np.array([-1.0, 0.0, 2.0]), init_high=np.array([1.0, 10.0, 2.0]))
    opt = cls(space, {"pop_size": 6, "sigma0": 1.0}, rng=np.random.default_rng(0), initial=[1.0, 10.0, 2.0])
    for _ in range(5):  # a large step from a corner: every ask stays in bounds, the fixed gene fixed
        params = opt.ask()
        assert params.shape == (6, 3)
        assert np.all((params >= space.low) & (params <= space.high))
        assert np.all(params[:, 2] == 2.0)
        opt.tell(params, params[:, 0])
    for bad in ({"sigma0": 0.0}, {"sigma0": 1.5}, {"pop_size": 1}, {"start": "tripod"}):
        with pytest.raises(ConfigError):
            cls(space, bad)


def test_cmaes_leaves_global_state_alone(tmp_path, monkeypatch):
    cls = optimizer_class("cmaes")
    monkeypatch.chdir(tmp_path)
    before = np.random.get_state()
    opt = cls(synthetic_space(), rng=np.random.default_rng(0))
    for _ in range(3):
        params = opt.ask()
        opt.tell(params, -np.sum(params**2, axis=1))
    roundtrip(opt.state_dict())
    after = np.random.get_state()
    assert np.array_equal(before[1], after[1]) and before[2] == after[2], "cmaes used numpy's global RNG"
    assert list(tmp_path.iterdir()) == [], "cmaes wrote files"


def test_cmaes_stop():
    cls = optimizer_class("cmaes")
    for cma_stop, expect_stop in [(True, True), (False, False)]:
        opt = cls(synthetic_space(), {"cma_stop": cma_stop}, rng=np.random.default_rng(0))
        assert opt.stop() == {}
        for _ in range(10):  # flat scores: pycma's tolflatfitness
            params = opt.ask()
            opt.tell(params, np.zeros(len(params)))
        assert bool(opt.stop()) == expect_stop, opt.stop()


# -------------------------------------------------------------------- the checker catches bugs
class _GlobalRNG(Optimizer):
    name = "global-rng"

    def _ask(self):
        return self.space.low + np.random.random((4, self.space.size)) * (self.space.high - self.space.low)

    def _tell(self, params, scores, measures, info):
        pass


class _ForgetfulMean(Optimizer):
    """Keeps a mean but does not list it in state_attrs."""

    name = "forgetful"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.mean = 0.5 * (self.space.init_low + self.space.init_high)

    def _ask(self):
        return self.mean + 0.1 * self.rng.standard_normal((4, self.space.size))

    def _tell(self, params, scores, measures, info):
        self.mean = params[int(np.argmax(scores))]


def test_checker_catches_global_rng():
    with pytest.raises(AssertionError, match="global-rng.*self.rng"):
        check_optimizer(_GlobalRNG)


def test_checker_catches_missing_state():
    with pytest.raises(AssertionError, match="forgetful.*state_attrs"):
        check_optimizer(_ForgetfulMean)
    _ForgetfulMean.state_attrs = ("mean",)
    try:
        check_optimizer(_ForgetfulMean)
    finally:
        del _ForgetfulMean.state_attrs
