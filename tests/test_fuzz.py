"""Bad input, generated: malformed gait files, run configs and defect specs thrown at the loaders.

Every malformed input must end in a :class:`GaitlabError` (``ConfigError`` / ``PluginError``) with a
one-line message -- never another exception, never a hang. Inputs that happen to be valid must load
and be usable. The example counts add up to well over 500; the whole module runs in seconds.
"""

from __future__ import annotations

import json
import string
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from gaitlab.api.config import load_json_file
from gaitlab.api.errors import GaitlabError
from gaitlab.engine.damage import build_defects, parse_defect
from gaitlab.engine.evaluate import control_times
from gaitlab.engine.registry import get_registry
from gaitlab.engine.robots import build_robot
from gaitlab.formats.gait import SCHEMA, check_params, load_gait
from gaitlab.robots import ROBOTS, hexapod
from gaitlab.runs.config import RunConfig

REGISTRY = get_registry()
ROBOT = hexapod()
SINCOS = REGISTRY.get("controller", "sincos")(ROBOT)
TRIPOD = [float(x) for x in SINCOS.preset("tripod")]
SPACE = SINCOS.space
VALID_GAIT = {"schema": SCHEMA, "controller": {"name": "sincos", "config": {}}, "params": TRIPOD,
              "robot": "hexapod", "defects": [], "duration": 1.0, "control_dt": 0.01, "scores": {"mujoco": 1.0},
              "source": {"generation": 3}}
GAIT_FIELDS = set(VALID_GAIT)
RUN_FIELDS = set(RunConfig().to_dict())

# derandomize: the same examples on every run, so that CI is reproducible (fuzz locally with more examples)
SETTINGS = dict(deadline=2000, database=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def check_error(exc: BaseException) -> None:
    """A clear user error: a GaitlabError with a non-empty one-line message."""
    assert isinstance(exc, GaitlabError), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert msg.strip() and "\n" not in msg and "\r" not in msg, repr(msg)


def rejects(fn, *args) -> None:
    try:
        fn(*args)
    except Exception as exc:  # noqa: BLE001 - the point is to see what comes out
        check_error(exc)
    else:
        pytest.fail(f"accepted malformed input {args!r:.300}")


def survives(fn, *args):
    """Either fn succeeds or it raises a clear GaitlabError; returns fn's result or None."""
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001
        check_error(exc)
        return None


# ------------------------------------------------------------------------------ JSON-ish values
HUGE_INT = 10**400  # beyond any float
scalars = (st.none() | st.booleans() | st.integers() | st.just(HUGE_INT) | st.just(-HUGE_INT)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12))
values = st.recursive(scalars, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
                      max_leaves=10)
names = st.from_regex(r"[a-z][a-z_]{0,9}", fullmatch=True)  # survive the CLI's "k=v" form unchanged


def number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def not_number():
    return values.filter(lambda v: not number(v))


def not_a(*types):
    return values.filter(lambda v: not isinstance(v, types))


def non_positive():
    return st.one_of(not_number(), st.floats(max_value=0.0), st.integers(max_value=0),
                     st.sampled_from([float("nan"), float("inf"), -float("inf"), HUGE_INT]))


# ------------------------------------------------------------------------------ defect specs
VALID_SPECS = [{"name": "shorten-leg", "leg": 0, "fraction": 0.4}, {"name": "remove-leg", "leg": "MR"},
               {"name": "lock-joint", "leg": 2, "joint": "femur", "angle": 0.2}, {"name": "free-joint", "leg": 3},
               {"name": "weak-motor", "leg": 4, "factor": 0.5}, {"name": "friction", "factor": 0.3},
               {"name": "latency", "delay": 0.03}, {"name": "noise", "std": 0.02, "seed": 1},
               {"name": "fault-at", "at": 0.5, "defect": "weak-motor", "leg": 5, "factor": 0.2}]
DEFECT_OPTIONS = {s["name"]: set(s) | {"joint", "angle", "segments", "fraction", "factor", "leg", "std", "seed",
                                       "delay", "at", "defect"} for s in VALID_SPECS}
