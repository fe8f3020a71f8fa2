"""No orphans, no collisions: run folders are created atomically, locked while in use, removed when a run
fails before its first generation, and listed with their state by ``gaitlab runs``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.runs.store import RunStore, list_runs

QUICK = ["--generations", "1", "--duration", "0.5", "--pop-size", "4", "--quiet", "--executor", "serial"]


def gaitlab(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_runs_started_at_once_get_distinct_folders_and_both_complete(tmp_path):
    runs = tmp_path / "runs"
    procs = [subprocess.Popen([sys.executable, "-m", "gaitlab", "run", *QUICK, "--runs-dir", str(runs), "--name", "same"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    folders = sorted(runs.iterdir())
    assert len(folders) == 2 and all(f.name.split("_", 1)[1].startswith("same") for f in folders)
    for f in folders:
        assert len((f / "metrics.jsonl").read_text().splitlines()) == 1
    assert [r["state"] for r in list_runs(runs)] == ["complete", "complete"]


def test_create_unique_in_the_same_second(tmp_path):
    stores = [RunStore.create_unique(tmp_path, "x" * 400, {"generations": 1}) for _ in range(3)]
    try:
        names = [s.path.name for s in stores]
        assert len(set(names)) == 3 and all(len(n) < 120 for n in names)  # a long label is cut, never ENAMETOOLONG
    finally:
        for s in stores:
            s.close()


@pytest.mark.slow
def test_a_locked_folder_is_refused(tmp_path):
    out = tmp_path / "run"
    proc = gaitlab("run", *QUICK, "--out", out)
    assert proc.returncode == 0, proc.stderr
    RunStore(out).rewrite_config({**RunStore(out).read_config(), "generations": 2})  # something left to resume
    (out / "status.json").unlink()
    holder = RunStore(out)
    holder.lock()
    try:
        proc = gaitlab("resume", out)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "in use by another gaitlab process" in proc.stderr and f"pid {os.getpid()}" in proc.stderr
        assert list_runs(tmp_path)[0]["state"] == "running"
        empty = tmp_path / "empty"
        empty.mkdir()
        other = RunStore(empty)
        other.lock()
        with pytest.raises(ConfigError, match="in use"):
            RunStore.create(empty, {})
        other.close()
    finally:
        holder.close()
    assert list_runs(tmp_path)[0]["state"] == "interrupted"
    proc = gaitlab("resume", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert list_runs(tmp_path)[0] | {"run": ""} == {"run": "", "state": "complete", "generations": 2, "total": 2,
                                                    "best_score": list_runs(tmp_path)[0]["best_score"],
                                                    "optimizer": "ga", "backend": "mujoco"}


def test_a_run_failing_before_its_first_generation_leaves_no_folder(tmp_path, monkeypatch):
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    def boom(*args, **kwargs):
        raise RuntimeError("failed in generation 0")

    cfg = RunConfig(generations=2, duration=0.5, executor="serial", optimizer_config={"pop_size": 4})
    monkeypatch.setattr(Evaluator, "__call__", boom)
    for kwargs in ({"out": tmp_path / "explicit"}, {"runs_dir": tmp_path / "runs"}):
        with pytest.raises(RuntimeError):
            start_run(cfg, **kwargs)
    assert not (tmp_path / "explicit").exists() and list((tmp_path / "runs").iterdir()) == []
    (tmp_path / "mine").mkdir()  # a folder the user made is kept, emptied
    with pytest.raises(RuntimeError):
        start_run(cfg, out=tmp_path / "mine")
    assert list((tmp_path / "mine").iterdir()) == []


def test_a_run_failing_later_is_kept_as_failed_and_resumable(tmp_path, monkeypatch):
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import resume_run, start_run

    real = Evaluator.__call__
    calls = []

    def second_fails(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("failed in generation 1")
        return real(self, *args, **kwargs)

    cfg = RunConfig(generations=2, duration=0.5, executor="serial", optimizer_config={"pop_size": 4})
    monkeypatch.setattr(Evaluator, "__call__", second_fails)
    with pytest.raises(RuntimeError):
        start_run(cfg, out=tmp_path / "run")
    assert [r["state"] for r in list_runs(tmp_path)] == ["failed"]
    result = resume_run(tmp_path / "run")
    assert result.generations == 2 and [r["state"] for r in list_runs(tmp_path)] == ["complete"]


def test_runs_command_lists_states(tmp_path):
    from gaitlab.cli import main

    for name, gens, status in [("a-complete", 2, "complete"), ("b-interrupted", 1, None), ("c-failed", 1, "failed")]:
        store = RunStore.create(tmp_path / name, {"generations": 2, "optimizer": "ga", "backend": "mujoco"})
        for g in range(gens):
            store.append_metrics({"generation": g, "best_so_far": 0.5 + g})
        if status:
            store.write_status(status)
        store.close()
    (tmp_path / "not-a-run").mkdir()
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "runs", str(tmp_path), "--json"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert [(os.path.basename(r["run"]), r["state"], r["generations"], r["best_score"]) for r in rows] == [
        ("a-complete", "complete", 2, 1.5), ("b-interrupted", "interrupted", 1, 0.5), ("c-failed", "failed", 1, 0.5)]
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "runs", str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "b-interrupted" in proc.stdout and "interrupted" in proc.stdout
    assert main(["runs", str(tmp_path / "missing")]) == 2


def test_an_edited_config_is_refused_and_resume_extends_a_run_instead(tmp_path):
    """config.json carries the checksum of its config: a resume continues the config a run started with;
    ``resume --generations`` is the way to extend it (it rewrites config.json, checksum included)."""
    store = RunStore.create(tmp_path / "run", {"generations": 2, "seed": 1})
    store.close()
    meta = json.loads((store.path / "config.json").read_text())
    assert RunStore(store.path).read_config() == {"generations": 2, "seed": 1}
    meta["config"]["generations"] = 5000
    (store.path / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="was edited .*'gaitlab resume --generations N' extends it") as info:
        RunStore(store.path).read_config()
    assert "\n" not in str(info.value)
    RunStore(store.path).rewrite_config({"generations": 4, "seed": 1})
    assert RunStore(store.path).read_config() == {"generations": 4, "seed": 1}
    del meta["config_sha256"]  # a run folder of a gaitlab before checksums still reads
    (store.path / "config.json").write_text(json.dumps(meta))
    assert RunStore(store.path).read_config()["generations"] == 5000
