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
NaN / inf scores, arrive as :data:`gaitlab.core.optimizer.FAILED_SCORE` and rank last).

Randomness and state: pycma's sampler draws its N(0, 1) numbers through its ``randn`` option;
gaitlab sets that option to a small picklable object that draws from ``self.rng``, so every random
number comes from the optimizer's generator. (pycma's ``seed`` option is not used: it seeds numpy's
*global* RNG, which would leak state between optimizers and break exact resume.) The ES object
itself is picklable and is saved in ``state_dict`` together with the normalised solutions of a
pending ask, so a resumed run continues exactly.

Termination: :meth:`CMAES.stop` reports pycma's own termination conditions (``tolfun``,
``tolflatfitness``, ...) unless ``cma_stop`` is false.

pycma is imported lazily, when the optimizer is built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.core.errors import ConfigError
from gaitlab.core.optimizer import Optimizer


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
    """pycma ``randn`` option: ``randn(*shape) -> ndarray`` of N(0, 1) numbers drawn from ``rng``.

    Picklable; the generator is not part of its pickled state (the optimizer rebinds its own
    ``self.rng`` before every call into pycma), so checkpoints hold the RNG state once.
    """

    def __init__(self, rng: np.random.Generator | None = None):
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        if self.rng is None:
            raise RuntimeError("cmaes: random generator not bound")
        return self.rng.standard_normal(shape)

    def __getstate__(self) -> dict:
        return {"rng": None}


class CMAES(Optimizer):
    """CMA-ES in the normalised bound cube (see the module docstring).

    ``ask()`` returns (B, P) parameters inside the bounds; ``tell`` must receive those same
    parameters (CMA-ES learns from the solutions it sampled) with their (B,) scores.
    """

    name = "cmaes"
    Config = CMAESConfig
    state_attrs = ("_es", "_asked")

    def __init__(self, space, config=None, rng=None, initial=None):
        super().__init__(space, config, rng, initial)
        import cma  # lazy: gaitlab.core stays free of optional dependencies

        self._span = self.space.high - self.space.low  # (P,), 0 for a fixed gene
        x0 = self._start()
        z0 = np.clip((x0 - self.space.low) / np.where(self._span > 0, self._span, 1.0), 0.0, 1.0)
        opts = {
            "bounds": [0.0, 1.0],
            "randn": _StandardNormal(self.rng),
            "seed": float("nan"),  # never touch numpy's global RNG
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,  # no outcmaes/ files
        }
        if self.config.pop_size is not None:
            opts["popsize"] = self.config.pop_size
        self._es = cma.CMAEvolutionStrategy(z0, self.config.sigma0, opts)
        self._asked: list[np.ndarray] | None = None  # B normalised (P,) solutions of the pending ask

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

    def _bind_rng(self) -> None:
        """Point pycma's sampler at ``self.rng`` (after a load or a copy the ES holds an unbound one)."""
        for randn in (self._es.opts.get("randn"), getattr(getattr(self._es, "sm", None), "randn", None)):
            if isinstance(randn, _StandardNormal):
                randn.rng = self.rng

    def _to_params(self, z: np.ndarray) -> np.ndarray:
        """(B, P) normalised solutions -> (B, P) parameters."""
        return self.space.low + np.clip(z, 0.0, 1.0) * self._span

    def _ask(self) -> np.ndarray:
        self._bind_rng()
        self._asked = [np.asarray(z, dtype=float) for z in self._es.ask()]
        return self._to_params(np.stack(self._asked))

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        self._bind_rng()
        self._es.tell(self._asked, (-np.asarray(scores, dtype=float)).tolist())
        self._asked = None

    def stop(self) -> dict:
        """pycma's termination conditions that hold, e.g. ``{"tolflatfitness": 1}``; ``{}`` to go on."""
        if not self.config.cma_stop or self.generation == 0:
            return {}
        return {str(k): v for k, v in self._es.stop().items()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._bind_rng()
