"""A Dask worker that dies mid-run: a real ``dask scheduler`` and ``dask worker`` processes (no nanny, so a
SIGKILLed worker stays dead, as when its machine is lost). The run goes on on the workers that are left with
the scores of a local run and each episode counted once; with none left it stops in one line (exit 3) and
``gaitlab resume`` continues it once a worker is back."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from reliability_plugins import env_with, gaitlab_cmd

distributed = pytest.importorskip("distributed")

RUN = ("run", "--generations", 5, "--pop-size", 8, "--duration", 1.0, "--seed", 4, "--init", "random", "--quiet")
WALL_CLOCK = {"wall_s"}


def metrics(run: Path) -> list[dict]:
    text = (run / "metrics.jsonl").read_text() if (run / "metrics.jsonl").exists() else ""
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK} for line in text.splitlines()]


def evaluations(run: Path) -> list[str]:
    return (run / "evaluations.jsonl").read_text().splitlines()


class Cluster:
    """A scheduler and named workers, each its own process (killed for real)."""

    def __init__(self, tmp: Path):
        self.file = tmp / "scheduler.json"
        self.env = env_with()
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--scheduler-file", str(self.file),
             "--port", "0", "--no-dashboard"], env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.workers: dict[str, subprocess.Popen] = {}
        deadline = time.monotonic() + 120
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline and self.scheduler.poll() is None, "the scheduler did not start"
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]

    def add_worker(self, name: str) -> None:
        self.workers[name] = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", str(self.file), "--nthreads",
             "1", "--no-nanny", "--name", name], env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def wait_for_workers(self, n: int) -> None:
        with distributed.Client(self.address, timeout=60) as client:
            client.wait_for_workers(n, timeout=120)

    def kill(self, name: str) -> None:
        proc = self.workers[name]
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL

    def close(self) -> None:
        for proc in [*self.workers.values(), self.scheduler]:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "run"
    proc = subprocess.run(gaitlab_cmd(*RUN, "--executor", "serial", "--out", out), capture_output=True, text=True,
                          env=env_with(), timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


def start_run(out: Path, address: str, *extra) -> subprocess.Popen:
    return subprocess.Popen(gaitlab_cmd(*RUN, "--address", address, "--out", out, *extra), env=env_with(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_generations(run: Path, proc: subprocess.Popen, n: int) -> None:
    deadline = time.monotonic() + 300
    while len(metrics(run)) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)


def assert_same_as_local(out: Path, local: Path) -> None:
    assert metrics(out) == metrics(local)
    rows = evaluations(out)
    assert rows == evaluations(local)  # every episode once, in order, with the local run's scores
    keys = [(json.loads(r)["generation"], json.loads(r)["index"]) for r in rows]
    assert len(set(keys)) == len(keys) == 5 * 8


@pytest.mark.slow  # a real scheduler and two workers, one killed mid-run
def test_a_killed_dask_worker_leaves_the_run_to_the_others(cluster, local_run, tmp_path):
    for name in ("a", "b"):
        cluster.add_worker(name)
    cluster.wait_for_workers(2)
    out = tmp_path / "run"
    proc = start_run(out, cluster.address)
    wait_for_generations(out, proc, 1)
    cluster.kill("a")  # mid-run: the next generation's chunks are in flight
    assert len(metrics(out)) < 5, "the run ended before the worker was killed"
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert_same_as_local(out, local_run)


@pytest.mark.slow
def test_no_dask_worker_left_stops_in_one_line_and_resumes(cluster, local_run, tmp_path):
    cluster.add_worker("only")
    cluster.wait_for_workers(1)
    out = tmp_path / "run"
    proc = start_run(out, cluster.address, "--executor-opt", "worker_timeout=3")
    wait_for_generations(out, proc, 1)
    cluster.kill("only")
    _, err = proc.communicate(timeout=600)
    lines = err.strip().splitlines()
    assert proc.returncode == 3 and len(lines) == 1 and "Traceback" not in err, err
    assert "no dask worker is left" in lines[0] and f"gaitlab resume {out}" in lines[0], lines[0]
    done = len(metrics(out))
    assert 1 <= done < 5 and (out / "checkpoint.json").is_file()
    cluster.add_worker("new")
    cluster.wait_for_workers(1)
    proc = subprocess.run(gaitlab_cmd("resume", out, "--quiet"), capture_output=True, text=True, env=env_with(),
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert_same_as_local(out, local_run)