LEG_DEFECTS = ["shorten-leg", "remove-leg", "lock-joint", "free-joint", "weak-motor"]
bad_leg = st.one_of(st.integers(max_value=-1), st.integers(min_value=6), st.just(HUGE_INT),
                    st.text(max_size=6).filter(lambda s: s not in ROBOT.leg_names),
                    values.filter(lambda v: not isinstance(v, (int, str)) or isinstance(v, bool)))
out_of_unit = st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0), st.just(float("nan")))


@st.composite
def bad_defect_spec(draw):
    """A defect spec that is wrong in exactly one way (as a dict; sometimes in the CLI's string form)."""
    kind = draw(st.sampled_from(["type", "noname", "unknown-name", "unknown-option", "leg", "range", "joint",
                                 "fault-at"]))
    if kind == "type":
        return draw(values.filter(lambda v: not isinstance(v, (dict, str))))
    if kind == "noname":
        spec = draw(st.dictionaries(names, values, max_size=3))
        spec.pop("name", None)
        if draw(st.booleans()):
            spec["name"] = draw(not_a(str))
        return spec
    if kind == "unknown-name":
        spec = {"name": draw(st.text(max_size=12).filter(lambda n: n not in REGISTRY.names("defect")))}
    else:
        base = draw(st.sampled_from(VALID_SPECS))
        spec = dict(base)
        name = spec["name"]
        if kind == "unknown-option":
            spec[draw(names.filter(lambda k: k not in DEFECT_OPTIONS[name]))] = draw(values)
        elif kind == "leg":
            spec = dict(draw(st.sampled_from([s for s in VALID_SPECS if s["name"] in LEG_DEFECTS])))
            spec["leg"] = draw(bad_leg)
        elif kind == "range":
            name = draw(st.sampled_from(["shorten-leg", "weak-motor", "friction", "latency", "noise", "lock-joint"]))
            spec = dict(next(s for s in VALID_SPECS if s["name"] == name))
            field, bad = {"shorten-leg": ("fraction", out_of_unit),
                          "weak-motor": ("factor", st.floats(min_value=1.0) | st.floats(max_value=-1e-9)),
                          "friction": ("factor", st.floats(min_value=10.001) | st.floats(max_value=-1e-9)),
                          "latency": ("delay", st.floats(min_value=5.001) | st.floats(max_value=-1e-9)),
                          "noise": ("std", st.floats(min_value=1.001) | st.floats(max_value=-1e-9)),
                          "lock-joint": ("angle", st.floats(min_value=1.6) | st.floats(max_value=-1.6)),
                          }[name]
            spec[field] = draw(bad | not_number() if name != "lock-joint" else bad)
        elif kind == "joint":
            spec = {"name": draw(st.sampled_from(["lock-joint", "free-joint", "weak-motor"])), "leg": 1,
                    "joint": draw(values.filter(lambda v: v not in ("coxa", "femur", "tibia", "all")))}
        else:  # fault-at wrapping what it cannot
            spec = {"name": "fault-at", "at": draw(st.floats(max_value=0.0) | st.just(0.5)),
                    "defect": draw(st.sampled_from(["remove-leg", "shorten-leg", "fault-at", "no-such-defect"]))}
            if spec["at"] > 0 and spec["defect"] == "no-such-defect":
                spec["defect"] = "remove-leg"
    if kind in ("unknown-option", "leg", "range") and draw(st.booleans()):
        return to_cli(spec)
    return spec


def to_cli(spec: dict) -> str:
    return spec["name"] + ":" + ",".join(f"{k}={json.dumps(v)}" for k, v in spec.items() if k != "name")


def use_defects(ds) -> None:
    """What a run does with a DefectSet: the damaged robot, the fault, the run-time targets."""
    robot = ds.robot
    ds.fault()
    t = 0.01 * np.arange(50)
    out = ds.modify_targets(np.zeros((2, t.size, robot.n_joints)), t)
    assert out.shape == (2, t.size, robot.n_joints) and np.all(np.isfinite(out))
    json.dumps(ds.specs())
    ds.describe()


@pytest.mark.slow
@settings(max_examples=250, **SETTINGS)
@given(bad=bad_defect_spec(), before=st.lists(st.sampled_from(VALID_SPECS[5:8]), max_size=2))
def test_malformed_defect_specs_are_rejected(bad, before):
    rejects(build_defects, [*before, bad], ROBOT, REGISTRY)


