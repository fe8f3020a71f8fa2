"""Fault injection for gaitlab's crash tests, from outside gaitlab's code.

gaitlab's own modules hold no test hooks. The crash tests put this folder on ``PYTHONPATH`` (then its
``sitecustomize.py`` calls :func:`install` in every Python process started with it, the worker processes
of an executor included) and set:

* ``GAITLAB_TEST_CRASH=POINT[@N]``: the process SIGKILLs itself the N-th time (default 1) it passes
  ``POINT``: ``checkpoint`` (the new ``checkpoint.json`` written to its temp file and synced, not yet
  renamed: :func:`gaitlab.formats.plaindata.write_bytes_atomic`'s ``before_rename``) or ``metrics`` (half
  of a ``metrics.jsonl`` line written and synced: :meth:`gaitlab.runs.store.RunStore.append_metrics`).
* ``GAITLAB_TEST_KILL_WORKER=at=N[,once=PATH]``: the worker process that evaluates a chunk of the N-th
  batch (0-based) of an executor, or of any later one, SIGKILLs itself before evaluating it; with
  ``once=PATH`` only while PATH does not exist (the dying worker creates it), so the retry succeeds.
  The parent maps :func:`evaluate_chunk_or_die` instead of ``evaluate_chunk`` (it pickles by reference
  to this module, which the workers import from the same ``sys.path``).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

CRASH = "GAITLAB_TEST_CRASH"
KILL_WORKER = "GAITLAB_TEST_KILL_WORKER"
_passes: dict[str, int] = {}


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _passed(point: str) -> bool:
    """True when this pass of ``point`` is the one ``GAITLAB_TEST_CRASH`` names."""
    spec = os.environ.get(CRASH, "")
    name, _, nth = spec.partition("@")
    if name != point:
        return False
    _passes[point] = _passes.get(point, 0) + 1
    return _passes[point] == int(nth or 1)


def evaluate_chunk_or_die(task):
    """:func:`gaitlab.engine.executors.workers.evaluate_chunk`, after dying as ``GAITLAB_TEST_KILL_WORKER`` says."""
    from gaitlab.api.config import parse_kv
    from gaitlab.engine.executors import workers

    opts = parse_kv(os.environ.get(KILL_WORKER, ""), KILL_WORKER)
    if opts and task.batch >= int(opts.get("at", 0)):
        marker = opts.get("once")
        if marker is None:
            _die()
        try:
            os.close(os.open(str(marker), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            pass
        else:
            _die()
    return workers.evaluate_chunk(task)


def install_worker_kill() -> None:
    """Make executors map :func:`evaluate_chunk_or_die` (in the process that owns the executor)."""
    from gaitlab.engine.executors import base

    base.evaluate_chunk = evaluate_chunk_or_die


def install_crash_points() -> None:
    from gaitlab.formats import plaindata
    from gaitlab.runs.store import METRICS, RunStore

    real_write = plaindata.write_bytes_atomic

    def write_bytes_atomic(path, data, before_rename=None):
        if Path(path).name == "checkpoint.json" and _passed("checkpoint"):
            before_rename = lambda _path: _die()  # noqa: E731
        real_write(path, data, before_rename)

    plaindata.write_bytes_atomic = write_bytes_atomic
    real_append = RunStore.append_metrics

    def append_metrics(self, record):
        if not _passed("metrics"):
            return real_append(self, record)
        import json

        line = json.dumps(record) + "\n"
        with open(self.path / METRICS, "a", encoding="utf-8") as f:
            f.write(line[: len(line) // 2])  # a line torn by the kill
            f.flush()
            os.fsync(f.fileno())
        _die()

    RunStore.append_metrics = append_metrics


def install() -> None:
    """Install what the environment asks for (nothing when neither variable is set)."""
    if os.environ.get(CRASH):
        install_crash_points()
    if os.environ.get(KILL_WORKER):
        install_worker_kill()
