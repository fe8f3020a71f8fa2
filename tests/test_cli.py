"""The command line: the main job, determinism, gait evaluation and one-line errors."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

import pytest


def gaitlab(*args, cwd=None, env=None):
    proc = subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)
    return proc


def gaitlab_here(*args):
    """The console script's ``main`` in this process (no interpreter start-up): a CompletedProcess."""
    from gaitlab.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return subprocess.CompletedProcess(args, rc, out.getvalue(), err.getvalue())


def read_metrics(run_dir):
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_run_from_random_init_improves_over_generation_zero(tmp_path, engine):
    out = tmp_path / "run"
    proc = gaitlab("run", "--backend", engine, "--optimizer", "ga", "--controller", "sincos", "--generations", 6,
                   "--pop-size", 8, "--seed", 1, "--init", "random", "--duration", 3, "--out", out)
    assert proc.returncode == 0, proc.stderr
    metrics = read_metrics(out)
    assert [m["generation"] for m in metrics] == list(range(6))
    assert all({"generation", "best_score", "mean_score", "evaluations"} <= set(m) for m in metrics)
    assert metrics[-1]["evaluations"] == 48
    assert metrics[-1]["best_so_far"] > metrics[0]["best_score"], "no improvement over generation 0"
    # progress was printed, one line per generation
    assert proc.stdout.count("gen ") == 6
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["backend"] == engine and config["config"]["seed"] == 1
    gait = json.loads((out / "best_gait.json").read_text())
    assert gait["controller"]["name"] == "sincos" and len(gait["params"]) == 126
    assert gait["scores"][engine] == pytest.approx(metrics[-1]["best_so_far"])
    assert (out / "checkpoint.json").is_file()

    # the saved best gait scores the same when evaluated again
    proc = gaitlab("eval", out / "best_gait.json", "--backend", engine, "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["score"] == pytest.approx(gait["scores"][engine], abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_same_seed_same_scores(tmp_path, engine):
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = gaitlab("run", "--backend", engine, "--generations", 3, "--pop-size", 4, "--seed", 5,
                       "--init", "random", "--duration", 1, "--out", out, "--quiet")
        assert proc.returncode == 0, proc.stderr
        runs.append([(m["best_score"], m["mean_score"], m["min_score"]) for m in read_metrics(out)])
    assert runs[0] == runs[1]
    # and a different seed gives a different run
    out = tmp_path / "other"
    assert gaitlab("run", "--backend", engine, "--generations", 1, "--pop-size", 4, "--seed", 6, "--init", "random",
                   "--duration", 1, "--out", out, "--quiet").returncode == 0
    assert read_metrics(out)[0]["mean_score"] != runs[0][0][1]


def test_eval_preset_json(tmp_path):
    proc = gaitlab("eval", "--preset", "tripod", "--backend", "mujoco", "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)  # stdout holds exactly one JSON object
    assert {"score", "distance_m", "flipped"} <= set(res)
    assert res["distance_m"] >= 0.5 and res["flipped"] is False


def test_default_run_folder_is_created_under_runs(tmp_path):
    proc = gaitlab("run", "--generations", 1, "--duration", 1, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    folders = list((tmp_path / "runs").iterdir())
    assert len(folders) == 1 and folders[0].name.endswith("mujoco-ga-sincos-s0")
    assert len(read_metrics(folders[0])) == 1


@pytest.mark.slow
def test_existing_run_folder_is_not_overwritten(tmp_path):
    out = tmp_path / "run"
    assert gaitlab("run", "--generations", 1, "--duration", 1, "--out", out, "--quiet").returncode == 0
    before = (out / "metrics.jsonl").read_text()
    proc = gaitlab("run", "--generations", 1, "--duration", 1, "--out", out, "--quiet")
    assert proc.returncode == 2 and "already exists" in proc.stderr
    assert (out / "metrics.jsonl").read_text() == before


def _one_line_error(proc, *words):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_bad_options_give_one_line_errors(tmp_path):
    _one_line_error(gaitlab_here("run", "--backend", "nope", "--out", tmp_path / "a"), "unknown backend 'nope'", "mujoco")
    _one_line_error(gaitlab_here("run", "--pop-size", 0, "--out", tmp_path / "b"), "pop_size")
    _one_line_error(gaitlab_here("run", "--generations", "many"), "--generations")
    _one_line_error(gaitlab_here("run", "--optimizer-opt", "crossover=triple", "--out", tmp_path / "c"), "crossover")
    _one_line_error(gaitlab_here("run", "--optimizer-opt", "color=red", "--out", tmp_path / "c"), "unknown option 'color'")
    _one_line_error(gaitlab_here("eval", tmp_path / "missing.json"), "does not exist")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    _one_line_error(gaitlab_here("eval", bad), "not valid JSON")
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"controller": {"name": "sincos"}, "params": [0.1, 0.2]}))
    _one_line_error(gaitlab_here("eval", short), "expected 126 numbers")
    nan = tmp_path / "nan.json"
    nan.write_text('{"controller": "sincos", "params": [NaN]}')
    _one_line_error(gaitlab_here("eval", nan), "not finite")
    _one_line_error(gaitlab_here("eval", "--preset", "moonwalk"), "no preset 'moonwalk'")
    _one_line_error(gaitlab_here("eval"), "GAIT_FILE or --preset")
    # nothing was left behind by the failed runs
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_debug_shows_the_traceback(tmp_path):
    proc = gaitlab("--debug", "run", "--backend", "nope", "--out", tmp_path / "a")
    assert proc.returncode == 2 and "Traceback" in proc.stderr


def test_help_is_fast_and_loads_no_engine():
    code = ("import sys; from gaitlab.cli import main; "
            "rc = main(['--help']); "
            "bad = [m for m in ('mujoco', 'dm_control', 'pybullet') if m in sys.modules]; "
            "print('ENGINES', bad)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "ENGINES []" in proc.stdout
    assert "run" in proc.stdout and "plugins" in proc.stdout
