"""Contract checks for plugin authors: call them from your own test suite.

``check_backend``, ``check_controller``, ``check_optimizer``, ``check_defect`` each raise
``AssertionError`` with a message naming the broken rule. gaitlab's built-ins pass them in its tests.
"""

from __future__ import annotations

import importlib

_CHECKS = {
    "check_backend": "gaitlab.testing.backends",
    "check_controller": "gaitlab.testing.controllers",
    "check_optimizer": "gaitlab.testing.optimizers",
    "check_defect": "gaitlab.testing.defects",
}

__all__ = list(_CHECKS)


def __getattr__(name: str):
    if name in _CHECKS:
        return getattr(importlib.import_module(_CHECKS[name]), name)
    raise AttributeError(f"module 'gaitlab.testing' has no attribute {name!r}")
