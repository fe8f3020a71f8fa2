"""Fault attribution: an exception raised inside a plugin's code names the plugin and its package.

A test plugin package ``gaitlab-faulty-plugin`` (a module on sys.path advertised as an entry point of a
distribution of that name) registers components that raise in ``ask``, ``tell``, ``trajectory``, a
defect's ``modify_targets``, a fitness, or return the wrong type from ``modify_robot``. Each ``gaitlab
run`` must end in exactly one line ``gaitlab: error: <kind> '<name>' (package <dist>) raised <Type>: <msg>``
with exit status 4; ``--debug`` gives the traceback.
"""

from __future__ import annotations

import pickle
import textwrap
import types

import pytest

from gaitlab.api.faults import EXIT_PLUGIN_FAULT, PluginFault
from gaitlab.engine import registry as plugins

PACKAGE = "gaitlab-faulty-plugin"

PLUGIN = textwrap.dedent('''
    import numpy as np

    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.api.defects import Defect
    from gaitlab.fitnesses.distance import DistanceFitness
    from gaitlab.api.hookspecs import hookimpl
    from gaitlab.optimizers.random_search import RandomSearch


    class AskBoom(RandomSearch):
        name = "ask-boom"

        def _ask(self):
            return 1 / 0


    class TellBoom(RandomSearch):
        name = "tell-boom"

        def _tell(self, params, scores, measures, info):
            raise KeyError("no such gene")


    class TrajectoryBoom(SinCosController):
        name = "traj-boom"

        def trajectory(self, params, t):
            raise RuntimeError("oscillator\\nexploded")


    class TargetsBoom(Defect):
        name = "targets-boom"

        def modify_targets(self, targets, t, robot):
            raise ValueError("bad servo")


    class RobotBad(Defect):
        name = "robot-bad"

        def modify_robot(self, robot):
            return 42


    class FitnessBoom(DistanceFitness):
        name = "fit-boom"

        def __call__(self, rollout):
            raise ArithmeticError("negative distance")


    class StopBoom(RandomSearch):
        name = "stop-boom"

        def stop(self):
            raise RuntimeError("no criterion")


    class DurationBad(RandomSearch):
        name = "duration-bad"

        def episode_duration(self, base):
            return "long"


    from gaitlab.optimizers.qlearning_gait import QLearningGait


    class LearnBoom(QLearningGait):
        name = "learn-boom"

        def learn(self, env):
            raise IndexError("q-table too small")


    @hookimpl
    def gaitlab_register_optimizers(register):
        register("ask-boom", AskBoom)
        register("tell-boom", TellBoom)
        register("stop-boom", StopBoom)
        register("duration-bad", DurationBad)
        register("learn-boom", LearnBoom)


    @hookimpl
    def gaitlab_register_controllers(register):
        register("traj-boom", TrajectoryBoom)


    @hookimpl
    def gaitlab_register_defects(register):
        register("targets-boom", TargetsBoom)
        register("robot-bad", RobotBad)


    @hookimpl
    def gaitlab_register_fitnesses(register):
        register("fit-boom", FitnessBoom)
''')


@pytest.fixture
def faulty(tmp_path, monkeypatch):
    (tmp_path / "gaitlab_faulty_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()

    def load():
        import gaitlab_faulty_plugin

        return gaitlab_faulty_plugin

    fake = types.SimpleNamespace(name="faulty", dist=types.SimpleNamespace(name=PACKAGE), load=load)
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [fake])
    return tmp_path


