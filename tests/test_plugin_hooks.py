"""Registration hooks not covered elsewhere, exercised through a plugin module advertised as an entry
point: a controller (``gaitlab_register_controllers``), an executor (``gaitlab_register_executors``)
and a command (``gaitlab_register_commands``)."""

from __future__ import annotations

import importlib.metadata
import textwrap

import numpy as np
import pytest

from gaitlab.engine import registry as plugins

PLUGIN = textwrap.dedent('''
    import click

    from gaitlab.controllers.sine import SineController
    from gaitlab.engine.executors import SerialExecutor
    from gaitlab.api.hookspecs import hookimpl

    CALLS = []


    class HalfSine(SineController):
        """The sine law at half amplitude."""

        name = "half-sine"

        def _trajectory(self, params, t):
            return 0.5 * super()._trajectory(params, t)


    class CountingExecutor(SerialExecutor):
        name = "counting"

        def map(self, fn, items):
            CALLS.append("map")
            return super().map(fn, items)


    @hookimpl
    def gaitlab_register_controllers(register):
        register("half-sine", HalfSine, description="test: sine at half amplitude")


    @hookimpl
    def gaitlab_register_executors(register):
        register("counting", "hook_test_plugin:CountingExecutor", description="test: serial, counted")


    @hookimpl
    def gaitlab_register_commands(cli):
        @cli.command("hook-test-hello")
        @click.argument("who")
        def hello(who):
            """Say hello."""
            click.echo(f"hello {who}")
''')


@pytest.fixture
def hook_plugin(tmp_path, monkeypatch):
    (tmp_path / "hook_test_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()
    fake = importlib.metadata.EntryPoint("hook-test", "hook_test_plugin", "gaitlab")
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [fake])
    monkeypatch.delenv("GAITLAB_NO_PLUGIN_COMMANDS", raising=False)
    import hook_test_plugin

    return hook_test_plugin


def test_gaitlab_register_controllers_adds_a_usable_controller(hook_plugin):
    from gaitlab.robots import hexapod
    from gaitlab.testing import check_controller

    registry = plugins.get_registry()
    assert "hook-test" in registry.plugins and not registry.failures
    cls = registry.get("controller", "half-sine")
    ctrl = cls(hexapod())
    base = registry.get("controller", "sine")(hexapod())
    p = base.space.sample(np.random.default_rng(0), 2)
    t = 0.01 * np.arange(50)
    np.testing.assert_allclose(ctrl._trajectory(p, t), 0.5 * base._trajectory(p, t))
    check_controller(ctrl)


def test_gaitlab_register_executors_adds_an_executor_a_run_uses(hook_plugin, tmp_path):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    registry = plugins.get_registry()
    assert "counting" in registry.names("executor")
    result = start_run(RunConfig(executor="counting", generations=1, duration=0.2), out=tmp_path / "run")
    assert result.generations == 1
    assert '"counting"' in (tmp_path / "run" / "config.json").read_text()


def test_gaitlab_register_commands_adds_a_cli_command(hook_plugin, capsys):
    from gaitlab.cli import cli, main

    try:
        assert main(["hook-test-hello", "world"]) == 0
        assert "hello world" in capsys.readouterr().out
    finally:
        cli.commands.pop("hook-test-hello", None)