@settings(max_examples=150, **SETTINGS)
@given(specs=values | st.lists(values | st.sampled_from(VALID_SPECS) | st.text(max_size=30), max_size=4))
def test_arbitrary_defect_specs_load_or_fail_clearly(specs):
    ds = survives(build_defects, specs, ROBOT, REGISTRY)
    if ds is not None:
        survives(use_defects, ds)


@settings(max_examples=150, **SETTINGS)
@given(text=st.text(max_size=40) | st.builds(lambda n, r: f"{n}:{r}", st.sampled_from(REGISTRY.names("defect")),
                                              st.text(alphabet=string.printable, max_size=40)))
def test_defect_strings_parse_or_fail_clearly(text):
    spec = survives(parse_defect, text)
    if spec is not None:
        assert isinstance(spec, dict) and isinstance(spec["name"], str)
        ds = survives(build_defects, [text], ROBOT, REGISTRY)
        if ds is not None:
            survives(use_defects, ds)


@settings(max_examples=100, **SETTINGS)
@given(name=st.sampled_from(["weak-motor", "lock-joint", "friction", "shorten-leg"]), leg=st.integers(0, 5),
       joint=st.sampled_from(["coxa", "femur", "tibia"]), a=st.floats(0.05, 0.45), b=st.floats(0.5, 0.95))
def test_conflicting_defects_are_rejected(name, leg, joint, a, b):
    value = {"weak-motor": "factor", "lock-joint": "angle", "friction": "factor", "shorten-leg": "fraction"}[name]
    extra = {"joint": joint} if name in ("weak-motor", "lock-joint") else {}
    specs = [{"name": name, "leg": leg, value: a, **extra}, {"name": name, "leg": leg, value: b, **extra}]
    with pytest.raises(GaitlabError, match="conflicts") as info:
        build_defects(specs, ROBOT, REGISTRY)
    check_error(info.value)


def test_valid_defect_specs_load():
    for spec in VALID_SPECS:
        use_defects(build_defects([spec], ROBOT, REGISTRY))
        use_defects(build_defects([to_cli(spec)], ROBOT, REGISTRY))


# ------------------------------------------------------------------------------ gait files
def gait_pipeline(path) -> np.ndarray:
    """What 'gaitlab eval GAIT_FILE' does before it needs an engine."""
    gait = load_gait(path)
    damage = build_defects(gait.defects, build_robot(gait.robot), REGISTRY)
    controller = REGISTRY.get("controller", gait.controller)(damage.robot, gait.controller_config)
    control_times(gait.duration, gait.control_dt)
    return check_params(gait, controller, where=f"gait file {str(path)!r}")


@st.composite
def bad_params(draw):
    kind = draw(st.sampled_from(["type", "empty", "length", "entry", "bounds"]))
    if kind == "type":
        return draw(not_a(list))
    if kind == "empty":
        return []
    if kind == "length":
        return draw(st.lists(st.floats(0, 1), min_size=1, max_size=200).filter(lambda p: len(p) != SPACE.size))
    params = list(TRIPOD)
    i = draw(st.integers(0, SPACE.size - 1))
    if kind == "entry":
        params[i] = draw(not_number() | st.sampled_from([float("nan"), float("inf"), -float("inf"), HUGE_INT]))
    else:
        params[i] = float(SPACE.high[i]) + draw(st.floats(1e-3, 1e6)) if draw(st.booleans()) \
            else float(SPACE.low[i]) - draw(st.floats(1e-3, 1e6))
    return params


bad_controller = st.one_of(
    not_a(dict, str),
    st.text(max_size=10).filter(lambda n: n != "sincos"),
    st.dictionaries(names.filter(lambda k: k != "name"), values, max_size=3),
    st.builds(lambda n: {"name": n}, not_a(str)),
    st.builds(lambda c: {"name": "sincos", "config": c}, not_a(dict)),
    st.builds(lambda k, v: {"name": "sincos", "config": {k: v}}, names, values),
    st.builds(lambda k, v: {"name": "sincos", k: v}, names.filter(lambda k: k not in ("name", "config")), values),
)
GAIT_MUTATIONS = {
    "schema": values.filter(lambda v: v != SCHEMA),
    "controller": bad_controller,
    "params": bad_params(),
    "robot": not_a(str) | st.text(max_size=10).filter(lambda n: n not in ROBOTS),
    "defects": not_a(list) | st.lists(bad_defect_spec(), min_size=1, max_size=2),
    "duration": non_positive() | st.floats(min_value=1e5, allow_infinity=False),
    "control_dt": non_positive(),
    "scores": not_a(dict),
    "source": not_a(dict),
}


