"""Checkpoint / resume: a `gaitlab run` killed with SIGKILL at any moment resumes to the same result.

The reference is one uninterrupted run. Each case kills the same run at another moment -- after k
progress lines (mid-generation, at varied k), before its first checkpoint, inside a checkpoint write
(temp file written, not yet renamed) and inside a metrics line (torn line) -- then `gaitlab resume`
must finish it with the same metrics.jsonl (every field but wall-clock time) and the same best gait.
The in-process kills (``GAITLAB_TEST_CRASH``) are injected from outside gaitlab by ``tests/faultinject``
(a ``sitecustomize`` on the subprocess's PYTHONPATH); gaitlab's own modules hold no test hooks.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.runs.store import RunStore

RUN = ["run", "--backend", "mujoco", "--generations", "12", "--pop-size", "8", "--duration", "1", "--seed", "4",
       "--init", "random"]
WALL_CLOCK = {"wall_s"}


def gaitlab(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout)


def scores(run_dir):
    """metrics.jsonl without wall-clock fields; the lines must all be complete JSON."""
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK} for line in lines]


def best_gait(run_dir):
    gait = json.loads((run_dir / "best_gait.json").read_text())
    gait["source"].pop("run")  # the folder's own path
    return gait


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "run"
    proc = gaitlab(*RUN, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


def kill_after_lines(out, k):
    """Start the run and SIGKILL it once it printed k progress lines (k = 0: once its folder exists)."""
    proc = subprocess.Popen([sys.executable, "-m", "gaitlab", *RUN, "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        if k == 0:
            deadline = time.monotonic() + 120
            while not (out / "metrics.jsonl").exists() and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.002)
        else:
            seen = 0
            for line in proc.stdout:
                seen += line.startswith("gen ")
                if seen >= k:
                    break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it was killed"


FAULTINJECT = Path(__file__).parent / "faultinject"


def crash_in_process(out, point):
    """Run with the fault injector: the process SIGKILLs itself at ``point`` (see tests/faultinject)."""
    path = os.pathsep.join(p for p in (str(FAULTINJECT), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "GAITLAB_TEST_CRASH": point, "PYTHONPATH": path}
    proc = gaitlab(*RUN, "--out", out, "--quiet", env=env)
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, proc.stderr)


CASES = {
    "before-first-checkpoint": lambda out: kill_after_lines(out, 0),
    "in-first-checkpoint-write": lambda out: crash_in_process(out, "checkpoint@1"),
    "in-checkpoint-write-6": lambda out: crash_in_process(out, "checkpoint@6"),
    "torn-metrics-line-4": lambda out: crash_in_process(out, "metrics@4"),
    "after-2-lines": lambda out: kill_after_lines(out, 2),
    "after-5-lines": lambda out: kill_after_lines(out, 5),
    "after-9-lines": lambda out: kill_after_lines(out, 9),
}


@pytest.mark.slow
@pytest.mark.parametrize("moment", list(CASES))
def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path, reference, moment):
    out = tmp_path / "run"
    CASES[moment](out)
    store = RunStore(out)
    done = len(store.read_metrics())
    assert done < 12
    if moment == "in-first-checkpoint-write":
        assert not (out / "checkpoint.json").exists() and list(out.glob(".checkpoint.json.*.tmp"))  # killed mid-write
    if moment == "torn-metrics-line-4":
        assert not (out / "metrics.jsonl").read_text().endswith("\n")

    proc = gaitlab("resume", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert scores(out) == scores(reference)
    assert best_gait(out) == best_gait(reference)
    assert not list(out.glob(".*.tmp")), "a temp file was left behind"

    # a finished run is not run again
    before = (out / "metrics.jsonl").read_text()
    proc = gaitlab("resume", out)
    assert proc.returncode == 0, proc.stderr
    assert "already complete" in proc.stdout and "gen " not in proc.stdout
    assert (out / "metrics.jsonl").read_text() == before


def test_resume_of_a_folder_that_is_no_run(tmp_path):
    for path in (tmp_path / "missing", tmp_path):
        proc = gaitlab("resume", path)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "Traceback" not in proc.stderr
    (tmp_path / "config.json").write_text("{ torn")
    proc = gaitlab("resume", tmp_path)
    assert proc.returncode == 2 and "damaged" in proc.stderr and "Traceback" not in proc.stderr


def test_store_metrics_truncation_and_damage(tmp_path):
    store = RunStore.create(tmp_path / "run", {"generations": 3})
    for g in range(3):
        store.append_metrics({"generation": g, "best_score": g / 3})
    with open(store.path / "metrics.jsonl", "a") as f:
        f.write('{"generation": 3, "best_sc')  # torn by a crash
    assert [r["generation"] for r in store.read_metrics()] == [0, 1, 2]
    store.truncate_metrics(2)
    assert (store.path / "metrics.jsonl").read_text().count("\n") == 2
    with pytest.raises(ConfigError, match="holds 2 generations but the checkpoint 3"):
        store.truncate_metrics(3)
    (store.path / "checkpoint.json").write_bytes(b"not json")
    with pytest.raises(ConfigError, match="damaged"):
        store.load_checkpoint()
    with pytest.raises(ConfigError, match="already exists"):
        RunStore.create(store.path, {})


def test_production_code_holds_no_test_hooks():
    """Faults are injected from outside (tests/faultinject): no gaitlab module reads a test variable, so a
    stray GAITLAB_TEST_* in a user's environment can never kill a real run."""
    root = Path(__file__).parent.parent / "gaitlab"
    offenders = [str(f.relative_to(root)) for f in root.rglob("*.py") if "GAITLAB_TEST" in f.read_text()]
    assert not offenders, offenders
