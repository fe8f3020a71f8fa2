"""The ``dask`` executor: Dask distributed workers, each caching its simulator per episode spec."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from gaitlab.api.errors import ConfigError
from gaitlab.engine.executors.base import Executor
from gaitlab.engine.executors.workers import WorkerError


@dataclass(frozen=True)
class DaskConfig:
    """Options of the ``dask`` executor (``pip install 'gaitlab[dask]'``).

    Attributes:
        address: scheduler address (``tcp://host:8786``); empty starts a LocalCluster of ``workers``
            single-threaded worker processes here.
        chunks_per_worker: a batch is cut into ``workers x chunks_per_worker`` contiguous chunks.
        timeout: seconds to wait for the scheduler.
    """

    address: str = ""
    chunks_per_worker: int = 4
    timeout: float = 30.0

    def __post_init__(self):
        if self.chunks_per_worker < 1 or not self.timeout > 0:
            raise ValueError("chunks_per_worker must be >= 1 and timeout > 0")


class DaskExecutor(Executor):
    """Dask distributed: chunks of each batch run as tasks; workers cache their simulator per recipe.

    Dask reschedules the tasks of a worker that dies; a task that keeps killing workers ends in
    :class:`WorkerError`.
    """

    name = "dask"
    Config = DaskConfig
    remote = True

    @property
    def chunks_per_worker(self) -> int:
        return self.config.chunks_per_worker

    def __init__(self, config: Any = None, workers: int = 0):
        super().__init__(config, workers)
        self._client = None
        self._cluster = None

    @property
    def n_workers(self) -> int:
        if self._client is not None:
            n = sum(self._client.nthreads().values())
            if n:
                return n
        return self.workers

    def start(self) -> None:
        if self._client is not None:
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise ConfigError(f"executor 'dask' needs dask distributed: pip install 'gaitlab[dask]' ({exc})") from None
        import logging

        if self.config.address:
            try:
                self._client = Client(self.config.address, timeout=self.config.timeout)
            except OSError as exc:
                raise ConfigError(f"executor 'dask': cannot reach the scheduler at {self.config.address!r}: "
                                  f"{exc}") from None
        else:
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self._client = Client(self._cluster)

    def map(self, fn: Callable, items: Iterable) -> list:
        from distributed import KilledWorker

        self.start()
        futures = self._client.map(fn, list(items), pure=False)
        try:
            return self._client.gather(futures)
        except KilledWorker as exc:
            raise WorkerError(f"dask workers kept dying on the same chunk: {exc}") from exc

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def describe(self) -> str:
        where = self.config.address or "a LocalCluster"
        return f"dask on {where} ({self.n_workers} workers)"


