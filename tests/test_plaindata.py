"""Checkpoints that cannot run code: plain data (JSON + .npz without pickle), atomic, refused pickles."""

from __future__ import annotations

import json
import math
import pickle
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.api.episodic import EpisodicLearner
from gaitlab.formats import plaindata
from gaitlab.formats.plaindata import PlainDataError, load_plain, roundtrip, save_plain
from gaitlab.runs.build import make_optimizer
from gaitlab.runs.config import RunConfig
from gaitlab.runs.store import RunStore
from gaitlab.testing.optimizers import synthetic_info, synthetic_measures


def same(a, b) -> bool:
    """Deep equality that also compares types, dtypes and shapes (and NaN with NaN)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
    if isinstance(a, np.generic):
        return a.dtype == b.dtype and (a == b or (a != a and b != b))
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    return a == b


VALUE = {
    "none": None, "t": True, "f": False, "i": -3, "big": 2**127 + 12345, "x": 0.1, "nan": math.nan, "inf": math.inf,
    "ninf": -math.inf, "s": "ünï\n", "list": [1, [2.5, None]], "tuple": (1, ("a", 2.0)), "empty": {}, "emptyt": (),
    "a": np.arange(6.0).reshape(2, 3), "ai": np.array([1, 2], dtype=np.int32), "a0": np.zeros((0, 4)),
    "bool": np.array([True, False]), "scalar": np.float32(1.5), "iscalar": np.int64(7),
    "intkeys": {1: "one", (2, 3): "pair", None: 0}, "tagged": {"__array__": "a0"}, "tagged2": {"__tuple__": 1, "y": 2},
    "rng": np.random.default_rng(3).bit_generator.state,
}


def test_roundtrip_keeps_every_plain_type():
    assert same(roundtrip(VALUE), VALUE)


def test_save_and_load_files(tmp_path):
    stem = tmp_path / "state"
    save_plain(stem, VALUE)
    assert same(load_plain(stem), VALUE)
    doc = json.loads((tmp_path / "state.json").read_text())  # plain, standard JSON (no NaN literals)
    assert doc["format"] == plaindata.FORMAT and doc["arrays"].startswith("state.")
    save_plain(stem, {"k": np.ones(3)})  # the old arrays file is removed, one pair stays
    assert sorted(p.name for p in tmp_path.iterdir())[1:] == ["state.json"]
    assert len(list(tmp_path.glob("state.*.npz"))) == 1
    save_plain(stem, {"no arrays": 1})
    assert [p.name for p in tmp_path.iterdir()] == ["state.json"]
    assert load_plain(stem) == {"no arrays": 1}


@pytest.mark.parametrize("bad", [object(), np.array([object()]), {"x": lambda: 0}, {1.5j}, b"bytes"])
def test_what_is_not_plain_data_is_refused_before_writing(tmp_path, bad):
    with pytest.raises(TypeError, match="not plain data"):
        save_plain(tmp_path / "s", {"ok": 1, "bad": bad})
    assert list(tmp_path.iterdir()) == []


def test_damaged_files_are_one_line_errors(tmp_path):
    stem = tmp_path / "s"
    save_plain(stem, {"a": np.arange(3)})
    npz = next(tmp_path.glob("s.*.npz"))
    good = npz.read_bytes()
    npz.write_bytes(good[:-10])
    with pytest.raises(PlainDataError, match="checksum"):
        load_plain(stem)
    npz.unlink()
    with pytest.raises(PlainDataError, match="cannot be read"):
        load_plain(stem)
    for text in ["{", "[]", '{"format": "gaitlab.plain/1"}', '{"format": "x", "data": 1}', "NaN",
                 '{"format": "gaitlab.plain/1", "arrays": "../../etc/passwd", "data": 1}',
                 '{"format": "gaitlab.plain/1", "arrays": null, "data": {"__array__": "a0"}}',
                 '{"format": "gaitlab.plain/1", "arrays": null, "data": {"__float__": "pi"}}',
                 '{"format": "gaitlab.plain/1", "arrays": null, "data": ' + "[" * 100000 + "]" * 100000 + "}"]:
        (tmp_path / "s.json").write_text(text)
        with pytest.raises(PlainDataError) as info:
            load_plain(stem)
        assert "\n" not in str(info.value)


def test_object_arrays_are_never_unpickled(tmp_path):
    """An .npz holding a pickled object array (with a valid checksum) is refused by allow_pickle=False."""
    marker = tmp_path / "marker"
    stem = tmp_path / "s"
    save_plain(stem, {"a": np.arange(3)})
    npz = next(tmp_path.glob("s.*.npz"))
    evil = np.empty(1, dtype=object)
    evil[0] = _Payload(str(marker))
    np.savez(npz, a0=evil)
    doc = json.loads((tmp_path / "s.json").read_text())
    doc["arrays_sha256"] = __import__("hashlib").sha256(npz.read_bytes()).hexdigest()
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(PlainDataError, match="damaged arrays"):
        load_plain(stem)
    assert not marker.exists()


class _Payload:
    """Unpickling it creates the marker file: proof that code ran."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.mark.parametrize("name,extra", [("ga", {}), ("random", {}), ("cmaes", {}), ("map-elites", {}),
                                        ("qlearning", {"controller": "poses"})])
