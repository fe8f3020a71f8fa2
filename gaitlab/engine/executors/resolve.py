"""Which executor a run uses."""

from __future__ import annotations

from gaitlab.engine.executors.base import Executor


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