@st.composite
def malformed_gait(draw):
    """A gait file's JSON that is wrong in exactly one way."""
    data = json.loads(json.dumps(VALID_GAIT))
    kind = draw(st.sampled_from([*GAIT_MUTATIONS, "missing", "unknown", "not-object"]))
    if kind == "missing":
        del data[draw(st.sampled_from(["controller", "params"]))]
    elif kind == "unknown":
        data[draw(st.text(max_size=10).filter(lambda k: k not in GAIT_FIELDS))] = draw(values)
    elif kind == "not-object":
        return draw(not_a(dict))
    else:
        data[kind] = draw(GAIT_MUTATIONS[kind])
    return data


@pytest.fixture(scope="module")
def scratch():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


def test_the_valid_gait_loads(scratch):
    path = scratch / "gait.json"
    path.write_text(json.dumps(VALID_GAIT))
    np.testing.assert_array_equal(gait_pipeline(path), TRIPOD)


@pytest.mark.slow
@settings(max_examples=300, **SETTINGS)
@given(data=malformed_gait())
def test_malformed_gait_files_are_rejected(scratch, data):
    path = scratch / "gait.json"
    path.write_text(json.dumps(data))
    rejects(gait_pipeline, path)


@st.composite
def garbage_file(draw):
    """Bytes that are no gait file: random bytes, cut JSON, deep nesting, too many digits, not UTF-8."""
    text = json.dumps(VALID_GAIT)
    kind = draw(st.sampled_from(["bytes", "cut", "deep", "digits", "latin1", "empty"]))
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    if kind == "cut":
        return text[: draw(st.integers(0, len(text) - 1))].encode()
    if kind == "deep":
        n = draw(st.integers(1000, 200_000))
        return ("[" * n + "]" * n).encode()
    if kind == "digits":
        return text.replace(str(TRIPOD[0]), "9" * draw(st.integers(4301, 20_000)), 1).encode()
    if kind == "latin1":
        return text.replace('"hexapod"', '"hexapod\u00e9"').encode("latin-1")
    return b""


@settings(max_examples=120, **SETTINGS)
@given(blob=garbage_file())
def test_garbage_gait_and_config_files_are_rejected(scratch, blob):
    path = scratch / "garbage.json"
    path.write_bytes(blob)
    try:
        data = json.loads(blob.decode("utf-8"))
    except Exception:  # noqa: BLE001 - not parseable: the loaders must say so
        rejects(load_gait, path)
        rejects(load_json_file, path, "config file")
    else:  # parseable by chance (random bytes such as b"7"): a gait file needs more
        rejects(gait_pipeline, path)
        survives(RunConfig.from_dict, data)


# ------------------------------------------------------------------------------ run configs
RUN_TYPES = {
    "backend": str, "controller": str, "optimizer": str, "fitness": str, "robot": str, "scenario": str, "name": str,
    "executor": str, "backend_config": dict, "controller_config": dict, "optimizer_config": dict,
    "fitness_config": dict, "executor_config": dict,
}


@st.composite
def malformed_config(draw):
    """A RunConfig mapping that is wrong in exactly one way."""
    data = RunConfig(generations=3, duration=1.0).to_dict()
    kind = draw(st.sampled_from(["type", "generations", "seed", "duration", "control_dt", "workers", "defects",
                                 "unknown", "not-object"]))
    if kind == "type":
        field = draw(st.sampled_from(sorted(f for f in RUN_TYPES if f in data)))
        data[field] = draw(not_a(RUN_TYPES[field]))
    elif kind in ("generations", "seed", "workers"):
        low = {"generations": 0, "seed": -1, "workers": -1}[kind]
        data[kind] = draw(st.integers(max_value=low) | values.filter(lambda v: not isinstance(v, int) or isinstance(v, bool)))
    elif kind in ("duration", "control_dt"):
        data[kind] = draw(non_positive())
    elif kind == "defects":
        data["defects"] = draw(not_a(list) | st.lists(
            values.filter(lambda v: not isinstance(v, (str, dict)) or (isinstance(v, dict)
                                                                       and not isinstance(v.get("name"), str)))
            | st.sampled_from(["", ":x", "lock-joint:leg"]), min_size=1, max_size=2))
    elif kind == "unknown":
        data[draw(st.text(max_size=10).filter(lambda k: k not in RUN_FIELDS))] = draw(values)
    else:
        return draw(not_a(dict))
    if "workers" not in RUN_FIELDS:
        data.pop("workers", None)
    return data


