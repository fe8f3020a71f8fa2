"""Plugins isolated: real installed plugin packages, one broken and one working, and components that
break their contract caught at the boundary with a message naming them.

The two packages are wheels built here (a wheel is a zip with a ``.dist-info``; no build backend or
network needed) and really installed with ``pip install --target``; the ``gaitlab`` subprocesses see
them through PYTHONPATH, exactly as entry points of installed distributions.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gaitlab.api.errors import PluginError
from gaitlab.api.interfaces import Backend, Fitness
from gaitlab.api.optimizer import Optimizer
from gaitlab.api.types import Rollout
from gaitlab.engine.evaluate import Evaluator
from gaitlab.engine.registry import get_registry
from gaitlab.robots import hexapod

GOOD_PLUGIN = textwrap.dedent('''
    from gaitlab.api.hookspecs import hookimpl


    @hookimpl
    def gaitlab_register_optimizers(register):
        register("hill-climb", "gaitlab_good_plugin.hill:HillClimb", requires=("numpy",),
                 description="(1+lambda) hill climbing around the best gait so far")


    @hookimpl
    def gaitlab_register_fitnesses(register):
        register("nan-fitness", "gaitlab_good_plugin.hill:NanFitness", description="a buggy fitness")
''')
GOOD_HILL = textwrap.dedent('''
    from dataclasses import dataclass

    import numpy as np

    from gaitlab.api.interfaces import Fitness
    from gaitlab.api.optimizer import Optimizer


    @dataclass(frozen=True)
    class HillClimbConfig:
        pop_size: int = 4
        step: float = 0.05


    class HillClimb(Optimizer):
        name = "hill-climb"
        Config = HillClimbConfig
        state_attrs = ("center", "center_score")

        def __init__(self, space, config=None, rng=None, initial=None):
            super().__init__(space, config, rng, initial)
            self.center = None if self.initial is None else self.initial[0].copy()
            self.center_score = -np.inf

        def _ask(self):
            if self.center is None:
                self.center = self.space.sample(self.rng, 1)[0]
            width = (self.space.init_high - self.space.init_low) * self.config.step
            return self.center + self.rng.normal(size=(self.config.pop_size, self.space.size)) * width

        def _tell(self, params, scores, measures, info):
            i = int(np.argmax(scores))
            if scores[i] > self.center_score:
                self.center, self.center_score = params[i].copy(), float(scores[i])


    class NanFitness(Fitness):
        name = "nan-fitness"

        def __call__(self, rollout):
            return np.full(rollout.batch_size, np.nan)
''')


def build_wheel(out_dir: Path, name: str, files: dict[str, str], entry_points: dict[str, str]) -> Path:
    """A pure-Python wheel holding ``files`` and advertising ``entry_points`` in the gaitlab group."""
    version = "0.1"
    dist = f"{name.replace('-', '_')}-{version}.dist-info"
    files = dict(files)
    files[f"{dist}/METADATA"] = f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n"
    files[f"{dist}/WHEEL"] = "Wheel-Version: 1.0\nGenerator: gaitlab-tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    files[f"{dist}/entry_points.txt"] = "[gaitlab]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    record = []
    for path, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(text.encode())}")
    files[f"{dist}/RECORD"] = "\n".join([*record, f"{dist}/RECORD,,"]) + "\n"
    wheel = out_dir / f"{name.replace('-', '_')}-{version}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        for path, text in files.items():
            z.writestr(path, text)
    return wheel


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """An environment whose PYTHONPATH holds a pip --target install of a working and a broken plugin."""
    tmp = tmp_path_factory.mktemp("plugins")
    good = build_wheel(tmp, "gaitlab-good-plugin",
                       {"gaitlab_good_plugin/__init__.py": GOOD_PLUGIN, "gaitlab_good_plugin/hill.py": GOOD_HILL},
                       {"good-pkg": "gaitlab_good_plugin"})
    broken = build_wheel(tmp, "gaitlab-broken-plugin",
                         {"gaitlab_broken_plugin/__init__.py": "raise ImportError('needs libwarp 9, not installed')\n"},
                         {"broken-pkg": "gaitlab_broken_plugin"})
    target = tmp / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--no-build-isolation",
                           "--disable-pip-version-check", "--target", str(target), str(good), str(broken)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(target), env.get("PYTHONPATH")) if p)
    env.pop("GAITLAB_LOAD_PLUGINS", None)
    env.pop("GAITLAB_DISABLE_PLUGINS", None)
    return env


def gaitlab(*args, env):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=300)


def test_plugins_lists_the_broken_package_by_name(plugin_env):
    proc = gaitlab("plugins", "--json", env=plugin_env)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    failed = {f["plugin"]: f for f in data["failed_plugins"]}
    assert set(failed) == {"broken-pkg"}
    assert failed["broken-pkg"]["package"] == "gaitlab-broken-plugin" and failed["broken-pkg"]["stage"] == "import"
    assert "needs libwarp 9" in failed["broken-pkg"]["error"]
    rows = {(r["kind"], r["name"]): r for r in data["components"]}
    assert rows[("optimizer", "hill-climb")]["package"] == "gaitlab-good-plugin"
    assert rows[("optimizer", "hill-climb")]["usable"] and rows[("optimizer", "ga")]["usable"]

    text = gaitlab("plugins", env=plugin_env)
    assert text.returncode == 0 and "broken-pkg" in text.stdout and "gaitlab-broken-plugin" in text.stdout

    disabled = gaitlab("plugins", "--json", env={**plugin_env, "GAITLAB_DISABLE_PLUGINS": "broken-pkg"})
    assert json.loads(disabled.stdout)["failed_plugins"] == []


@pytest.mark.slow
def test_run_with_the_working_plugin_succeeds_next_to_the_broken_one(plugin_env, tmp_path):
    out = tmp_path / "run"
    proc = gaitlab("run", "--optimizer", "hill-climb", "--generations", 2, "--duration", 0.5, "--out", out, "--quiet",
                   env=plugin_env)
    assert proc.returncode == 0, proc.stderr
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [m["evaluations"] for m in metrics] == [4, 8]
    # resumable like any built-in (its state_attrs are checkpointed)
    assert gaitlab("resume", out, env=plugin_env).returncode == 0


@pytest.mark.slow
def test_broken_or_lying_plugins_fail_with_one_line_naming_them(plugin_env, tmp_path):
    proc = gaitlab("run", "--optimizer", "warp-es", "--out", tmp_path / "a", env=plugin_env)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "unknown optimizer 'warp-es'" in proc.stderr and "failed to load: broken-pkg" in proc.stderr
    proc = gaitlab("run", "--fitness", "nan-fitness", "--generations", 1, "--duration", 0.5, "--out", tmp_path / "b",
                   env=plugin_env)
    assert proc.returncode == 4 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "fitness 'nan-fitness' (package " in proc.stderr and ") returned non-finite scores" in proc.stderr and "Traceback" not in proc.stderr


# ------------------------------------------------------------------- contract checks in process
class FakeBackend(Backend):
    """Returns whatever ``make(targets)`` builds: the way to test what Evaluator accepts from a backend."""

    name = "fake"

    def __init__(self, make):
        super().__init__()
        self.make = make

    @property
    def timestep(self):
        return 0.01

    def build(self, robot):
        return robot

    def rollout(self, model, targets, control_dt, fault=None):
        return self.make(targets)


def rollout_for(targets, **changes) -> Rollout:
    b, t, j = targets.shape
    n = 6
    quat = np.zeros((b, t, 4))
    quat[..., 0] = 1.0
    fields = dict(t=0.01 * np.arange(1, t + 1), base_pos=np.zeros((b, t, 3)), base_quat=quat,
                  base_start=np.zeros((b, 3)), joint_pos=targets, joint_vel=np.zeros((b, t, j)),
                  joint_torque=np.zeros((b, t, j)), foot_pos=np.zeros((b, t, n, 3)), foot_vel=np.zeros((b, t, n, 3)),
                  foot_contact=np.zeros((b, t, n), bool), unstable=np.zeros(b, bool), engine="fake")
    fields.update(changes)
    return Rollout(**fields)


class ScriptedFitness(Fitness):
    name = "scripted"

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def __call__(self, rollout):
        return self.fn(rollout)


def evaluator(make=rollout_for, fitness=lambda r: np.zeros(r.batch_size)):
    registry = get_registry()
    robot = hexapod()
    controller = registry.get("controller", "sincos")(robot)
    ev = Evaluator(FakeBackend(make), robot, controller, ScriptedFitness(fitness), duration=0.1)
    return ev, np.stack([controller.preset("tripod")] * 3)


def test_backend_and_fitness_outputs_are_checked_at_the_boundary():
    ev, params = evaluator()
    assert ev(params).failures == [None] * 3

    for make, match in [
        (lambda t: "a rollout", r"backend 'fake' \(package [^)]*\) returned str"),
        (lambda t: rollout_for(t, base_pos=np.zeros((2, t.shape[1], 3))), r"backend 'fake' \(package [^)]*\) returned Rollout.base_pos"),
        (lambda t: rollout_for(t, joint_vel=np.zeros(t.shape[:2])), r"Rollout.joint_vel of shape"),
    ]:
        with pytest.raises(PluginError, match=match):
            evaluator(make)[0](params)

    for fn, match in [
        (lambda r: np.zeros(2), r"fitness 'scripted' \(package [^)]*\) returned shape \(2,\), expected \(3,\)"),
        (lambda r: ["a", "b", "c"], r"fitness 'scripted' \(package [^)]*\) returned list"),
        (lambda r: np.array([0.0, np.nan, 1.0]), r"fitness 'scripted' \(package [^)]*\) returned non-finite scores"),
    ]:
        ev, params = evaluator(fitness=fn)
        with pytest.raises(PluginError, match=match):
            ev(params)


def test_non_finite_state_from_a_backend_is_an_unstable_episode_not_an_error():
    def nan_state(t):
        pos = np.zeros((t.shape[0], t.shape[1], 3))
        pos[1, 4:] = np.nan
        return rollout_for(t, base_pos=pos)

    ev, params = evaluator(nan_state, fitness=lambda r: r.base_pos[:, -1, 0])  # NaN for the diverged one
    result = ev(params)
    assert result.failures == [None, "unstable", None]
    assert np.all(np.isfinite(result.scores)) and result.scores[1] < -1e6


def test_optimizer_and_controller_outputs_are_checked():
    class NanOptimizer(Optimizer):
        name = "nan-opt"

        def _ask(self):
            return np.full((4, self.space.size), np.nan)

        def _tell(self, params, scores, measures, info):
            pass

    registry = get_registry()
    controller = registry.get("controller", "sincos")(hexapod())
    with pytest.raises(PluginError, match=r"optimizer 'nan-opt' \(package [^)]*\) returned non-finite parameters from ask"):
        NanOptimizer(controller.space).ask()

    class WrongShape(type(controller)):
        name = "wrong-shape"

        def _trajectory(self, params, t):
            return np.zeros((params.shape[0], t.size, 3))

    ev = Evaluator(FakeBackend(rollout_for), hexapod(), WrongShape(hexapod()), ScriptedFitness(lambda r: r), 0.1)
    with pytest.raises(PluginError, match=r"controller 'wrong-shape' \(package [^)]*\) returned shape"):
        ev(np.stack([controller.preset("tripod")]))
