"""Executors: where the episodes of a population run.

* ``serial``: one episode after another in this process (a batching backend gets one thread).
* ``threads``: the backend's own batched thread pool in this process (MuJoCo: ``mujoco.rollout`` on
  ``workers`` threads). Needs a backend whose ``capabilities`` declare ``batch`` and ``threads``.
* ``processes``: a pool of worker processes. Each worker builds its backend and model **once**, from
  a picklable :class:`~gaitlab.engine.episode.EpisodeSpec` (its "recipe"), and is reused for every generation. A worker that dies (killed, a
  segfault in an engine) breaks the pool: it is rebuilt and the batch retried once; a second death
  raises :class:`WorkerError`, which a run turns into a clean stop with its last checkpoint intact.
* ``dask``: Dask distributed workers (a scheduler at ``address``, or a LocalCluster started here);
  each worker builds its simulator once, cached per recipe (see :func:`worker_evaluator`).

Remote executors (``processes``, ``dask``) get the population from :class:`~gaitlab.engine.evaluate.
Evaluator`, split into contiguous chunks (:func:`split_batch`); :meth:`Executor.evaluate` maps them
with :meth:`Executor.map` (``concurrent.futures`` style, results in order) and joins scores, failures
and Rollouts in order. Episodes are independent and deterministic, so scores are bit-identical
whatever the executor and the number of workers.

Engine-free: nothing here imports an engine; workers import theirs when they build the recipe.
"""

from gaitlab.engine.executors.base import Executor
from gaitlab.engine.executors.dask_cluster import DaskConfig, DaskExecutor
from gaitlab.engine.executors.local import SerialConfig, SerialExecutor, ThreadsConfig, ThreadsExecutor
from gaitlab.engine.executors.processes import ProcessConfig, ProcessExecutor
from gaitlab.engine.executors.resolve import default_executor, make_executor
from gaitlab.engine.executors.workers import (
    ChunkTask,
    EvalRecipe,
    WorkerError,
    available_cores,
    build_evaluator,
    evaluate_chunk,
    split_batch,
    worker_evaluator,
)

__all__ = ["ChunkTask", "DaskConfig", "DaskExecutor", "EvalRecipe", "Executor", "ProcessConfig",
           "ProcessExecutor", "SerialConfig", "SerialExecutor", "ThreadsConfig", "ThreadsExecutor", "WorkerError",
           "available_cores", "build_evaluator", "default_executor", "evaluate_chunk", "make_executor",
           "split_batch", "worker_evaluator"]
