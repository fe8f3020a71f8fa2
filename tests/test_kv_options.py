"""``--*-opt K=V`` options take JSON values: lists, objects, numbers, true / false / null; plain words
stay strings; a malformed value is one line on stderr and exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gaitlab.api.config import parse_kv, split_kv_items
from gaitlab.api.errors import ConfigError


def test_json_values():
    got = parse_kv('initial_phases=[0,1.57,3.14,0,1.57,3.14],x={"a":1,"b":[2,3]},rate=0.5,n=3,on=true,'
                   'off=false,none=null,init=random,s="a,b",w=a[0],empty=', "o")
    assert got == {"initial_phases": [0, 1.57, 3.14, 0, 1.57, 3.14], "x": {"a": 1, "b": [2, 3]}, "rate": 0.5,
                   "n": 3, "on": True, "off": False, "none": None, "init": "random", "s": "a,b", "w": "a[0]",
                   "empty": ""}
    assert isinstance(got["n"], int) and isinstance(got["rate"], float)
    assert parse_kv("rate=0.1,init=random,elite=true,n=3", "o") == {"rate": 0.1, "init": "random", "elite": True,
                                                                   "n": 3}
    assert parse_kv(" a = [1, 2] , b = x ", "o") == {"a": [1, 2], "b": "x"}
    assert split_kv_items('a=[1,[2,3]],b={"k":"]"},c=1', "o") == ["a=[1,[2,3]]", 'b={"k":"]"}', "c=1"]


@pytest.mark.parametrize("text, message", [
    ("x=[1,2", "unclosed '['"),
    ('x={"a":1', "unclosed '{'"),
    ('x="abc', "unclosed string"),
    ("x=[1,2]]", "x=[1,2]] is not valid JSON (Extra data"),
    ("x=[1,,2]", "x=[1,,2] is not valid JSON (Expecting value"),
    ("x={a:1}", "is not valid JSON (Expecting property name"),
    ("x=[1]y", "is not valid JSON"),
    ("rate", "expected key=value"),
    ("=3", "empty key"),
])
def test_malformed_values_are_one_clear_error(text, message):
    with pytest.raises(ConfigError) as exc:
        parse_kv(text, "option --controller-opt")
    assert message in str(exc.value) and str(exc.value).startswith("option --controller-opt: ")
    assert "\n" not in str(exc.value)


def gaitlab(*args):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("option", ["--backend-opt", "--controller-opt", "--optimizer-opt", "--fitness-opt"])
def test_cli_malformed_value_exits_2_with_one_line(option):
    proc = gaitlab("run", option, "x=[1,2", "--generations", 1)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == f"gaitlab: error: option {option}: unclosed '[' in '[1,2'"


def test_cli_validate_and_compare_reject_malformed_values(tmp_path):
    for args, why in ((("validate", "--preset", "tripod", "--backend-opt", "timestep={0.002"),
                       "timestep={0.002 is not valid JSON (Expecting property name"),
                      (("compare", "--optimizers", "ga", "--controller-opt", "shared_frequency=[true", "--out",
                        tmp_path), "unclosed '['")):
        proc = gaitlab(*args)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and why in lines[0], lines


@pytest.mark.slow
def test_cli_list_value_reaches_the_controller(tmp_path):
    phases = "[0,1.57,3.14,0,1.57,3.14]"
    out = tmp_path / "run"
    proc = gaitlab("run", "--controller", "cpg", "--controller-opt", f"initial_phases={phases}", "--generations", 1,
                   "--pop-size", 4, "--duration", 0.2, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    cfg = json.loads((out / "config.json").read_text())
    assert json.dumps(cfg).count("[0, 1.57, 3.14, 0, 1.57, 3.14]") >= 1
    proc = gaitlab("run", "--controller", "cpg", "--controller-opt", "initial_phases=[0,1.57]", "--generations", 1,
                   "--pop-size", 4, "--duration", 0.2, "--out", tmp_path / "bad", "--quiet")
    assert proc.returncode == 2
    assert "needs 6 values" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
