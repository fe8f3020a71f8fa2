"""Package attributes loaded on first use: a package names where each public name lives, and importing
the package imports none of them until one is asked for (so ``gaitlab --help`` stays fast)."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_names(package: str, homes: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """The ``__getattr__`` and ``__dir__`` of ``package``: name -> ``vars(import_module(homes[name]))[name]``,
    cached in ``namespace`` (the package's ``globals()``) once loaded."""

    def __getattr__(name: str):
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = vars(importlib.import_module(homes[name]))[name]
        namespace[name] = value
        return value

    def __dir__():
        return sorted(homes)

    return __getattr__, __dir__
