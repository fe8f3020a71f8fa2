"""Shared fixtures: one backend instance of each engine per test session (they are reusable), and the
test-only ``absurd-gains`` defect plugin."""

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


@pytest.fixture
def absurd_gains(tmp_path, monkeypatch):
    """The registry finds the test-only defect ``absurd-gains`` (servo gains that blow up the physics;
    tests/plugin_sources.py) through a fake entry point, as a third party's plugin."""
    import importlib.metadata

    from plugin_sources import ABSURD_GAINS  # tests/ is on sys.path

    from gaitlab.engine import registry as plugins

    (tmp_path / "absurd_gains_plugin.py").write_text(ABSURD_GAINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()
    fake = importlib.metadata.EntryPoint("absurd-gains", "absurd_gains_plugin", "gaitlab")
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [fake])
