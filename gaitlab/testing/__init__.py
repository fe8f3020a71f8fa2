"""Contract checks for plugin authors: call them from your own test suite.

``check_backend``, ``check_controller``, ``check_optimizer``, ``check_defect`` each raise
``AssertionError`` with a message naming the broken rule. gaitlab's built-ins pass them in its tests.
"""

from __future__ import annotations

from gaitlab.api._lazy import lazy_names

_CHECKS = {
    "check_backend": "gaitlab.testing.backends",
    "check_controller": "gaitlab.testing.controllers",
    "check_optimizer": "gaitlab.testing.optimizers",
    "check_defect": "gaitlab.testing.defects",
}

__all__ = sorted(_CHECKS)

__getattr__, __dir__ = lazy_names(__name__, _CHECKS, globals())
