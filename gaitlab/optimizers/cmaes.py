"""CMA-ES through pycma (``cma.CMAEvolutionStrategy``), as an ask/tell gaitlab optimizer.

Search space: CMA-ES runs in a normalised cube ``z in [0, 1]^P`` mapped affinely onto the hard
bounds, ``x = low + z * (high - low)``, so genes of different units and scales (amplitudes in rad,
frequencies in rad/s) get comparable step sizes. pycma's ``bounds=[0, 1]`` option (its
``BoundTransform``) keeps every sampled ``z`` inside the cube, so asked parameters always lie in
``space.low..space.high`` without clipping. ``sigma0`` is therefore a fraction of each gene's bound
width. A gene with ``low == high`` is held at that value. Discrete ``choices`` of the space are not
enforced: CMA-ES treats every gene as continuous within its bounds.

Start: the mean starts at ``initial[0]`` (a preset gait, e.g. the tripod the runner passes) when
given and ``start="initial"``, else at the centre of the init ranges.

Scores: gaitlab maximises, pycma minimises; the optimizer tells pycma ``-scores`` (failures, i.e.
NaN / inf scores, arrive as :data:`gaitlab.api.optimizer.FAILED_SCORE` and rank last).

Randomness and state: pycma's sampler draws its N(0, 1) numbers through its ``randn`` option;
gaitlab sets that option to a small object that draws from ``self.rng``, so every random number
comes from the optimizer's generator. (pycma's ``seed`` option is not used: it seeds numpy's
*global* RNG, which would leak state between optimizers and break exact resume.)

The state is plain data (checkpoints never pickle): not the pycma object but what rebuilds it
exactly. ``state_dict`` holds the normalised start ``z0`` (P,), the generator's state before the
first ask, and the (G, B) values told to pycma (``-scores``) of the G generations told so far.
``load_state_dict`` builds a fresh ES from ``z0`` and replays the G generations: each ask draws the
same numbers from a generator restored to that first state, each tell gives the recorded values, so
the rebuilt ES is bit-identical to the saved one (the replayed generator must end in the saved
state, and a pending ask must give the saved solutions, else the state is refused). Replay costs
one pycma ask + tell per generation (milliseconds).

Termination: :meth:`CMAES.stop` reports pycma's own termination conditions (``tolfun``,
``tolflatfitness``, ...) unless ``cma_stop`` is false.

pycma is imported lazily, when the optimizer is built.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer


@dataclass(frozen=True)
class CMAESConfig:
    """Options of the ``cmaes`` optimizer.

    Attributes:
        pop_size: B, candidates per generation (pycma's ``popsize``); ``None`` gives pycma's
            default ``4 + floor(3 ln P)``.
        sigma0: initial step size as a fraction of each gene's bound width (``high - low``), in
            (0, 1].
        start: ``initial`` starts the mean at the preset gait when the optimizer gets one (else the
            centre of the init ranges); ``center`` always starts at the centre of the init ranges.
        cma_stop: report pycma's termination conditions from ``stop()`` (ends a run early).
    """

    pop_size: int | None = None
    sigma0: float = 0.2
    start: Literal["initial", "center"] = "initial"
    cma_stop: bool = True

    def __post_init__(self):
        if self.pop_size is not None and self.pop_size < 2:
            raise ConfigError(f"pop_size must be at least 2 (or null for pycma's default), got {self.pop_size}")
        if not 0 < self.sigma0 <= 1:
            raise ConfigError(f"sigma0 must be in (0, 1] (a fraction of the bound width), got {self.sigma0}")


class _StandardNormal:
    """pycma ``randn`` option: ``randn(*shape) -> ndarray`` of N(0, 1) numbers drawn from ``rng``
    (the optimizer rebinds its own ``self.rng`` before every call into pycma)."""

    def __init__(self, rng: np.random.Generator | None = None):
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        if self.rng is None:
            raise RuntimeError("cmaes: random generator not bound")
        return self.rng.standard_normal(shape)


#: Bit generators a saved RNG state may name (never an arbitrary attribute of numpy.random).
_BIT_GENERATORS = {"PCG64": np.random.PCG64, "PCG64DXSM": np.random.PCG64DXSM, "MT19937": np.random.MT19937,
                   "Philox": np.random.Philox, "SFC64": np.random.SFC64}


def _generator_from_state(state: dict) -> np.random.Generator:
    """A new Generator whose bit generator is in ``state`` (a ``bit_generator.state`` dict)."""
    if not isinstance(state, dict) or state.get("bit_generator") not in _BIT_GENERATORS:
        raise ValueError(f"cmaes: unknown RNG state {str(state)[:60]}")
    rng = np.random.Generator(_BIT_GENERATORS[state["bit_generator"]]())
    rng.bit_generator.state = state
    return rng


class CMAES(Optimizer):
    """CMA-ES in the normalised bound cube (see the module docstring).

    ``ask()`` returns (B, P) parameters inside the bounds; ``tell`` must receive those same
    parameters (CMA-ES learns from the solutions it sampled) with their (B,) scores.
    """

    name = "cmaes"
    Config = CMAESConfig
    state_attrs = ()  # state_dict / load_state_dict below: the ES is rebuilt by replay

    @classmethod
    def batch_size(cls, config, n_params: int) -> int:
        """``pop_size``, or pycma's default 4 + floor(3 ln P)."""
        from gaitlab.api.config import build_config

        pop = build_config(cls.Config, config, "optimizer 'cmaes'").pop_size
        return pop if pop is not None else 4 + int(3 * np.log(max(1, n_params)))

    def __init__(self, space, config=None, rng=None, initial=None):
        super().__init__(space, config, rng, initial)
        self._span = self.space.high - self.space.low  # (P,), 0 for a fixed gene
        x0 = self._start()
        self._z0 = np.clip((x0 - self.space.low) / np.where(self._span > 0, self._span, 1.0), 0.0, 1.0)
        self._rng0 = copy.deepcopy(self.rng.bit_generator.state)  # before the first draw
        self._es = self._new_es(self._z0, self.rng)
        self._asked: list[np.ndarray] | None = None  # B normalised (P,) solutions of the pending ask
        self._told: list[np.ndarray] = []  # (B,) values told to pycma (-scores), one per generation

    def _new_es(self, z0: np.ndarray, rng: np.random.Generator):
        """A fresh pycma ES at normalised mean ``z0`` (P,), sampling from ``rng``."""
        import cma  # lazy: gaitlab.core stays free of optional dependencies

        opts = {
            "bounds": [0.0, 1.0],
            "randn": _StandardNormal(rng),
            "seed": float("nan"),  # never touch numpy's global RNG
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,  # no outcmaes/ files
        }
        if self.config.pop_size is not None:
            opts["popsize"] = self.config.pop_size
        return cma.CMAEvolutionStrategy(np.array(z0, dtype=float), self.config.sigma0, opts)

    def _start(self) -> np.ndarray:
        """(P,) starting mean in parameter units."""
        if self.config.start == "initial" and self.initial is not None:
            x0 = self.initial[0]
            if x0.shape != (self.space.size,):
                raise ConfigError(f"optimizer 'cmaes': initial parameters must have {self.space.size} values, "
                                  f"got shape {self.initial.shape}")
            return self.space.clip(x0)
        return 0.5 * (self.space.init_low + self.space.init_high)

    @property
    def pop_size(self) -> int:
        """B, candidates per generation."""
        return int(self._es.popsize)

    def _bind_rng(self, rng: np.random.Generator | None = None) -> None:
        """Point pycma's sampler at ``rng`` (default ``self.rng``)."""
        for randn in (self._es.opts.get("randn"), getattr(getattr(self._es, "sm", None), "randn", None)):
            if isinstance(randn, _StandardNormal):
                randn.rng = self.rng if rng is None else rng

    def _to_params(self, z: np.ndarray) -> np.ndarray:
        """(B, P) normalised solutions -> (B, P) parameters."""
        return self.space.low + np.clip(z, 0.0, 1.0) * self._span

    def _ask(self) -> np.ndarray:
        self._bind_rng()
        self._asked = [np.asarray(z, dtype=float) for z in self._es.ask()]
        return self._to_params(np.stack(self._asked))

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        self._bind_rng()
        values = -np.asarray(scores, dtype=float)
        self._es.tell(self._asked, values.tolist())
        self._told.append(values)
        self._asked = None

    def stop(self) -> dict:
        """pycma's termination conditions that hold, e.g. ``{"tolflatfitness": 1}``; ``{}`` to go on."""
        if not self.config.cma_stop or self.generation == 0:
            return {}
        return {str(k): v for k, v in self._es.stop().items()}

    def state_dict(self) -> dict:
        """The base state plus ``own``: ``z0`` (P,), ``rng0`` (the generator's state before the first
        ask), ``told`` (G, B) values told to pycma, ``asked`` (B, P) normalised pending solutions or None."""
        state = super().state_dict()
        b = self.pop_size
        state["own"] = {
            "z0": self._z0.copy(),
            "rng0": copy.deepcopy(self._rng0),
            "told": np.stack(self._told) if self._told else np.zeros((0, b)),
            "asked": None if self._asked is None else np.stack(self._asked),
        }
        return state

    def load_state_dict(self, state: dict) -> None:
        """Rebuild the ES by replaying the recorded generations (see the module docstring)."""
        own = state["own"]
        z0 = np.asarray(own["z0"], dtype=float)
        told = np.asarray(own["told"], dtype=float)
        if z0.shape != (self.space.size,) or told.ndim != 2 or told.shape[0] != state.get("generation"):
            raise ValueError(f"cmaes: state with z0 {z0.shape} and told {told.shape} does not fit "
                             f"{self.space.size} genes and generation {state.get('generation')!r}")
        super().load_state_dict({**state, "own": {}})
        replay = _generator_from_state(own["rng0"])
        es = self._new_es(z0, replay)
        for values in told:
            es.tell([np.asarray(z, dtype=float) for z in es.ask()], values.tolist())
        asked = None
        if own.get("asked") is not None:
            asked = [np.asarray(z, dtype=float) for z in es.ask()]
            if not np.array_equal(np.stack(asked), np.asarray(own["asked"], dtype=float)):
                raise ValueError("cmaes: the replayed generations do not give the saved pending ask")
        if replay.bit_generator.state != self.rng.bit_generator.state:
            raise ValueError("cmaes: the replayed generations do not end in the saved RNG state")
        self._es, self._z0, self._rng0 = es, z0, copy.deepcopy(own["rng0"])
        self._told = [row.copy() for row in told]
        self._asked = asked
        self._bind_rng()
