"""A run builds its robot, its executors and its variants once: counted by a plugin registered through the
plugin manager (a robot factory and an executor that count their calls) on real engines."""

from __future__ import annotations

import importlib.metadata
import sys
import textwrap

import pytest

from gaitlab.engine import registry as plugins

PLUGIN = "counting_gaitlab_plugin"


@pytest.fixture
def counting(tmp_path, monkeypatch):
    """The counting plugin's module (its ``COUNTS``), advertised as an entry point; the calls of
    :func:`gaitlab.engine.multi.run_variants` counted too (``COUNTS["variants"]``)."""
    (tmp_path / f"{PLUGIN}.py").write_text(textwrap.dedent('''
        from gaitlab.api.hookspecs import hookimpl
        from gaitlab.engine.executors.local import SerialExecutor
        from gaitlab.robots.spec import hexapod

        COUNTS = {"robot": 0, "executor": 0, "variants": 0}


        def counted_hexapod():
            COUNTS["robot"] += 1
            return hexapod()


        class CountedSerial(SerialExecutor):
            name = "counted-serial"

            def __init__(self, *args, **kwargs):
                COUNTS["executor"] += 1
                super().__init__(*args, **kwargs)


        @hookimpl
        def gaitlab_register_robots(register):
            register("counted-hexapod", counted_hexapod, description="the hexapod, its builds counted")


        @hookimpl
        def gaitlab_register_executors(register):
            register("counted-serial", CountedSerial, description="serial, its constructions counted")
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()
    monkeypatch.setattr(plugins, "_entry_points",
                        lambda: real + [importlib.metadata.EntryPoint("counting", PLUGIN, "gaitlab")])
    module = importlib.import_module(PLUGIN)
    from gaitlab.engine import multi

    run_variants = multi.run_variants

    def counted(cfg):
        module.COUNTS["variants"] += 1
        return run_variants(cfg)

    monkeypatch.setattr(multi, "run_variants", counted)
    yield module
    sys.modules.pop(PLUGIN, None)


def _run(tmp_path, **fields):
    from gaitlab.runs import RunConfig, start_run

    cfg = RunConfig(robot="counted-hexapod", executor="counted-serial", generations=2, duration=0.3,
                    optimizer_config={"pop_size": 4}, **fields)
    return start_run(cfg, out=tmp_path / "run")


def test_a_run_builds_its_robot_and_executor_once(tmp_path, counting):
    """A run searched at fast fidelity: built, budget-checked, run, re-scored at reference on the same robot."""
    result = _run(tmp_path, fidelity="fast", scenario="S1")
    assert result.generations == 2 and result.reference_score is not None
    assert counting.COUNTS == {"robot": 1, "executor": 1, "variants": 0}


def test_a_multi_engine_run_builds_its_robot_and_variants_once(tmp_path, counting):
    """Two engines: one robot, one variant list, one executor per engine."""
    result = _run(tmp_path, backend="mujoco,pybullet")
    assert result.generations == 2
    assert counting.COUNTS == {"robot": 1, "executor": 2, "variants": 1}