@settings(max_examples=250, **SETTINGS)
@given(data=malformed_config())
def test_malformed_run_configs_are_rejected(data):
    rejects(RunConfig.from_dict, data)


@settings(max_examples=150, **SETTINGS)
@given(data=st.dictionaries(st.sampled_from(sorted(RUN_FIELDS)) | st.text(max_size=6), values, max_size=5))
def test_arbitrary_run_configs_load_or_fail_clearly(data):
    cfg = survives(RunConfig.from_dict, data)
    if cfg is not None:  # accepted: it must be usable as far as the engine-free part goes
        assert cfg.label
        json.dumps(cfg.to_dict())
        survives(cfg.defect_specs)
        assert RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


# ------------------------------------------------------------------------------ the command line
def gaitlab(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def one_line_error(proc, *words):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.slow
def test_command_line_bad_files_and_specs(tmp_path):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"generations": 2, "gens": 3}))
    one_line_error(gaitlab("run", "--config", cfg, "--out", tmp_path / "a"), "unknown option 'gens'")
    cfg.write_text("[1, 2")
    one_line_error(gaitlab("run", "--config", cfg), "not valid JSON")
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps({**VALID_GAIT, "params": [HUGE_INT, *TRIPOD[1:]]}))
    one_line_error(gaitlab("eval", gait), "not finite")
    gait.write_text(json.dumps({**VALID_GAIT, "defects": [{"name": "weak-motor", "leg": 2, "factor": 0.5},
                                                          {"name": "weak-motor", "leg": 2, "factor": 0.2}]}))
    one_line_error(gaitlab("eval", gait), "conflicts", "RR.coxa")
    one_line_error(gaitlab("run", "--duration", "1e12", "--out", tmp_path / "b"), "control steps")
    one_line_error(gaitlab("run", "--robot", "spider", "--out", tmp_path / "c"), "unknown robot 'spider'")
    one_line_error(gaitlab("run", "--scenario", "meteor", "--out", tmp_path / "c"), "unknown scenario 'meteor'")
    one_line_error(gaitlab("run", "--defect", "noise:seed=-1", "--out", tmp_path / "c"), "seed must be >= 0")
    blocker = tmp_path / "file"
    blocker.write_text("")
    one_line_error(gaitlab("run", "--generations", 1, "--duration", 0.5, "--out", blocker / "run"),
                   "cannot create run folder")
    assert not any((tmp_path / n).exists() for n in "abc")


@pytest.mark.slow
def test_config_file_with_command_line_overrides(tmp_path):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"generations": 5, "duration": 0.5, "seed": 7,
                               "optimizer_config": {"pop_size": 4, "init": "random", "mutation_rate": 0.2}}))
    out = tmp_path / "run"
    proc = gaitlab("run", "--config", cfg, "--generations", 1, "--optimizer-opt", "mutation_rate=0.1", "--out", out,
                   "--quiet")
    assert proc.returncode == 0, proc.stderr
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["generations"] == 1 and saved["seed"] == 7 and saved["duration"] == 0.5
    assert saved["optimizer_config"] == {"pop_size": 4, "init": "random", "mutation_rate": 0.1}
    # a run folder's config.json is a config file too
    proc = gaitlab("run", "--config", out / "config.json", "--out", tmp_path / "again", "--quiet")
    assert proc.returncode == 0, proc.stderr
    def scores(run):
        return [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
                for line in (run / "metrics.jsonl").read_text().splitlines()]

    assert scores(tmp_path / "again") == scores(out)


