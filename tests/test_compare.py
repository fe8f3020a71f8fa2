"""`gaitlab compare`: variants x seeds as ordinary run folders, a summary and the curves."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from gaitlab.cli import cli
from gaitlab.studies.compare import parse_variant


def test_parse_variant():
    v = parse_variant("single=ga:crossover=single-point,init=random")
    assert (v.label, v.optimizer, v.options) == ("single", "ga", {"crossover": "single-point", "init": "random"})
    assert parse_variant("cmaes").label == "cmaes"


@pytest.mark.slow
def test_compare_runs_every_variant_and_seed_and_resumes(tmp_path):
    out = tmp_path / "cmp"
    args = ["compare", "--variant", "u=ga:crossover=uniform,init=random,pop_size=4",
            "--variant", "s=ga:crossover=single-point,init=random,pop_size=4", "--optimizers", "random",
            "--seeds", "2", "--generations", "2", "--duration", "1", "--out", str(out)]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["variants"]) == {"u", "s", "random"}
    assert (out / "curves.png").stat().st_size > 1000
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["random-s0", "random-s1", "s-s0", "s-s1", "u-s0", "u-s1"]
    # same seed, same operator: the crossover is the only difference between u and s
    u = json.loads((out / "runs" / "u-s0" / "config.json").read_text())["config"]
    s = json.loads((out / "runs" / "s-s0" / "config.json").read_text())["config"]
    assert u["seed"] == s["seed"] == 0 and u["optimizer_config"]["crossover"] != s["optimizer_config"]["crossover"]
    # a second call reuses the finished runs and gives the same summary
    before = (out / "runs" / "u-s0" / "metrics.jsonl").read_text()
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert (out / "runs" / "u-s0" / "metrics.jsonl").read_text() == before
    assert json.loads((out / "summary.json").read_text())["variants"] == summary["variants"]


def test_gaits_and_plot_commands(tmp_path):
    runner = CliRunner()
    res = runner.invoke(cli, ["gaits", "--json"])
    assert res.exit_code == 0
    rows = {r["controller"]: r for r in json.loads(res.output)}
    assert {"tripod", "ripple", "wave"} <= set(rows["sincos"]["presets"]) and rows["sincos"]["params"] == 126
    png = tmp_path / "gait.png"
    res = runner.invoke(cli, ["plot", "gait", "--preset", "tripod", "--duration", "3", "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:4] == b"\x89PNG"
    run = tmp_path / "run"
    assert runner.invoke(cli, ["run", "--generations", "2", "--duration", "1", "--out", str(run), "--quiet"]).exit_code == 0
    curve = tmp_path / "curve.png"
    res = runner.invoke(cli, ["plot", "run", str(run), "--out", str(curve)])
    assert res.exit_code == 0, res.output
    assert curve.read_bytes()[:4] == b"\x89PNG"
