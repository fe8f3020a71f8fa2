"""A full disk: real gaitlab processes under a file-size limit (``RLIMIT_FSIZE``, with ``SIGXFSZ`` ignored, so a
write past it fails with ``EFBIG`` as a write to a full disk fails with ``ENOSPC``). Each must end in one line
naming the file and the cause, exit 2, with the previous checkpoint readable; ``gaitlab resume`` without the
limit then ends exactly where an uninterrupted run ends. With ``unshare`` allowed, a real 64 KiB tmpfs gives
``ENOSPC`` itself."""

from __future__ import annotations

import json
import resource
import shutil
import signal
import subprocess
from pathlib import Path

import pytest
from reliability_plugins import env_with, gaitlab_cmd

from gaitlab.formats import plaindata

RUN = ("run", "--generations", 4, "--pop-size", 4, "--duration", 0.3, "--executor", "serial", "--quiet", "--seed", 3)
WALL_CLOCK = {"wall_s"}


def limited(limit: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # inherited by exec: the write fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def gaitlab(*args, limit: int | None = None, env=None):
    return subprocess.run(gaitlab_cmd(*args), capture_output=True, text=True, env=env or env_with(), timeout=600,
                          preexec_fn=limited(limit) if limit else None)


def metrics(run: Path) -> list[dict]:
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK}
            for line in (run / "metrics.jsonl").read_text().splitlines()]


def evaluations(run: Path) -> list[str]:
    return (run / "evaluations.jsonl").read_text().splitlines()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    proc = gaitlab(*RUN, "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out


def assert_disk_full_line(proc, folder: Path) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    line = lines[0]
    assert line.startswith(f"gaitlab: error: cannot write '{folder}"), line
    assert "(EFBIG)" in line or "(ENOSPC)" in line, line
    return line


@pytest.mark.slow  # a run, a resume and a reference run; test_a_real_full_disk_enospc stays in the fast subset
@pytest.mark.parametrize("limit", [7_000, 12_000])  # hit at generation 0 / 1
def test_a_full_disk_stops_the_run_in_one_line_and_resume_continues(reference, tmp_path, limit):
    out = tmp_path / "run"
    proc = gaitlab(*RUN, "--out", out, limit=limit)
    assert_disk_full_line(proc, out)
    assert not list(out.glob(".*.tmp")), "a failed write left its temp file"
    if plaindata.exists_plain(out / "checkpoint"):
        state = plaindata.load_plain(out / "checkpoint")  # the previous checkpoint is whole
        assert state["generation"] < 4
    proc = gaitlab("resume", out, "--quiet")  # space is back
    assert proc.returncode == 0, proc.stderr
    assert metrics(out) == metrics(reference)
    assert evaluations(out) == evaluations(reference)
    assert (out / "best_gait.json").read_bytes() == (reference / "best_gait.json").read_bytes().replace(
        str(reference).encode(), str(out).encode())


@pytest.mark.slow  # map-elites imports ribs (scipy, scikit-learn, numba): a minute or more per process
def test_a_full_disk_while_a_map_artifact_is_written(tmp_path):
    out = tmp_path / "map"
    args = ("run", "--optimizer", "map-elites", "--optimizer-opt", "batch_size=1", "--generations", 1,
            "--duration", 0.3, "--executor", "serial", "--quiet", "--out", out)
    ref = tmp_path / "ref"
    proc = gaitlab(*args[:-1], ref)
    assert proc.returncode == 0, proc.stderr
    size = (ref / "map.npz").stat().st_size
    others = max(f.stat().st_size for f in ref.iterdir() if f.name != "map.npz")
    assert size > others, (size, others)  # one elite: the map is the largest file, the limit stops it first
    proc = gaitlab(*args, limit=(size + others) // 2)
    line = assert_disk_full_line(proc, out)
    assert "map.npz" in line, line
    assert not (out / "map.npz").exists() and not list(out.glob(".*.tmp"))
    proc = gaitlab("run", *args[1:])  # nothing was recorded, so nothing is left: the run starts again
    assert proc.returncode == 0, proc.stderr
    assert (out / "map.npz").read_bytes() == (ref / "map.npz").read_bytes().replace(str(ref).encode(),
                                                                                      str(out).encode())


@pytest.mark.slow  # three processes, one of them a report (plots and a replay)
def test_a_full_disk_while_a_report_is_written(reference, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    env = env_with()
    env.pop("GAITLAB_NO_REPORT")
    proc = gaitlab("report", run, "--no-clip", env=env)  # a whole report first
    assert proc.returncode == 0, proc.stderr
    page = (run / "report.html").read_bytes()
    proc = gaitlab("report", run, "--no-clip", limit=len(page) // 2, env=env)
    line = assert_disk_full_line(proc, run)
    assert "report" in line, line
    assert (run / "report.html").read_bytes().endswith(b"</html>\n") or \
        (run / "report.html").read_bytes().rstrip().endswith(b"</html>"), "the previous report was torn"


def _can_mount_tmpfs(tmp: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {tmp}"],
                           capture_output=True)
    return probe.returncode == 0


def test_a_real_full_disk_enospc(reference, tmp_path):
    """The same on a real 64 KiB file system (a tmpfs in a private mount namespace: nothing outside sees it)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _can_mount_tmpfs(disk):
        pytest.skip("cannot mount a tmpfs in a user namespace here")
    out = disk / "run"
    script = (f"mount -t tmpfs -o size=64k tmpfs {disk} && "
              f"{' '.join(map(str, gaitlab_cmd(*RUN[:2], 12, *RUN[3:], '--out', out)))}; rc=$?; "
              f"cp -a {disk}/run {tmp_path}/copy 2>/dev/null; exit $rc")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, env=env_with(),
                          timeout=600)
    assert_disk_full_line(proc, out)
    assert "(ENOSPC)" in proc.stderr, proc.stderr
    copy = tmp_path / "copy"
    if plaindata.exists_plain(copy / "checkpoint"):
        plaindata.load_plain(copy / "checkpoint")
