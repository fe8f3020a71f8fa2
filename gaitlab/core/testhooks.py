"""Fault injection for gaitlab's own crash tests, inert in normal use.

A hook reads its variable (``GAITLAB_TEST_CRASH``, ``GAITLAB_TEST_KILL_WORKER``) only when
``GAITLAB_TESTING=1`` is set as well, so a stray variable cannot kill a real run.
"""

from __future__ import annotations

import os

ENABLE = "GAITLAB_TESTING"


def hook_spec(name: str) -> str | None:
    """The value of the test hook variable ``name``, or None unless ``GAITLAB_TESTING=1``."""
    if os.environ.get(ENABLE) != "1":
        return None
    return os.environ.get(name) or None
