"""Shared fixtures: one backend instance of each engine per test session (they are reusable)."""

from __future__ import annotations

import os

import pytest

# 'gaitlab run' writes its run report at the end; the many tests that start runs do not need it (it costs
# seconds of plotting and rendering each). The report's own tests take this variable out of their env.
os.environ.setdefault("GAITLAB_NO_REPORT", "1")
# likewise the side-by-side clip of `gaitlab validate` (its own test takes GAITLAB_NO_CLIP out)
os.environ.setdefault("GAITLAB_NO_CLIP", "1")
# MuJoCo picks its OpenGL platform when it is first imported; gaitlab sets headless EGL before it imports
# mujoco, and so must a test module that imports mujoco itself at collection (pytest.importorskip).
os.environ.setdefault("MUJOCO_GL", "egl")

from gaitlab.robots import hexapod


@pytest.fixture(scope="session")
def robot():
    return hexapod()


@pytest.fixture(scope="session")
def mujoco_backend():
    from gaitlab.backends.mujoco import MujocoBackend

    with MujocoBackend() as be:
        yield be


@pytest.fixture(scope="session")
def pybullet_backend():
    from gaitlab.backends.pybullet import PybulletBackend

    with PybulletBackend() as be:
        yield be


@pytest.fixture(params=["mujoco", "pybullet"])
def backend(request):
    """Each engine in turn."""
    return request.getfixturevalue(f"{request.param}_backend")
