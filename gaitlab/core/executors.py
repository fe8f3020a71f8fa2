"""Executors: where the episodes of a population run.

* ``serial``: one episode after another in this process (a batching backend gets one thread).
* ``threads``: the backend's own batched thread pool in this process (MuJoCo: ``mujoco.rollout`` on
  ``workers`` threads). Needs a backend whose ``capabilities`` declare ``batch`` and ``threads``.
* ``processes``: a pool of worker processes. Each worker builds its backend and model **once**, from
  a picklable :class:`~gaitlab.core.episode.EpisodeSpec` (its "recipe"), and is reused for every generation. A worker that dies (killed, a
  segfault in an engine) breaks the pool: it is rebuilt and the batch retried once; a second death
  raises :class:`WorkerError`, which a run turns into a clean stop with its last checkpoint intact.
* ``dask``: Dask distributed workers (a scheduler at ``address``, or a LocalCluster started here);
  each worker builds its simulator once, cached per recipe (see :func:`worker_evaluator`).

Remote executors (``processes``, ``dask``) get the population from :class:`~gaitlab.core.evaluate.
Evaluator`, split into contiguous chunks (:func:`split_batch`); :meth:`Executor.evaluate` maps them
with :meth:`Executor.map` (``concurrent.futures`` style, results in order) and joins scores, failures
and Rollouts in order. Episodes are independent and deterministic, so scores are bit-identical
whatever the executor and the number of workers.

Engine-free: nothing here imports an engine; workers import theirs when they build the recipe.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gaitlab.core.episode import EpisodeSpec, build_episode
from gaitlab.core.errors import ConfigError, GaitlabError
from gaitlab.core.interfaces import Component

#: Environment hook for tests: ``"at=N"`` kills (SIGKILL) the worker that evaluates a chunk of the
#: N-th batch (0-based) and every later one; ``"at=N,once=PATH"`` does so only while PATH does not
#: exist (the dying worker creates it first), so the retry succeeds.
KILL_ENV = "GAITLAB_TEST_KILL_WORKER"


class WorkerError(GaitlabError):
    """Worker processes died twice on the same batch; the run stops (it can be resumed)."""

    exit_code = 3


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


# ------------------------------------------------------------------------------------------ recipe
#: What a worker rebuilds its evaluation from (an alias kept for plugins written against round one).
EvalRecipe = EpisodeSpec


def build_evaluator(spec: EpisodeSpec):
    """Build ``spec``'s episode in this worker -> its local Evaluator (see :func:`gaitlab.core.episode.build_episode`)."""
    return build_episode(spec).evaluator


# ---------------------------------------------------------------------------------- worker side
_local = threading.local()  # one simulator per worker thread (a Dask worker may run several threads)
_init_errors: dict[str, BaseException] = {}


def worker_evaluator(key: str, recipe: EpisodeSpec):
    """This worker thread's Evaluator for ``recipe``, built on first use and then reused.

    Keeps the two most recent recipes; older ones are closed.
    """
    cache = getattr(_local, "evaluators", None)
    if cache is None:
        cache = _local.evaluators = {}
    ev = cache.get(key)
    if ev is None:
        if key in _init_errors:
            raise _init_errors.pop(key)
        ev = build_evaluator(recipe)
        while len(cache) >= 2:
            old = cache.pop(next(iter(cache)))
            old.backend.close()
        cache[key] = ev
    return ev


