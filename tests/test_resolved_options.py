"""A run folder records the options its plugins resolved (their Config dataclasses, defaults filled in), and a
resume or a study's reuse of a folder made under other defaults is refused in one line, exit 2.

A changed default is simulated the way it shows on disk: the folder's recorded ``resolved`` edited to another
value (``resolved`` is outside ``config_sha256``, so the edit is not taken for a damaged config). Real runs on
MuJoCo, 0.5 s episodes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
from pathlib import Path

import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.runs.store import config_digest

#: A cheap run: random search with its default population (8) for 2 generations of 0.5 s episodes.
RUN = ["run", "--optimizer", "random", "--generations", "2", "--duration", "0.5", "--executor", "serial", "--quiet",
       "--no-report"]


def gaitlab(*args) -> tuple[int, str]:
    """The console script's ``main`` in this process: (exit status, stderr)."""
    from gaitlab.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return rc, err.getvalue()


def edit(run: Path, change) -> None:
    """Rewrite ``run``'s config.json after ``change(meta)`` (its checksum left as it was)."""
    f = run / "config.json"
    meta = json.loads(f.read_text())
    change(meta)
    f.write_text(json.dumps(meta))


def n_metrics(run: Path) -> int:
    return len((run / "metrics.jsonl").read_text().splitlines())


@pytest.fixture
def run(tmp_path):
    out = tmp_path / "run"
    rc, err = gaitlab(*RUN, "--out", out)
    assert rc == 0, err
    return out


def test_a_run_records_its_resolved_options_outside_the_checksum(run):
    from gaitlab.backends.mujoco import MujocoConfig
    from gaitlab.engine.registry import get_registry
    from gaitlab.optimizers.random_search import RandomSearchConfig
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.resolved import resolved_options

    meta = json.loads((run / "config.json").read_text())
    resolved = meta["resolved"]
    assert meta["config"]["optimizer_config"] == {}  # given: nothing; resolved: the default
    assert resolved["optimizer"] == {"pop_size": RandomSearchConfig().pop_size}
    mujoco = {k: v for k, v in dataclasses.asdict(MujocoConfig()).items() if k != "threads"}  # the executor's
    assert resolved["backends"] == {"mujoco": mujoco}
    assert set(resolved) == {"optimizer", "controller", "fitness", "backends", "measures"}
    assert resolved["controller"] and resolved["fitness"]  # sincos's and distance's options, every one
    assert meta["config_sha256"] == config_digest(meta["config"])  # the checksum is of the config alone
    assert resolved == resolved_options(RunConfig.from_dict(meta["config"]), get_registry())


def test_resume_refuses_a_folder_made_under_another_default(run):
    from gaitlab.optimizers.random_search import RandomSearchConfig
    from gaitlab.runs.lifecycle import resume_run

    now = RandomSearchConfig().pop_size
    old = now // 2
    edit(run, lambda meta: meta["resolved"]["optimizer"].update(pop_size=old))
    before = (run / "config.json").read_text()
    rc, err = gaitlab("resume", run, "--generations", 3, "--quiet", "--no-report")
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("gaitlab: error: "), err
    assert f"run folder {str(run)!r}" in err and "damaged" not in err, err
    assert f"optimizer 'random' pop_size: {old} recorded, {now} now" in err, err
    assert f"--optimizer-opt pop_size={old}" in err, err  # what to do
    assert n_metrics(run) == 2 and (run / "config.json").read_text() == before  # nothing ran or was rewritten
    with pytest.raises(ConfigError, match=f"pop_size: {old} recorded, {now} now"):
        resume_run(run)


def test_an_untouched_folder_resumes_and_one_without_a_record_resumes_with_a_warning(run):
    rc, err = gaitlab("resume", run, "--generations", 3, "--quiet", "--no-report")
    assert rc == 0 and "warning" not in err, err
    assert n_metrics(run) == 3
    edit(run, lambda meta: meta.pop("resolved"))  # a folder made before gaitlab recorded them
    rc, err = gaitlab("resume", run, "--generations", 4, "--quiet", "--no-report")
    assert rc == 0, err
    warnings = [line for line in err.splitlines() if "cannot be detected" in line]
    assert len(warnings) == 1 and warnings[0].startswith(f"gaitlab: warning: run folder {str(run)!r} "), err
    assert n_metrics(run) == 4
    assert "resolved" not in json.loads((run / "config.json").read_text())  # --generations keeps the file's keys


def test_bench_adapt_refuses_to_reuse_a_finished_run_made_under_another_default(tmp_path):
    from gaitlab.optimizers.ite import IteConfig

    out = tmp_path / "bench"
    bench = ["bench", "adapt", "--scenarios", "S1", "--optimizers", "ite", "--seeds", 1, "--budget", 1,
             "--out", out, "--no-report"]
    rc, err = gaitlab(*bench)
    assert rc == 0, err
    rc, err = gaitlab(*bench)  # a finished run, reused as it is
    assert rc == 0, err
    folder = out / "runs" / "S1" / "ite-s0"
    now = IteConfig().length_scale
    old = 2 * now
    edit(folder, lambda meta: meta["resolved"]["optimizer"].update(length_scale=old))
    rc, err = gaitlab(*bench)
    assert rc == 2, err
    err = "".join(ln for ln in err.splitlines(keepends=True) if not ln.startswith("warning: map "))  # other engine builds
    assert err.count("\n") == 1, err
    assert f"run folder {str(folder)!r}" in err and f"optimizer 'ite' length_scale: {old} recorded, {now} now" in err
    assert f"pass ite:length_scale={old} explicitly" in err and "new --out folder" in err, err


def test_compare_refuses_a_finished_run_made_under_another_fitness_default(tmp_path):
    from gaitlab.engine.registry import get_registry
    from gaitlab.fitnesses.distance import DistanceConfig
    from gaitlab.runs.config import RunConfig
    from gaitlab.studies.compare import parse_variant, run_comparison

    base = RunConfig(generations=1, duration=0.5, executor="serial")
    variants = [parse_variant("random:pop_size=2")]
    run_comparison(base, variants, [0], tmp_path, get_registry())
    (folder,) = (tmp_path / "runs").iterdir()
    now = DistanceConfig().yaw
    old = now + 0.5
    edit(folder, lambda meta: meta["resolved"]["fitness"].update(yaw=old))
    with pytest.raises(ConfigError) as info:
        run_comparison(base, variants, [0], tmp_path, get_registry())
    msg = str(info.value)
    assert "\n" not in msg and f"fitness 'distance' yaw: {old} recorded, {now} now" in msg, msg
    assert msg.endswith("use a new --out folder for this gaitlab's defaults"), msg
