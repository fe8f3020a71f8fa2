"""The ``processes`` executor: worker processes that build their simulator once."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from gaitlab.api.errors import ConfigError
from gaitlab.engine.executors.base import Executor
from gaitlab.engine.executors.workers import WorkerError, _init_worker


@dataclass(frozen=True)
class ProcessConfig:
    """Options of the ``processes`` executor.

    Attributes:
        start_method: multiprocessing start method; ``spawn`` gives workers a clean interpreter (no
            engine threads inherited from the parent).
        chunks_per_worker: a batch is cut into ``workers x chunks_per_worker`` contiguous chunks, so a
            worker that finishes early takes the next one.
        retries: times a batch is retried on a rebuilt pool after a worker died.
    """

    start_method: str = "spawn"
    chunks_per_worker: int = 4
    retries: int = 1

    def __post_init__(self):
        import multiprocessing

        if self.start_method not in multiprocessing.get_all_start_methods():
            raise ValueError(f"start_method {self.start_method!r} is not one of "
                             f"{', '.join(multiprocessing.get_all_start_methods())}")
        if self.chunks_per_worker < 1 or self.retries < 0:
            raise ValueError("chunks_per_worker must be >= 1 and retries >= 0")


class ProcessExecutor(Executor):
    """A pool of worker processes, each building its simulator once and reused across generations."""

    name = "processes"
    Config = ProcessConfig
    remote = True

    @property
    def chunks_per_worker(self) -> int:
        return self.config.chunks_per_worker

    def __init__(self, config: Any = None, workers: int = 0):
        super().__init__(config, workers)
        self._pool = None
        self._pool_key: str | None = None
        self.restarts = 0

    def start(self) -> None:
        if self.recipe is None:
            raise ConfigError("executor 'processes' has no recipe: call bind(recipe) first")
        key = self.recipe.key()
        if self._pool is not None and self._pool_key == key:
            return
        self._shutdown()
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context(self.config.start_method)
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
                                         initargs=(key, self.recipe))
        self._pool_key = key

    def map(self, fn: Callable, items: Iterable) -> list:
        from concurrent.futures.process import BrokenProcessPool

        items = list(items)
        error: BaseException | None = None
        for _attempt in range(self.config.retries + 1):
            if self._pool is None:
                self.start()
            try:
                return list(self._pool.map(fn, items))
            except BrokenProcessPool as exc:
                error = exc
                self._shutdown()
                self.restarts += 1
        times = "twice" if self.config.retries == 1 else f"{self.config.retries + 1} times"
        raise WorkerError(f"a worker process died {times} on the same batch (killed, out of memory or crashed "
                          f"in the engine)") from error

    def _shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None
        self._pool_key = None

    def close(self) -> None:
        self._shutdown()


