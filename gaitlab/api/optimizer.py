"""The ask/tell Optimizer interface and the logic every optimizer shares.

Public methods (``ask``, ``tell``, ``stop``, ``best``, ``state_dict``) live here; subclasses implement
``_ask() -> (B, P)`` and ``_tell(params, scores, measures, info)``. The base class enforces the ask -> tell order,
turns NaN / inf scores into failures, counts generations and evaluations, keeps the best-so-far,
and saves and restores the RNG with the rest of the state, so a resumed optimizer continues exactly.
Scores are maximised.
"""

from __future__ import annotations

import abc
import copy
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.interfaces import Component
from gaitlab.api.types import ParamSpace

#: Score given to an evaluation whose score is NaN or infinite.
FAILED_SCORE = -1e9


class OrderError(RuntimeError):
    """ask/tell called out of order."""


class Optimizer(Component, abc.ABC):
    """Maximise a black-box score over a ParamSpace with ask/tell.

    Args:
        space: the controller's parameter space (P genes, bounds, init ranges).
        config: mapping or ``Config`` instance.
        rng: the generator this optimizer draws from (saved with its state).
        initial: optional (P,) or (N, P) starting parameters (e.g. a preset gait).
    """

    kind = "optimizer"
    #: Names of the attributes (besides the base's) that ``state_dict`` saves.
    state_attrs: ClassVar[tuple[str, ...]] = ()
    #: The controller this optimizer's parameter vectors belong to ("" for any).
    controller_name: ClassVar[str] = ""
    #: Searches a behaviour-performance map given as its ``map`` option (IT&E, a map-seeded GA): a study runs
    #: it with the map's controller and episode, and measures it against the map's best gait.
    searches_map: ClassVar[bool] = False

    def __init__(self, space: ParamSpace, config: Any = None, rng: np.random.Generator | None = None,
                 initial: np.ndarray | None = None):
        self._init_config(config)
        self.space = space
        self.rng = rng if rng is not None else np.random.default_rng()
        self.initial = None if initial is None else np.atleast_2d(np.asarray(initial, dtype=float))
        self.generation = 0
        self.evaluations = 0
        self.best_params: np.ndarray | None = None
        self.best_score = -np.inf
        self._pending: np.ndarray | None = None
        self._comparable = True

    # ------------------------------------------------------------------------------ public API
    def ask(self) -> np.ndarray:
        """(B, P) candidates inside the space's bounds. Call ``tell`` with their scores next."""
        if self._pending is not None:
            raise OrderError(f"optimizer {self.name!r}: ask() called twice without tell()")
        from gaitlab.api.errors import short_repr
        from gaitlab.api.faults import bad_value, plugin_code

        with plugin_code(self):
            raw = self._ask()
        try:
            params = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise bad_value(self, f"{short_repr(raw)} from ask, expected a (B, {self.space.size}) array of "
                                  f"numbers") from None
        if params.ndim != 2 or params.shape[0] < 1 or params.shape[1] != self.space.size:
            raise bad_value(self, f"shape {params.shape} from ask, expected (B, {self.space.size})")
        if not np.all(np.isfinite(params)):
            raise bad_value(self, "non-finite parameters from ask")
        params = self.space.clip(params)
        self._pending = params
        self._comparable = True  # episode_duration() may say this generation's scores are not
        return params.copy()

    def tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray | None = None,
             info: dict | None = None) -> None:
        """Report the (B,) scores of the (B, P) ``params`` returned by the last ``ask``.

        Args:
            params: (B, P) the candidates of the last ``ask``.
            scores: (B,) their scores; NaN or infinite scores count as failures (:data:`FAILED_SCORE`).
            measures: (B, M) behaviour measures of the same episodes, in the order of
                :meth:`required_measures` (then any the run adds); (B, 0) when none. NaN rows are
                episodes whose simulation diverged.
            info: per-episode flags and the episode length: ``failures`` (B,) ``"flipped"`` /
                ``"unstable"`` / None, ``flipped`` (B,) bool, ``unstable`` (B,) bool, ``duration`` [s]; from a
                run also ``measure_columns``: measure name -> [start, stop) columns of ``measures``.
        """
        if self._pending is None:
            raise OrderError(f"optimizer {self.name!r}: tell() called before ask()")
        params = np.asarray(params, dtype=float)
        scores = np.asarray(scores, dtype=float).reshape(-1)
        if params.shape != self._pending.shape or scores.shape[0] != params.shape[0]:
            raise OrderError(
                f"optimizer {self.name!r}: tell() got params {params.shape} and scores {scores.shape} "
                f"for an ask of {self._pending.shape}")
        scores = np.where(np.isfinite(scores), scores, FAILED_SCORE)
        measures = np.zeros((len(scores), 0)) if measures is None else np.asarray(measures, dtype=float)
        if measures.ndim != 2 or measures.shape[0] != len(scores):
            raise OrderError(f"optimizer {self.name!r}: tell() got measures {measures.shape} for {len(scores)} scores")
        info = {} if info is None else dict(info)
        self._pending = None
        i = int(np.argmax(scores))
        if self._comparable and scores[i] > self.best_score:
            self.best_score = float(scores[i])
            self.best_params = params[i].copy()
        self.evaluations += len(scores)
        from gaitlab.api.faults import plugin_code

        with plugin_code(self):  # an exception in the subclass is reported as that plugin's fault
            self._tell(params, scores, measures, info)
        self.generation += 1

    @classmethod
    def required_measures(cls, config: Any = None) -> tuple[str, ...]:
        """Behaviour measures (specs, e.g. ``"duty-factor"``) this optimizer needs in ``tell`` with its
        ``config`` (a mapping or Config); the evaluator computes them. Default: none."""
        return ()

    @classmethod
    def batch_size(cls, config: Any, n_params: int) -> int | None:
        """B, the candidates each ``ask`` returns with ``config`` (a mapping or Config) for P = ``n_params``,
        known before the optimizer is built (the run checks its memory and time budget with it). Default:
        the Config's ``pop_size`` or ``batch_size`` option if it has one, else None (unknown)."""
        from gaitlab.api.config import build_config

        cfg = build_config(cls.Config, config, f"optimizer {cls.name!r}")
        for option in ("pop_size", "batch_size"):
            value = getattr(cfg, option, None)
            if isinstance(value, int) and not isinstance(value, bool):
                return value
        return None

    @classmethod
    def training_damages(cls, config: Any) -> tuple[tuple[dict, ...], ...]:
        """The damages (each a tuple of defect specs) that this optimizer's prior was made under with ``config``
        (a mapping or Config). A run whose damage contains one of them is refused: no test damage may
        inform its own prior. Default: none."""
        return ()

    def leave_out(self, damage: tuple[dict, ...]) -> None:
        """Called once by the run, after the optimizer is built and before its first ``ask`` or checkpoint load,
        with the run's damage (its defect specs, the scenario's and the extra ones, as dicts): the damage this
        optimizer's prior must not be informed by. An optimizer whose prior was made under many damages drops
        here the ones that share a defect with it (leave-one-out priors); it must not use ``damage`` otherwise.
        Default: nothing."""

    @classmethod
    def longest_episode(cls, config: Any, base: float) -> float:
        """The longest episode [s] :meth:`episode_duration` may ask with ``config`` for a run of ``base`` [s]
        (the run's budget check uses it). Default: ``base``."""
        return base

    def artifacts(self) -> dict[str, dict]:
        """Files this optimizer owns in the run folder, e.g. ``{"map": {"solutions": (N, P) array, ...}}``.

        The runner writes each, after every generation, with :meth:`gaitlab.runs.store.RunStore.save_artifact`
        as ``<run>/<name>.npz`` (numpy arrays and JSON-able values; read back without pickle). Default: none.
        """
        return {}

    def generation_metrics(self) -> dict:
        """Extra values for this generation's line of metrics.jsonl (e.g. a map's coverage). Default: none."""
        return {}

    def stop(self) -> dict:
        """Reasons to stop, e.g. ``{"score_limit": True}``; empty while the search should go on."""
        return {}

    def episode_duration(self, base: float) -> float:
        """Episode length t_max [s] for the candidates of the last ``ask`` (default: ``base``).

        Called once per generation, after ``ask``; an optimizer may vary it (the study's GA does). Scores of
        a generation whose episodes are not ``base`` long do not update the best so far (they are not
        comparable); they still drive the search.
        """
        return base

    @property
    def best(self) -> tuple[np.ndarray | None, float]:
        """(P,) best parameters seen and their score."""
        return self.best_params, self.best_score

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """Everything needed to continue exactly: counters, best, RNG and the subclass's state."""
        state = {
            "name": self.name,
            "generation": self.generation,
            "evaluations": self.evaluations,
            "best_params": self.best_params,
            "best_score": self.best_score,
            "pending": self._pending,
            "rng": copy.deepcopy(self.rng.bit_generator.state),
        }
        state["own"] = {k: copy.deepcopy(getattr(self, k)) for k in self.state_attrs}
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`; ValueError naming the field when the base's part does not fit
        (wrong name, type or shape), before anything is changed."""
        if not isinstance(state, dict):
            raise ValueError(f"state is a {type(state).__name__}, not a dict")
        if state.get("name") != self.name:
            raise ValueError(f"state of optimizer {state.get('name')!r} cannot load into {self.name!r}")
        self._check_state(state)
        self.generation = state["generation"]
        self.evaluations = state["evaluations"]
        self.best_params = state["best_params"]
        self.best_score = state["best_score"]
        self._pending = state["pending"]
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])
        for k, v in state["own"].items():
            setattr(self, k, copy.deepcopy(v))

    def _check_state(self, state: dict) -> None:
        def count(key):
            v = state.get(key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{key!r} is {type(v).__name__} {v!r:.40}, expected a count >= 0")

        def params(key, ndim):
            v = state.get(key)
            if v is None:
                return
            if (not isinstance(v, np.ndarray) or v.dtype.kind not in "fi" or v.ndim != ndim
                    or v.shape[-1] != self.space.size or not np.all(np.isfinite(v))):
                what = f"array {v.dtype} {v.shape}" if isinstance(v, np.ndarray) else type(v).__name__
                raise ValueError(f"{key!r} is {what}, expected finite numbers of shape "
                                 f"{'(B, ' if ndim == 2 else '('}{self.space.size},)")

        for key in ("generation", "evaluations", "best_score", "best_params", "pending", "rng", "own"):
            if key not in state:
                raise ValueError(f"no {key!r}")
        count("generation")
        count("evaluations")
        best = state["best_score"]
        if isinstance(best, bool) or not isinstance(best, (int, float, np.floating)) or np.isnan(best):
            raise ValueError(f"'best_score' is {type(best).__name__}, expected a number")
        params("best_params", 1)
        params("pending", 2)
        if not isinstance(state["rng"], dict) or not isinstance(state["own"], dict):
            raise ValueError("'rng' and 'own' must be dicts")
        unknown = set(state["own"]) - set(self.state_attrs)
        if unknown:
            raise ValueError(f"'own' holds {sorted(map(str, unknown))}, not attributes of {self.name!r}")
        self._check_own(state["own"])

    def _check_own(self, own: dict) -> None:
        """Raise ValueError when the subclass's saved attributes ``own`` (``state_attrs``) do not fit it."""

    # ------------------------------------------------------------------------------ subclass API
    @abc.abstractmethod
    def _ask(self) -> np.ndarray:
        """(B, P) candidates (clipped into bounds by ``ask``)."""

    @abc.abstractmethod
    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        """Update from (B, P) params, their finite (B,) scores, (B, M) measures and ``info`` (see ``tell``)."""
