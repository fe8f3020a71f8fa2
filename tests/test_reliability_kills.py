"""A map-elites build SIGKILLed at random moments (seeded) and resumed after each kill ends with the same map,
byte for byte, as one uninterrupted build, with the same metrics and evaluations.

Each attempt is a real ``gaitlab run`` / ``gaitlab resume`` process; the kill comes a random fraction of the
uninterrupted build's working time after the attempt took the run folder's lock (so it lands in the build,
not in Python's imports): mid-generation, inside a checkpoint, between an artifact and its checkpoint, ...
A build killed before its config.json was whole is started again, as ``gaitlab resume`` says to."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from reliability_plugins import env_with, gaitlab_cmd

BUILD = ("run", "--optimizer", "map-elites", "--optimizer-opt", "batch_size=4,random_generations=1",
         "--generations", 6, "--duration", 0.3, "--executor", "serial", "--seed", 5, "--quiet")
#: Kills per build (RELIABILITY_KILLS overrides it for a quicker local check).
KILLS = int(os.environ.get("RELIABILITY_KILLS", "10"))
WALL_CLOCK = {"wall_s"}


def metrics(run: Path) -> list[dict]:
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK}
            for line in (run / "metrics.jsonl").read_text().splitlines()]


def done(run: Path) -> int:
    """Generations recorded so far (a line torn by a kill not counted)."""
    from gaitlab.runs.store import RunStore

    return len(RunStore(run).read_metrics()) if (run / "metrics.jsonl").exists() else 0


def holds_lock(run: Path, proc: subprocess.Popen) -> bool:
    try:
        return (run / "run.lock").read_text().strip() == str(proc.pid)
    except OSError:
        return False


def attempt(run: Path) -> subprocess.Popen:
    args = ("resume", run, "--quiet") if (run / "config.json").is_file() else (*BUILD, "--out", run)
    if args[0] == "run" and run.exists():
        shutil.rmtree(run)  # killed before its config was written: nothing to resume, start it again
    return subprocess.Popen(gaitlab_cmd(*args), env=env_with(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def working_time(run: Path, proc: subprocess.Popen) -> float:
    """Seconds from the moment ``proc`` took the folder's lock until it ended."""
    while not holds_lock(run, proc):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err
    return time.monotonic() - t0


@pytest.mark.slow  # each attempt imports ribs (scipy, scikit-learn, numba): 10 attempts take minutes
def test_a_map_build_killed_at_random_moments_ends_with_the_same_map(tmp_path):
    ref = tmp_path / "ref"
    window = working_time(ref, attempt(ref))
    rng = np.random.default_rng(31)
    run = tmp_path / "run"
    kills = 0
    while kills < KILLS:
        proc = attempt(run)
        while not holds_lock(run, proc) and proc.poll() is None:
            time.sleep(0.005)
        left = 1.0 - done(run) / 6
        time.sleep(float(rng.uniform(0.0, 1.0)) * window * left)
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
            kills += 1
        else:
            assert proc.returncode == 0, proc.communicate()
            if done(run) == 6:  # finished before the kill: build again from a fresh folder
                shutil.rmtree(run)
    proc = attempt(run)
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err
    assert (run / "map.npz").read_bytes() == (ref / "map.npz").read_bytes()
    assert metrics(run) == metrics(ref)
    assert (run / "evaluations.jsonl").read_bytes() == (ref / "evaluations.jsonl").read_bytes()
