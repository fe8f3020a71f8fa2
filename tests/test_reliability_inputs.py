"""Reliability of what a user or a plugin hands gaitlab: non-finite numbers refused as the user's input (exit 2,
the option named), bad return values of an optimizer's ``ask`` and a controller's trajectory named with
their plugin and package (exit 4), a failed ``resume --generations`` that leaves config.json alone, and a
broken plugin listed once. Plugins are real distributions on the subprocess's path (tests/reliability_plugins.py)."""

from __future__ import annotations

import json
import subprocess

import pytest
from reliability_plugins import BAD_RETURNS, BROKEN_TWICE, env_with, gaitlab_cmd, install

PACKAGE = "gaitlab-badreturn"
TINY = ("--generations", 1, "--pop-size", 4, "--duration", 0.3, "--executor", "serial", "--quiet")


def gaitlab(*args, env=None, cwd=None):
    return subprocess.run(gaitlab_cmd(*args), capture_output=True, text=True, env=env or env_with(), cwd=cwd,
                          timeout=300)


def one_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    install(root, PACKAGE, "gaitlab_badreturn", BAD_RETURNS, "badreturn")
    return root


# ------------------------------------------------------------------------- 1. non-finite user input
@pytest.mark.parametrize("args, option", [
    (("--duration", "inf"), "--duration"),          # passed the '> 0' check and was blamed on the GA (exit 4)
    (("--duration", "1e999"), "--duration"),
    (("--control-dt", "nan"), "--control-dt"),
    (("--timestep", "-inf"), "--timestep"),
    (("--optimizer-opt", "mutation_sigma=nan"), "--optimizer-opt"),  # a word 'nan': was 'expected a number'
    (("--optimizer-opt", "mutation_sigma=Infinity"), "--optimizer-opt"),
    (("--backend-opt", "timestep=1e400"), "--backend-opt"),
    (("--controller-opt", "x=[1,NaN]"), "--controller-opt"),
    (("--fitness-opt", "w=-inf"), "--fitness-opt"),
])
def test_non_finite_numbers_are_refused_as_the_users_input(tmp_path, capsys, args, option):
    from gaitlab.cli import main

    rc = main(["run", *map(str, TINY), *args, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and option in err and "finite" in err, err
    assert "package" not in err and not (tmp_path / "run").exists(), err


def test_non_finite_numbers_in_run_config_and_defect_specs_are_refused():
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.damage import parse_defect
    from gaitlab.runs.config import RunConfig

    for field in ("duration", "control_dt"):
        for value in (float("inf"), float("nan")):
            with pytest.raises(ConfigError, match=f"{field} must be a finite number"):
                RunConfig(**{field: value})
    with pytest.raises(ConfigError, match="std=inf is not a finite number"):
        parse_defect("noise:std=inf")
    assert RunConfig(optimizer_config={"init": "inf-shaped"}).optimizer_config == {"init": "inf-shaped"}  # a word


def test_option_values_split_with_the_json_decoder():
    from gaitlab.api.config import parse_kv, split_kv_items

    assert split_kv_items('a=[1,"],",{"b":"}"}],c={"d":[1,2]},e=x', "o") == ['a=[1,"],",{"b":"}"}]',
                                                                             'c={"d":[1,2]}', "e=x"]
    assert parse_kv('s="a\\",b",n=2', "o") == {"s": 'a",b', "n": 2}


# ------------------------------------------------------------------------- 2. bad return values, named
@pytest.mark.parametrize("args, expected", [
    (("--optimizer", "ask-shape"), "optimizer 'ask-shape' (package gaitlab-badreturn) returned shape (4, 3) from ask"),
    (("--optimizer", "ask-nan"), "optimizer 'ask-nan' (package gaitlab-badreturn) returned non-finite parameters "
                                 "from ask"),
    (("--optimizer", "ask-words"), "optimizer 'ask-words' (package gaitlab-badreturn) returned [['fast', 'slow']] "
                                   "from ask"),
    (("--controller", "traj-shape"), "controller 'traj-shape' (package gaitlab-badreturn) returned shape (4, 30, 2) "
                                     "from trajectory, expected (4, 30, 18)"),
    (("--controller", "traj-nan"), "controller 'traj-nan' (package gaitlab-badreturn) returned non-finite joint "
                                   "targets from trajectory"),
])
def test_bad_return_values_name_the_plugin_and_its_package(site, tmp_path, monkeypatch, capsys, args, expected):
    from gaitlab.cli import main

    monkeypatch.syspath_prepend(str(site))  # the distribution is found on sys.path, as an installed one is
    rc = main(["run", *map(str, TINY), *args, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == 4 and len(err.splitlines()) == 1, err
    assert err.startswith(f"gaitlab: error: {expected}"), err
    assert not (tmp_path / "run").exists()


# ------------------------------------------------------------------------- 3. a failed resume changes nothing
def test_a_failed_resume_with_generations_leaves_config_json_alone(site, tmp_path, monkeypatch, capsys):
    import sys

    from gaitlab.cli import main

    out = tmp_path / "run"
    monkeypatch.syspath_prepend(str(site))
    assert main(["run", *map(str, TINY), "--optimizer", "plain-rs", "--out", str(out)]) == 0
    before = (out / "config.json").read_bytes()
    sys.path.remove(str(site))  # the plugin that made the run is no longer installed
    assert main(["resume", str(out), "--generations", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unknown optimizer 'plain-rs'" in err, err
    assert (out / "config.json").read_bytes() == before, "a failed resume rewrote config.json"
    sys.path.insert(0, str(site))  # installed again: the resume extends the run
    assert main(["resume", str(out), "--generations", "2", "--quiet"]) == 0, capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["config"]["generations"] == 2
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 2


# ------------------------------------------------------------------------- 4. a broken plugin, listed once
def test_a_plugin_failing_at_two_stages_is_listed_once(tmp_path):
    site = install(tmp_path / "site", "gaitlab-broken-twice", "gaitlab_broken_twice", BROKEN_TWICE, "broken-twice")
    proc = gaitlab("run", "--optimizer", "no-such", "--out", tmp_path / "run", env=env_with(site))
    line = one_line(proc)
    assert proc.returncode == 2 and "unknown optimizer 'no-such'" in line, line
    assert line.count("broken-twice (package") == 1 and "failed to load: broken-twice (package gaitlab-broken-twice)" in line