def test_checkpoint_states_are_plain_data(name, extra):
    """The state of every built-in optimizer (CMA-ES's pycma object included) survives the plain encoding
    (check_optimizer proves the exact continuation for the ask/tell ones)."""
    from gaitlab.engine.registry import get_registry

    registry = get_registry()
    cfg = RunConfig(optimizer=name, **extra)
    controller = registry.get("controller", cfg.controller)(__import__("gaitlab.robots", fromlist=["hexapod"]).hexapod())
    opt = make_optimizer(cfg, registry, controller)
    if not isinstance(opt, EpisodicLearner):
        for _ in range(2):
            p = opt.ask()
            opt.tell(p, -np.sum(p**2, axis=1), synthetic_measures(opt.space, p, 6), synthetic_info(len(p)))
        opt.ask()
    state = opt.state_dict()
    assert same(roundtrip(state), state)


def test_cmaes_replay_is_bit_identical_and_checked():
    from gaitlab.engine.registry import get_registry
    from gaitlab.testing.optimizers import synthetic_space

    cls = get_registry().get("optimizer", "cmaes")
    space = synthetic_space()
    a = cls(space, {"pop_size": 6}, rng=np.random.default_rng(5))
    for _ in range(7):
        p = a.ask()
        a.tell(p, -np.sum(p**2, axis=1))
    state = roundtrip(a.state_dict())
    b = cls(space, {"pop_size": 6}, rng=np.random.default_rng(99))
    b.load_state_dict(state)
    assert np.array_equal(a._es.C, b._es.C) and np.array_equal(a._es.mean, b._es.mean) and a._es.sigma == b._es.sigma
    for _ in range(3):
        pa, pb = a.ask(), b.ask()
        assert np.array_equal(pa, pb)
        a.tell(pa, -np.sum(pa**2, axis=1))
        b.tell(pb, -np.sum(pb**2, axis=1))
    tampered = roundtrip(a.state_dict())
    tampered["own"]["told"][2, 0] += 1.0  # a told value changed: the replay no longer ends in the saved RNG
    tampered["own"]["told"] = tampered["own"]["told"][:-1]
    with pytest.raises(ValueError):
        cls(space, {"pop_size": 6}, rng=np.random.default_rng(0)).load_state_dict(tampered)


def test_store_writes_plain_checkpoints(tmp_path):
    store = RunStore.create(tmp_path / "run", {"generations": 3})
    state = {"optimizer": {"name": "x", "pop": np.ones((2, 3)), "best_score": -math.inf}, "generation": 1}
    store.save_checkpoint(state)
    assert same(store.load_checkpoint(), state)
    assert not list(store.path.glob("*.pkl")) and not list(store.path.glob(".*.tmp"))
    with pytest.raises(TypeError, match="not plain data"):
        store.save_checkpoint({"optimizer": {"obj": object()}})
    assert same(store.load_checkpoint(), state)  # the last good checkpoint is kept


def _gaitlab(*args, env=None):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=300, env=env)


@pytest.mark.slow
def test_resume_refuses_a_planted_pickle_and_never_runs_it(tmp_path):
    """A run folder with a checkpoint.pkl that would write a marker file when unpickled: resume refuses it
    in one line (exit 2) and the marker is never written -- also next to a valid plain checkpoint."""
    out = tmp_path / "run"
    proc = _gaitlab("run", "--generations", "2", "--duration", "0.5", "--pop-size", "4", "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    marker = tmp_path / "marker"
    payload = pickle.dumps({"optimizer": _Payload(str(marker))})
    pickle.loads(payload)  # the payload works: unpickling it writes the marker
    assert marker.exists()
    marker.unlink()
    (out / "checkpoint.pkl").write_bytes(payload)
    for keep_plain in (True, False):
        if not keep_plain:
            (out / "checkpoint.json").unlink()
        proc = _gaitlab("resume", out)
        assert proc.returncode == 2, (proc.returncode, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "pickle" in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
        assert not marker.exists(), "the planted pickle was unpickled"


def test_resume_continues_from_plain_checkpoint_exactly(tmp_path):
    """Stop a CMA-ES run after 2 of 4 generations (by its config), resume it to 4: same metrics as 4 at once."""
    from gaitlab.runs.lifecycle import resume_run, start_run

    cfg = RunConfig(optimizer="cmaes", generations=4, duration=0.5, seed=3, executor="serial",
                    optimizer_config={"pop_size": 4})
    start_run(cfg, out=tmp_path / "full")
    start_run(RunConfig(**{**cfg.to_dict(), "generations": 2}), out=tmp_path / "part")
    resume_run(tmp_path / "part", generations=4)

    def records(d):
        return [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
                for line in (d / "metrics.jsonl").read_text().splitlines()]

    assert records(tmp_path / "part") == records(tmp_path / "full")
