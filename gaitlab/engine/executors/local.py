"""Executors in this process: ``serial`` and the backend's own ``threads``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gaitlab.api.errors import ConfigError
from gaitlab.engine.executors.base import Executor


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


