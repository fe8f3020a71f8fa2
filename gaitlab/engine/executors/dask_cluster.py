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
        worker_timeout: seconds a batch waits with no worker connected to the scheduler (all of them killed, or
            their machines lost) before the run stops with :class:`WorkerError` (exit 3, resumable); a worker
            that joins in time takes the batch over.
    """

    address: str = ""
    chunks_per_worker: int = 4
    timeout: float = 30.0
    worker_timeout: float = 60.0

    def __post_init__(self):
        if self.chunks_per_worker < 1 or not 0 < self.timeout < 1e6 or not 0 < self.worker_timeout < 1e6:
            raise ValueError("chunks_per_worker must be >= 1, timeout and worker_timeout in (0, 1e6) s")


class DaskExecutor(Executor):
    """Dask distributed: chunks of each batch run as tasks; workers cache their simulator per recipe.

    A worker that dies (killed, its machine lost) takes nothing with it: the scheduler gives its chunks to the
    workers that are left, and each chunk's result is gathered once, so no episode is counted twice and the
    scores are those of a local run. With no worker left for ``worker_timeout`` seconds, or a chunk that keeps
    killing workers (Dask's ``allowed-failures``), the batch ends in :class:`WorkerError`.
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
            self._wait_for(futures)
            return self._client.gather(futures)
        except KilledWorker as exc:
            raise WorkerError(f"dask workers kept dying on the same chunk: {exc}") from exc
        except WorkerError:
            self._client.cancel(futures)
            raise

    def _wait_for(self, futures: list) -> None:
        """Until every future is finished (done or failed), checking that some worker is left to run them."""
        import time

        from distributed import wait

        alone_since = None
        while True:
            try:
                wait(futures, timeout=0.5)
                return
            except TimeoutError:
                pass
            try:
                workers = len(self._client.nthreads())
            except OSError as exc:  # the scheduler itself is gone
                raise WorkerError(f"lost the dask scheduler at {self._where()} ({exc})") from None
            if workers:
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
            elif time.monotonic() - alone_since > self.config.worker_timeout:
                raise WorkerError(f"no dask worker is left at {self._where()} (none for "
                                  f"{self.config.worker_timeout:g} s)")

    def _where(self) -> str:
        return repr(self.config.address) if self.config.address else "the LocalCluster"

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