def _init_worker(key: str, recipe: EpisodeSpec) -> None:
    """Process-pool initializer: build the simulator now. An error is kept and raised by the first task,
    so it reaches the caller as itself instead of as a broken pool. Ctrl-C is left to the parent, which
    stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        worker_evaluator(key, recipe)
    except BaseException as exc:  # noqa: BLE001 - re-raised by the first task
        _init_errors[key] = exc


@dataclass(frozen=True)
class ChunkTask:
    """One contiguous slice of a batch, evaluated by one worker."""

    key: str
    recipe: EpisodeSpec
    params: np.ndarray  # (b, P)
    duration: float | None
    with_rollout: bool
    batch: int  # the executor's batch counter (0, 1, ...)
    start: int  # index of the first row in the batch


def _maybe_die(batch: int) -> None:
    """Crash tests only (needs ``GAITLAB_TESTING=1``, see :mod:`gaitlab.core.testhooks`)."""
    from gaitlab.core.testhooks import hook_spec

    spec = hook_spec(KILL_ENV)
    if not spec:
        return
    from gaitlab.core.config import parse_kv

    opts = parse_kv(spec, KILL_ENV)
    if batch < int(opts.get("at", 0)):
        return
    marker = opts.get("once")
    if marker is not None:
        try:
            fd = os.open(str(marker), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)


def evaluate_chunk(task: ChunkTask) -> tuple[np.ndarray, list, Any, np.ndarray]:
    """Worker side: (scores (b,), failures, Rollout or None, measures (b, M)) of one chunk."""
    ev = worker_evaluator(task.key, task.recipe)
    _maybe_die(task.batch)
    res = ev(task.params, task.duration)
    return res.scores, res.failures, res.rollout if task.with_rollout else None, res.measures


def split_batch(n: int, parts: int) -> list[slice]:
    """``n`` rows as at most ``parts`` contiguous, non-empty slices of near-equal size, in order."""
    parts = max(1, min(int(parts), n))
    bounds = np.linspace(0, n, parts + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


# ------------------------------------------------------------------------------------- executors
class Executor(Component):
    """Where episodes run. ``workers``: processes or threads; 0 means one per core.

    Local executors (``remote = False``) run in this process through the backend; they only choose how
    many threads a batching backend uses (:meth:`backend_config`). Remote executors evaluate chunks of
    a batch in workers that rebuild the simulator from an :class:`~gaitlab.core.episode.EpisodeSpec` (:meth:`bind`).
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

    def chunks(self, n: int) -> list[slice]:
        """How a batch of ``n`` episodes is cut (contiguous slices, in order)."""
        per = getattr(self.config, "chunks_per_worker", 1)
        return split_batch(n, self.n_workers * per)

    def evaluate(self, params: np.ndarray, duration: float | None = None, with_rollout: bool = True):
        """Evaluate (B, P) ``params`` in the workers -> EvalResult with rows in order."""
        from gaitlab.core.evaluate import EvalResult
        from gaitlab.core.types import concat_rollouts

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


@dataclass(frozen=True)
class SerialConfig:
    """The ``serial`` executor has no options."""


class SerialExecutor(Executor):
    """Every episode in this process, one thread."""

    name = "serial"
    Config = SerialConfig

    def __init__(self, config: Any = None, workers: int = 0):
        super().__init__(config, workers)
        self.workers = 1


@dataclass(frozen=True)
class ThreadsConfig:
    """The ``threads`` executor has no options; ``workers`` sets the backend's threads."""


class ThreadsExecutor(Executor):
    """The backend's own batched thread pool (MuJoCo: ``mujoco.rollout`` on ``workers`` threads)."""

    name = "threads"
    Config = ThreadsConfig

    def local_threads(self, backend_cls) -> int | None:
        return self.workers

    def check_backend(self, backend_cls) -> None:
        if not (backend_cls.capabilities.batch and backend_cls.capabilities.threads):
            raise ConfigError(f"executor 'threads' needs a backend that batches episodes on threads; "
                              f"backend {backend_cls.name!r} does not: use --executor processes")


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


# ------------------------------------------------------------------------------------ resolution
def default_executor(backend_cls) -> str:
    """``threads`` for a backend that batches on threads (MuJoCo), else ``processes`` (PyBullet)."""
    if backend_cls.capabilities.batch and backend_cls.capabilities.threads:
        return "threads"
    return "processes"


def make_executor(registry, name: str, workers: int, config: dict | None, backend_cls) -> Executor:
    """The executor ``name`` (``"auto"`` or empty: :func:`default_executor`) for ``backend_cls``."""
    if not name or name == "auto":
        name = default_executor(backend_cls)
    cls = registry.get("executor", name)
    executor = cls(config, workers=workers)
    executor.check_backend(backend_cls)
    return executor
