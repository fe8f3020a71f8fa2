"""Two commands on one run folder at once, each a real process: two ``gaitlab resume`` started together (one
runs, the other is refused in one line or finds the run complete; the folder ends as an uninterrupted run's),
a ``report`` while a run holds the folder (refused in one line, naming the holder's pid) and a ``resume``
while a report reads it (refused in one line). The holders below take the folder's lock exactly as ``resume``
and ``report`` do, and keep it until the test lets go, so the overlap is certain."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from reliability_plugins import env_with, gaitlab_cmd

RUN = ("run", "--pop-size", 4, "--duration", 0.3, "--executor", "serial", "--seed", 6, "--quiet")
WALL_CLOCK = {"wall_s"}

HOLD = {  # a process that holds the folder as a run / resume does, or as a report reads it, until stdin closes
    "run": "s = RunStore(sys.argv[1]); s.lock(); print('held', flush=True); sys.stdin.read()",
    "report": "with RunStore(sys.argv[1]).reading():\n    print('held', flush=True); sys.stdin.read()",
}


def gaitlab(*args, env=None):
    return subprocess.run(gaitlab_cmd(*args), capture_output=True, text=True, env=env or env_with(), timeout=600)


def metrics(run: Path) -> list[dict]:
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK}
            for line in (run / "metrics.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("race")
    ref, short = root / "ref", root / "short"
    for out, gens in ((ref, 4), (short, 1)):
        proc = gaitlab(*RUN, "--generations", gens, "--out", out)
        assert proc.returncode == 0, proc.stderr
    return ref, short


class Holder:
    def __init__(self, run: Path, how: str):
        code = f"import sys\nfrom gaitlab.runs.store import RunStore\n{HOLD[how]}"
        self.proc = subprocess.Popen([sys.executable, "-c", code, str(run)], env=env_with(), stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "held"

    def release(self) -> None:
        self.proc.communicate(timeout=60)
        assert self.proc.returncode == 0


def one_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.slow  # the folder's lock itself is checked by the two tests below and tests/test_runs.py
def test_two_resumes_at_once_one_runs_and_nothing_is_torn(runs, tmp_path):
    import shutil

    ref, short = runs
    run = tmp_path / "run"
    shutil.copytree(short, run)
    procs = [subprocess.Popen(gaitlab_cmd("resume", run, "--generations", 4, "--quiet"), env=env_with(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p, *p.communicate(timeout=600)) for p in procs]
    ran = [r for r in results if r[0].returncode == 0 and "best score" in r[1]]
    assert len(ran) == 1, [(p.returncode, out, err) for p, out, err in results]
    for p, out, err in results:
        if p.returncode != 0:
            assert p.returncode == 2 and len(err.strip().splitlines()) == 1, err
            assert "is in use by another gaitlab process" in err, err
        elif "best score" not in out:
            assert "already complete" in out, out
    assert metrics(run) == metrics(ref)
    assert (run / "evaluations.jsonl").read_bytes() == (ref / "evaluations.jsonl").read_bytes()
    assert not list(run.glob(".*.tmp"))


def test_a_report_is_refused_while_a_run_holds_the_folder(runs, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(runs[0], run)
    holder = Holder(run, "run")
    try:
        env = env_with()
        env.pop("GAITLAB_NO_REPORT")
        proc = gaitlab("report", run, "--no-clip", env=env)
        line = one_line(proc)
        assert f"is in use by a running gaitlab process (pid {holder.proc.pid})" in line, line
        assert not (run / "report.html").exists()
    finally:
        holder.release()


@pytest.mark.slow  # the lock itself: test_a_report_is_refused_while_a_run_holds_the_folder
def test_a_resume_is_refused_while_a_report_reads_the_folder(runs, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(runs[1], run)
    before = {f.name: f.read_bytes() for f in run.iterdir() if f.is_file() and f.name != "run.lock"}
    holder = Holder(run, "report")
    try:
        proc = gaitlab("resume", run, "--generations", 4, "--quiet")
        assert "is being read by another gaitlab process" in one_line(proc)
        assert {f.name: f.read_bytes() for f in run.iterdir() if f.is_file() and f.name != "run.lock"} == before
    finally:
        holder.release()
    proc = gaitlab("resume", run, "--generations", 4, "--quiet")  # the reader is gone
    assert proc.returncode == 0, proc.stderr
    assert metrics(run) == metrics(runs[0])