# ------------------------------------------------------------------------------ run folders
# A real tiny run folder (1 of its 2 generations done) is made once; each example copies it, damages some of
# its files in some ways, and runs 'gaitlab resume' on it in this process (through gaitlab's entry point, its
# output captured by click's CliRunner): one line on stderr and exit 2, or -- when the damage is harmless --
# a finished run; never a traceback, never a hang.
RUN_FILES = ("config.json", "metrics.jsonl", "evaluations.jsonl", "checkpoint.json", "checkpoint.npz",
             "top_gaits.json", "best_gait.json", "status.json")
JSON_FILES = ("config.json", "checkpoint.json", "top_gaits.json", "best_gait.json", "status.json")
HANG_S = 60  # an example that takes longer is a hang


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from gaitlab.cli import main

    out = tmp_path_factory.mktemp("tiny") / "run"
    args = ["run", "--backend", "pybullet", "--generations", "1", "--pop-size", "4", "--duration", "0.1",
            "--executor", "serial",
            "--optimizer-opt", "tmax_jitter=false", "--seed", "3", "--quiet", "--out", str(out)]
    assert main(args) == 0
    from gaitlab.runs.store import RunStore

    store = RunStore(out)  # one generation left for resume (status.json says "complete": resume does not trust it)
    store.rewrite_config({**store.read_config(), "generations": 2})
    assert {f.name for f in out.iterdir()} >= {n for n in RUN_FILES if n != "checkpoint.npz"}
    return out


def _file(run: Path, name: str) -> Path:
    if name == "checkpoint.npz":
        return next(run.glob("checkpoint.*.npz"))
    return run / name


def _paths(doc, prefix=()):
    """Every path (tuple of keys / indices) into a JSON document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _set(doc, path, value):
    if not path:
        return value
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    parent[path[-1]] = value
    return doc


def _delete(doc, path):
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    del parent[path[-1]]
    return doc


huge = st.sampled_from([HUGE_INT, -HUGE_INT, 10**30, 1e308, -1e308, 2**63, 2**64 + 1])


def _edit_json(draw, doc, kind):
    """``doc`` with one value changed: another type, a key removed, or a huge number."""
    paths = list(_paths(doc))
    if kind == "wrong-type":
        path = draw(st.sampled_from(paths))
        old = doc
        for k in path:
            old = old[k]
        return _set(doc, path, draw(values.filter(lambda v: type(v) is not type(old))))
    if kind == "missing-key":
        keyed = [p for p in paths if p and isinstance(p[-1], str)]
        return _delete(doc, draw(st.sampled_from(keyed))) if keyed else doc
    numbers = [p for p in paths if p and number(_get(doc, p))]
    return _set(doc, draw(st.sampled_from(numbers)), draw(huge)) if numbers else doc


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _dumps(doc) -> bytes:
    return json.dumps(doc, allow_nan=True).encode()


def _reseal_checkpoint(run: Path) -> None:
    """Recompute checkpoint.json's checksums, so that a damage made on purpose is not caught by them."""
    import hashlib

    from gaitlab.formats import plaindata

    header = json.loads((run / "checkpoint.json").read_text())
    if isinstance(header, dict) and "data" in header:
        try:
            header["data_sha256"] = plaindata._data_digest(header["data"])
        except (TypeError, ValueError):
            return
        npz = list(run.glob("checkpoint.*.npz"))
        if npz and header.get("arrays"):
            header["arrays"] = npz[0].name
            header["arrays_sha256"] = hashlib.sha256(npz[0].read_bytes()).hexdigest()
        (run / "checkpoint.json").write_text(json.dumps(header))


