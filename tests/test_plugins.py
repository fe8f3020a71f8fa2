"""Plugin discovery: entry points, lazy loading, isolation of broken plugins, env switches."""

from __future__ import annotations

import importlib.metadata
import inspect
import json
import subprocess
import sys
import textwrap

import pytest

from gaitlab.api import hookspecs
from gaitlab.api.errors import PluginError
from gaitlab.engine import registry as plugins


def test_builtins_come_through_the_entry_point_group():
    eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group="gaitlab")}
    assert eps.get("builtin") == "gaitlab.plugins"
    registry = plugins.get_registry()
    assert registry.plugins["builtin"] == "gaitlab"
    assert {"mujoco", "pybullet"} <= set(registry.names("backend"))
    assert "sincos" in registry.names("controller")
    assert "ga" in registry.names("optimizer")
    assert "distance" in registry.names("fitness")
    assert not registry.failures


def test_every_hookspec_is_documented_and_every_register_hook_has_a_kind():
    specs = {n for n, f in inspect.getmembers(hookspecs, inspect.isfunction) if n.startswith("gaitlab_")}
    for name in specs:
        assert getattr(hookspecs, name).__doc__, f"{name} has no docstring"
    assert set(hookspecs.REGISTER_HOOKS.values()) <= specs


def test_registration_is_lazy_no_engine_imported():
    code = ("import sys; from gaitlab.engine.registry import get_registry; r = get_registry(); "
            "print([m for m in ('mujoco', 'dm_control', 'pybullet') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stderr


@pytest.fixture
def fake_plugins(tmp_path, monkeypatch):
    """Two plugin modules on sys.path, advertised as entry points: one works, one raises on import."""
    (tmp_path / "good_gaitlab_plugin.py").write_text(textwrap.dedent('''
        from gaitlab.api.hookspecs import hookimpl

        @hookimpl
        def gaitlab_register_backends(register):
            register("warp-sim", "no_such_engine_module.sim:Backend", requires=("no_such_engine_module",),
                     description="needs an engine that is not installed")

        @hookimpl
        def gaitlab_register_fitnesses(register):
            from gaitlab.fitnesses.distance import DistanceFitness
            register("distance2", DistanceFitness, description="a class, not a string")
    '''))
    (tmp_path / "broken_gaitlab_plugin.py").write_text("raise RuntimeError('kaboom at import')\n")
    (tmp_path / "bad_register_plugin.py").write_text(textwrap.dedent('''
        from gaitlab.api.hookspecs import hookimpl

        @hookimpl
        def gaitlab_register_optimizers(register):
            raise ValueError("cannot register")
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()
    fake = [importlib.metadata.EntryPoint(n, v, "gaitlab") for n, v in
            [("good", "good_gaitlab_plugin"), ("broken", "broken_gaitlab_plugin"), ("badreg", "bad_register_plugin")]]
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + fake)
    return tmp_path


def test_broken_plugins_are_reported_and_the_rest_work(fake_plugins):
    registry = plugins.get_registry()
    failed = {f.plugin: f for f in registry.failures}
    assert set(failed) == {"broken", "badreg"}
    assert "kaboom at import" in failed["broken"].error and failed["broken"].stage == "import"
    assert "cannot register" in failed["badreg"].error
    # built-ins and the good plugin still work
    assert registry.get("optimizer", "ga").name == "ga"
    assert registry.get("fitness", "distance2").name == "distance"
    spec = registry.spec("backend", "warp-sim")
    assert spec.status() == (False, "missing module no_such_engine_module")
    with pytest.raises(PluginError, match="warp-sim.*not usable"):
        registry.get("backend", "warp-sim")
    with pytest.raises(PluginError, match="unknown optimizer 'nope'.*failed to load: broken, badreg"):
        registry.get("optimizer", "nope")


def test_disable_and_load_only(fake_plugins, monkeypatch):
    monkeypatch.setenv("GAITLAB_DISABLE_PLUGINS", "broken,badreg")
    registry = plugins.get_registry()
    assert not registry.failures and "warp-sim" in registry.names("backend")
    monkeypatch.delenv("GAITLAB_DISABLE_PLUGINS")
    monkeypatch.setenv("GAITLAB_LOAD_PLUGINS", "good")
    registry = plugins.get_registry()
    assert not registry.failures and "warp-sim" in registry.names("backend") and "ga" in registry.names("optimizer")


def test_duplicate_names_are_rejected(fake_plugins, tmp_path, monkeypatch):
    (tmp_path / "dup_plugin.py").write_text(textwrap.dedent('''
        from gaitlab.api.hookspecs import hookimpl

        @hookimpl
        def gaitlab_register_backends(register):
            register("mujoco", "x:y")
    '''))
    real = plugins._entry_points()
    monkeypatch.setattr(plugins, "_entry_points", lambda: real + [importlib.metadata.EntryPoint("dup", "dup_plugin", "gaitlab")])
    registry = plugins.get_registry()
    assert any(f.plugin == "dup" and "already registered" in f.error for f in registry.failures)
    assert registry.spec("backend", "mujoco").plugin == "builtin"


def test_plugins_command_lists_every_component_and_unusable_ones(fake_plugins):
    from click.testing import CliRunner

    from gaitlab.cli import cli

    res = CliRunner().invoke(cli, ["plugins", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    rows = {(r["kind"], r["name"]): r for r in data["components"]}
    assert rows[("backend", "mujoco")]["usable"] and rows[("backend", "mujoco")]["package"] == "gaitlab"
    assert not rows[("backend", "warp-sim")]["usable"]
    assert "no_such_engine_module" in rows[("backend", "warp-sim")]["reason"]
    assert {f["plugin"] for f in data["failed_plugins"]} == {"broken", "badreg"}
    res = CliRunner().invoke(cli, ["plugins"])
    assert res.exit_code == 0 and "warp-sim" in res.output and "broken" in res.output


def test_lifecycle_hooks_are_called_and_isolated(tmp_path, monkeypatch):
    (tmp_path / "logger_plugin.py").write_text(textwrap.dedent('''
        from gaitlab.api.hookspecs import hookimpl
        EVENTS = []

        @hookimpl
        def gaitlab_run_started(run):
            EVENTS.append(("started", str(run.path)))

        @hookimpl
        def gaitlab_generation_done(run, record):
            EVENTS.append(("gen", record["generation"]))
            raise RuntimeError("logger crashed")

        @hookimpl
        def gaitlab_run_finished(run, summary):
            EVENTS.append(("finished", summary["generations"]))
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins._entry_points()
    monkeypatch.setattr(plugins, "_entry_points",
                        lambda: real + [importlib.metadata.EntryPoint("logger", "logger_plugin", "gaitlab")])
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    result = start_run(RunConfig(generations=2, duration=0.5), out=tmp_path / "run")
    import logger_plugin

    assert logger_plugin.EVENTS == [("started", str(result.path)), ("gen", 0), ("gen", 1), ("finished", 2)]
