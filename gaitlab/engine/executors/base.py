"""The Executor interface: where the episodes of a population run."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, ClassVar

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Component
from gaitlab.engine.episode import EpisodeSpec
from gaitlab.engine.executors.workers import ChunkTask, available_cores, evaluate_chunk, split_batch


# ------------------------------------------------------------------------------------- executors
class Executor(Component):
    """Where episodes run. ``workers``: processes or threads; 0 means one per core.

    Local executors (``remote = False``) run in this process through the backend; they only choose how
    many threads a batching backend uses (:meth:`backend_config`). Remote executors evaluate chunks of
    a batch in workers that rebuild the simulator from an :class:`~gaitlab.engine.episode.EpisodeSpec` (:meth:`bind`).
    """

    kind = "executor"
    remote: ClassVar[bool] = False

    def __init__(self, config: Any = None, workers: int = 0):
        self._init_config(config)
        if workers < 0:
            raise ConfigError(f"executor {self.name!r}: workers must be >= 0 (0: one per core), got {workers}")
        self.workers = int(workers) or available_cores()
        self.recipe: EpisodeSpec | None = None
        self.batches = 0

    @property
    def n_workers(self) -> int:
        return self.workers

    # ---------------------------------------------------------------------------- local side
    def local_threads(self, backend_cls) -> int | None:
        """Threads of the backend built in this process (None: leave its default)."""
        return 1

    def backend_config(self, backend_cls, config: dict | None) -> dict:
        """The options of the backend built in this process, given the user's ``config``.

        A backend option named ``threads`` is set from :meth:`local_threads` unless the user set it.
        """
        out = dict(config or {})
        threads = self.local_threads(backend_cls)
        if threads is not None and "threads" not in out and backend_cls.capabilities.threads:
            out["threads"] = threads
        return out

    def worker_backend_config(self, backend_cls, config: dict | None) -> dict:
        """The backend options of each remote worker: one thread each (workers already fill the cores)."""
        out = dict(config or {})
        if "threads" not in out and backend_cls.capabilities.threads:
            out["threads"] = 1
        return out

    def check_backend(self, backend_cls) -> None:
        """Raise ConfigError if this executor cannot drive ``backend_cls``."""

    # ---------------------------------------------------------------------------- remote side
    def bind(self, recipe: EpisodeSpec) -> Executor:
        """Give a remote executor the recipe its workers build (they start on the first batch)."""
        self.recipe = recipe
        return self

    def start(self) -> None:
        """Start the workers (idempotent)."""

    def map(self, fn: Callable, items: Iterable) -> list:
        """``[fn(x) for x in items]``, in order; remote executors run the calls in their workers."""
        return [fn(x) for x in items]

    @property
    def chunks_per_worker(self) -> int:
        """Chunks a batch is cut into per worker (1; remote executors: their ``chunks_per_worker`` option)."""
        return 1

    def chunks(self, n: int) -> list[slice]:
        """How a batch of ``n`` episodes is cut (contiguous slices, in order)."""
        return split_batch(n, self.n_workers * self.chunks_per_worker)

    def evaluate(self, params: np.ndarray, duration: float | None = None, with_rollout: bool = True):
        """Evaluate (B, P) ``params`` in the workers -> EvalResult with rows in order."""
        from gaitlab.api.types import concat_rollouts
        from gaitlab.engine.evaluate import EvalResult

        if self.recipe is None:
            raise ConfigError(f"executor {self.name!r} has no recipe: call bind(recipe) first")
        self.start()
        key = self.recipe.key()
        batch = self.batches
        self.batches += 1
        tasks = [ChunkTask(key, self.recipe, np.ascontiguousarray(params[s]), duration, with_rollout, batch, s.start)
                 for s in self.chunks(params.shape[0])]
        parts = self.map(evaluate_chunk, tasks)
        scores = np.concatenate([p[0] for p in parts])
        failures = [f for p in parts for f in p[1]]
        rollout = concat_rollouts([p[2] for p in parts]) if with_rollout else None
        measures = np.concatenate([p[3] for p in parts], axis=0)
        return EvalResult(scores=scores, rollout=rollout, failures=failures, measures=measures)

    def close(self) -> None:
        """Stop the workers (idempotent)."""

    def describe(self) -> str:
        return f"{self.name} ({self.n_workers} worker{'s' if self.n_workers != 1 else ''})"

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