def damage(draw, run: Path, name: str, kind: str | None = None) -> str:
    """Damage one file of ``run`` in a way hypothesis draws (or ``kind``); returns what was done.

    ``resealed`` (checkpoint files only): damaged, then its checksums recomputed, so that only the loaders'
    checks of what the state holds remain."""
    f = _file(run, name)
    data = f.read_bytes()
    kinds = ["delete", "truncate", "garbage", "empty"]
    if name in JSON_FILES or name.endswith(".jsonl"):
        kinds += ["wrong-type", "missing-key", "huge"]
    kind = kind or draw(st.sampled_from(kinds))
    if kind == "delete":
        f.unlink()
    elif kind == "empty":
        f.write_bytes(b"")
    elif kind == "truncate":
        f.write_bytes(data[: draw(st.integers(0, max(0, len(data) - 1)))])
    elif kind == "garbage":
        at = draw(st.integers(0, len(data)))
        f.write_bytes(data[:at] + draw(st.binary(min_size=1, max_size=64)) + data[at + draw(st.integers(0, 64)):])
    elif kind == "resealed" and name == "checkpoint.npz":
        import io

        arrays = dict(np.load(f, allow_pickle=False))
        key = draw(st.sampled_from(sorted(arrays)))
        arrays[key] = draw(st.sampled_from([np.zeros((2, 3)), np.array([np.nan]), np.array(["text"]),
                                            np.zeros(0, dtype=np.int8), np.array(7)]))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        f.write_bytes(buf.getvalue())
        _reseal_checkpoint(run)
    elif name.endswith(".jsonl"):
        lines = data.decode().splitlines()
        i = draw(st.integers(0, len(lines) - 1))
        lines[i] = json.dumps(_edit_json(draw, json.loads(lines[i]), kind), allow_nan=True)
        f.write_text("\n".join(lines) + "\n")
    else:
        edit = "wrong-type" if kind == "resealed" else kind
        if kind == "resealed":
            edit = draw(st.sampled_from(["wrong-type", "missing-key", "huge"]))
            doc = json.loads(data)
            doc["data"] = _edit_json(draw, doc["data"], edit)
            f.write_bytes(_dumps(doc))
            _reseal_checkpoint(run)
        else:
            f.write_bytes(_dumps(_edit_json(draw, json.loads(data), edit)))
    return f"{name}: {kind}"


def resume_in_process(run: Path) -> tuple[int, str]:
    """``gaitlab resume RUN --quiet`` through gaitlab's entry point, in this process: (exit status, stderr)."""
    from click.testing import CliRunner

    from gaitlab.cli import main

    def hang(signum, frame):
        raise TimeoutError(f"resume of a damaged run folder still running after {HANG_S} s")

    import signal

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(HANG_S)
    try:
        with CliRunner().isolation() as (_out, err, _both):
            rc = main(["resume", str(run), "--quiet"])
            sys.stdout.flush()
            sys.stderr.flush()
        return rc, err.getvalue().decode(errors="replace")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


NO_SHRINK = dict(phases=[Phase.explicit, Phase.reuse, Phase.generate])  # each example runs gaitlab: report it as is


def resume_checked(tiny_run, draw_damage) -> None:
    """Copy the tiny run, damage it with ``draw_damage(run) -> [what was done]``, resume, check the outcome."""
    import shutil

    with tempfile.TemporaryDirectory() as d:
        run = Path(d) / "run"
        shutil.copytree(tiny_run, run)
        done = draw_damage(run)
        rc, err = resume_in_process(run)
        lines = err.strip().splitlines()
        assert "Traceback" not in err, (done, err)
        if rc == 0:  # harmless: the run went on to its end, its records whole
            from gaitlab.runs.store import RunStore

            assert len(RunStore(run).read_metrics()) == 2, done
            assert not [ln for ln in lines if ln.startswith("gaitlab: error")], (done, err)
        else:
            assert rc == 2 and len(lines) == 1 and lines[0].startswith("gaitlab: error: "), (done, rc, err)


@pytest.mark.slow
@settings(max_examples=40, **{**SETTINGS, "deadline": None}, **NO_SHRINK)
@given(data=st.data())
def test_damaged_run_folders_resume_or_fail_in_one_line(tiny_run, data):
    def draw_damage(run):
        names = data.draw(st.lists(st.sampled_from(RUN_FILES), min_size=1, max_size=4, unique=True), label="files")
        return [damage(data.draw, run, n) for n in names]

    resume_checked(tiny_run, draw_damage)


@pytest.mark.slow
@settings(max_examples=25, **{**SETTINGS, "deadline": None}, **NO_SHRINK)
@given(data=st.data())
def test_consistently_edited_checkpoints_resume_or_fail_in_one_line(tiny_run, data):
    """A checkpoint edited with its checksums made to match: the state's own checks must catch what does not fit."""
    def draw_damage(run):
        name = data.draw(st.sampled_from(["checkpoint.json", "checkpoint.npz"]), label="file")
        return [damage(data.draw, run, name, "resealed")]

    resume_checked(tiny_run, draw_damage)