BASE = ["run", "--generations", "2", "--duration", "0.5", "--executor", "serial", "--quiet"]
CASES = {
    "ask": (["--optimizer", "ask-boom", "--pop-size", "4"], "optimizer 'ask-boom'", "ZeroDivisionError: division by zero"),
    "tell": (["--optimizer", "tell-boom", "--pop-size", "4"], "optimizer 'tell-boom'", "KeyError: 'no such gene'"),
    "trajectory": (["--controller", "traj-boom", "--pop-size", "4"], "controller 'traj-boom'",
                   "RuntimeError: oscillator exploded"),
    "defect-hook": (["--defect", "targets-boom", "--pop-size", "4"], "defect 'targets-boom'", "ValueError: bad servo"),
    "fitness": (["--fitness", "fit-boom", "--pop-size", "4"], "fitness 'fit-boom'", "ArithmeticError: negative distance"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_raising_plugin_is_named_with_its_package(faulty, tmp_path, capsys, case):
    from gaitlab.cli import main

    extra, who, what = CASES[case]
    rc = main([*BASE, *extra, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == EXIT_PLUGIN_FAULT == 4, err
    assert err == f"gaitlab: error: {who} (package {PACKAGE}) raised {what}", err
    assert not (tmp_path / "run").exists(), "a run that failed in its first generation left its folder"


LOOP_CASES = {  # calls the run loop makes on an optimizer besides ask / tell (exit 4, the plugin named)
    "stop": (["--optimizer", "stop-boom", "--pop-size", "4"],
             f"optimizer 'stop-boom' (package {PACKAGE}) raised RuntimeError: no criterion"),
    "episode_duration": (["--optimizer", "duration-bad", "--pop-size", "4"],
                         f"optimizer 'duration-bad' (package {PACKAGE}) returned 'long' from episode_duration, "
                         f"expected a positive number of seconds"),
    "learn": (["--optimizer", "learn-boom", "--optimizer-opt", "episodes_per_generation=1"],
              f"optimizer 'learn-boom' (package {PACKAGE}) raised IndexError: q-table too small"),
}


@pytest.mark.parametrize("case", list(LOOP_CASES))
def test_the_run_loops_other_calls_into_an_optimizer_are_guarded(faulty, tmp_path, capsys, case):
    from gaitlab.cli import main
    from gaitlab.runs.store import run_summary

    extra, expected = LOOP_CASES[case]
    rc = main([*BASE, *extra, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == 4 and err == f"gaitlab: error: {expected}", err
    if case == "stop":  # stop() runs after the first generation was recorded: the folder is kept, resumable
        assert run_summary(tmp_path / "run")["state"] == "failed"
    else:
        assert not (tmp_path / "run").exists()


def test_a_wrong_return_value_of_a_defect_is_named(faulty, tmp_path, capsys):
    from gaitlab.cli import main

    rc = main([*BASE, "--defect", "robot-bad", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == 4 and err == (f"gaitlab: error: defect 'robot-bad' (package {PACKAGE}) returned int from "
                               f"modify_robot, expected a RobotSpec"), err


def test_debug_shows_the_plugins_traceback(faulty, tmp_path, capsys):
    from gaitlab.cli import main

    rc = main(["--debug", *BASE, "--optimizer", "ask-boom", "--pop-size", "4", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 4
    assert "Traceback" in err and "return 1 / 0" in err and "gaitlab_faulty_plugin.py" in err


def test_faults_cross_process_boundaries_intact():
    fault = PluginFault("fitness", "x", "pkg", "raised ValueError: v")
    back = pickle.loads(pickle.dumps(fault))
    assert str(back) == str(fault) == "fitness 'x' (package pkg) raised ValueError: v" and back.exit_code == 4



HOOKS = textwrap.dedent('''
    import warnings

    from gaitlab.api.hookspecs import hookimpl


    @hookimpl
    def gaitlab_generation_done(run, record):
        warnings.warn("careful with generation %d" % record["generation"])
        raise RuntimeError("logger offline")
''')


def test_warnings_of_hooks_go_to_stderr_prefixed(tmp_path, monkeypatch, capsys):
    from gaitlab.cli import main

    (tmp_path / "gaitlab_noisy_hooks.py").write_text(HOOKS)
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()

    def load():
        import gaitlab_noisy_hooks

        return gaitlab_noisy_hooks

    fake = types.SimpleNamespace(name="noisy", dist=types.SimpleNamespace(name="noisy-pkg"), load=load)
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [fake])
    rc = main([*BASE, "--generations", "1", "--pop-size", "4", "--out", str(tmp_path / "run")])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "gaitlab: warning" not in out and "careful" not in out
    lines = err.strip().splitlines()
    assert "gaitlab: warning: UserWarning: careful with generation 0" in lines, lines
    assert ("gaitlab: warning: plugin 'noisy' failed in gaitlab_generation_done: RuntimeError: logger offline"
            in lines), lines
