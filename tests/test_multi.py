"""Scoring on several engines and under randomised physics (gaitlab.engine.multi), on the real engines.

Small budgets: 1-2 s episodes, populations of 4-8, 2-3 generations.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.engine.multi import (
    aggregate_scores,
    draw_physics,
    parse_aggregate,
    run_variants,
    search_key,
    timestep_choices,
)
from gaitlab.engine.registry import get_registry
from gaitlab.runs.build import build_components
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import resume_run, start_run

RANGES = {"friction": [0.6, 1.4], "gain": [0.8, 1.2], "torque": [0.7, 1.0], "mass": [0.9, 1.1],
          "latency": [0.0, 0.03], "timestep": [0.001, 0.002]}


def test_aggregates_by_hand():
    s = np.array([[1.0, -10.0, 2.0], [3.0, 1.0, 2.0]])  # (V=2, B=3)
    assert aggregate_scores(s, "min").tolist() == [1.0, -10.0, 2.0]
    assert aggregate_scores(s, "mean").tolist() == [2.0, -4.5, 2.0]
    assert aggregate_scores(s, "max").tolist() == [3.0, 1.0, 2.0]
    assert aggregate_scores(s, "quantile:0.5").tolist() == [2.0, -4.5, 2.0]
    for bad in ("median", "quantile:2", "quantile:x", "quantile"):
        with pytest.raises(ConfigError):
            parse_aggregate(bad)


def test_physics_draws_seeded_and_in_range():
    a = draw_physics(RANGES, 6, seed=3, control_dt=0.01)
    assert a == draw_physics(RANGES, 6, seed=3, control_dt=0.01)
    assert a != draw_physics(RANGES, 6, seed=4, control_dt=0.01)
    for d in a:
        for name in ("friction", "gain", "torque", "mass", "latency"):
            assert RANGES[name][0] - 1e-12 <= d[name] <= RANGES[name][1] + 1e-12
        assert round(d["latency"] / 0.01, 9).is_integer()  # whole control steps
        assert d["timestep"] in timestep_choices(0.001, 0.002, 0.01)
    assert timestep_choices(0.001, 0.002, 0.01) == pytest.approx([0.002, 0.01 / 6, 0.01 / 7, 0.00125, 0.01 / 9, 0.001])
    with pytest.raises(ConfigError, match="no divisor"):
        timestep_choices(0.003, 0.0031, 0.01)


@pytest.mark.parametrize("kwargs, match", [
    ({"backend": "mujoco,mujoco"}, "twice"),
    ({"backend": "mujoco,"}, "comma-separated"),
    ({"aggregate": "median"}, "aggregate"),
    ({"randomize": {"gravity": [1, 2]}}, "unknown range 'gravity'"),
    ({"randomize": {"friction": [1.5, 0.5]}}, "LO <= HI"),
    ({"randomize": {"friction": "a:b"}}, "two numbers"),
    ({"draws": 3}, "needs randomize"),
])
def test_bad_options_are_one_line_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        RunConfig(**kwargs)


def test_variants_and_keys():
    cfg = RunConfig(backend="mujoco,pybullet", randomize=RANGES, draws=2, seed=5)
    vs = run_variants(cfg)
    assert [v.key for v in vs] == ["mujoco#0", "mujoco#1", "pybullet#0", "pybullet#1"]
    assert vs[0].physics == vs[2].physics and vs[0].physics != vs[1].physics  # the same draws on each engine
    assert search_key(cfg) == "mujoco+pybullet~2:min"
    assert search_key(RunConfig(backend="mujoco,pybullet", aggregate="mean")) == "mujoco+pybullet:mean"
    assert search_key(RunConfig()) == "mujoco"
    with pytest.raises(ConfigError, match="fidelity"):
        run_variants(RunConfig(backend="mujoco,pybullet", fidelity="fast"))


def test_physics_defect_changes_both_engines_alike():
    """Mass, gains and friction drawn into the robot reach both engines' models (total mass agrees)."""
    from gaitlab.engine.episode import build_episode
    from gaitlab.runs.build import episode_spec

    reg = get_registry()
    masses = {}
    for engine in ("mujoco", "pybullet"):
        cfg = RunConfig(backend=engine, defects=({"name": "physics", "mass": 1.5, "gain": 0.5},), duration=1.0)
        ep = build_episode(episode_spec(cfg, reg), reg)
        try:
            assert ep.robot.body.mass == pytest.approx(1.8)
            assert all(s.kp == pytest.approx(4.0) for leg in ep.robot.legs for s in leg.servos)
            masses[engine] = ep.robot.total_mass
            if engine == "mujoco":
                assert ep.backend.model_mass(ep.model) == pytest.approx(ep.robot.total_mass, rel=1e-6)
        finally:
            ep.close()
    assert masses["mujoco"] == pytest.approx(masses["pybullet"])


def _scores_of(cfg, params):
    comps = build_components(cfg, get_registry())
    try:
        res = comps.evaluator(params, with_rollout=False)
        return res.scores, res.variant_scores
    finally:
        comps.close()


@pytest.mark.slow
def test_cross_engine_scores_are_each_engines_own():
    """Scored on both engines, each variant's score is what that engine alone gives; the search sees the min."""
    rng = np.random.default_rng(0)
    base = dict(duration=1.5, scenario="study-light")
    comps = build_components(RunConfig(**base), get_registry())
    params = comps.controller.space.sample(rng, 4)
    comps.close()
    both, per = _scores_of(RunConfig(backend="mujoco,pybullet", **base), params)
    alone = {e: _scores_of(RunConfig(backend=e, **base), params)[0] for e in ("mujoco", "pybullet")}
    np.testing.assert_array_equal(per["mujoco"], alone["mujoco"])
    np.testing.assert_array_equal(per["pybullet"], alone["pybullet"])
    np.testing.assert_array_equal(both, np.minimum(alone["mujoco"], alone["pybullet"]))
    assert not np.array_equal(alone["mujoco"], alone["pybullet"])  # two engines, two answers


@pytest.mark.slow
def test_randomized_physics_deterministic_whatever_the_workers():
    rng = np.random.default_rng(1)
    base = dict(duration=1.0, randomize=RANGES, draws=3, aggregate="mean", seed=2)
    comps = build_components(RunConfig(**base), get_registry())
    params = comps.controller.space.sample(rng, 4)
    comps.close()
    a, pa = _scores_of(RunConfig(backend="pybullet", executor="processes", workers=1, **base), params)
    b, pb = _scores_of(RunConfig(backend="pybullet", executor="processes", workers=2, **base), params)
    np.testing.assert_array_equal(a, b)
    assert pa.keys() == pb.keys() == {"pybullet#0", "pybullet#1", "pybullet#2"}
    m1, pm1 = _scores_of(RunConfig(backend="mujoco", workers=1, **base), params)
    m2, _ = _scores_of(RunConfig(backend="mujoco", workers=2, **base), params)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(m1, np.mean(np.stack(list(pm1.values())), axis=0))
    assert len({tuple(v) for v in pm1.values()}) == 3  # three draws, three physics
    c, _ = _scores_of(RunConfig(backend="mujoco", **{**base, "seed": 3}), params)
    assert not np.array_equal(m1, c)  # another seed, other draws


@pytest.mark.slow
def test_cross_engine_run_records_every_engine(tmp_path):
    cfg = RunConfig(backend="mujoco,pybullet", aggregate="mean", generations=2, duration=1.0, seed=3,
                    optimizer_config={"pop_size": 4, "init": "random"})
    res = start_run(cfg, out=tmp_path / "run")
    metrics = [json.loads(line) for line in (res.path / "metrics.jsonl").read_text().splitlines()]
    assert set(metrics[0]["variants"]) == {"mujoco", "pybullet"}
    rows = [json.loads(line) for line in (res.path / "evaluations.jsonl").read_text().splitlines()]
    for r in rows:
        assert r["score"] == pytest.approx((r["scores"]["mujoco"] + r["scores"]["pybullet"]) / 2)
    best = json.loads((res.path / "best_gait.json").read_text())
    assert set(best["scores"]) == {"mujoco+pybullet:mean", "mujoco", "pybullet"}
    assert best["scores"]["mujoco+pybullet:mean"] == pytest.approx(res.best_score)
    top = json.loads((res.path / "top_gaits.json").read_text())["gaits"]
    assert all({"mujoco", "pybullet"} <= set(g["scores"]) for g in top)
    assert "mujoco+pybullet" in RunConfig(backend="mujoco,pybullet").label
    from gaitlab.reports.run_report import ReportOptions, write_run_report

    write_run_report(res.path, options=ReportOptions(clip=False))
    md = (res.path / "report.md").read_text()
    assert "mujoco and pybullet (mean of the scores)" in md and "on mujoco" in md


@pytest.mark.slow
def test_cross_engine_run_resumes_after_a_kill(tmp_path):
    """SIGKILL a cross-engine run after its second generation; resumed, it ends as the uninterrupted one."""
    args = ["run", "--backend", "mujoco,pybullet", "--generations", "4", "--pop-size", "4", "--duration", "1",
            "--seed", "7", "--init", "random", "--quiet", "--no-report"]
    ref = tmp_path / "ref"
    proc = subprocess.run([sys.executable, "-m", "gaitlab", *args, "--out", str(ref)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    killed = tmp_path / "killed"
    p = subprocess.Popen([sys.executable, "-m", "gaitlab", *[a for a in args if a != "--quiet"], "--out", str(killed)],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        for _ in range(2):
            assert p.stdout.readline().startswith("gen")
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait(timeout=60)
    assert len((killed / "metrics.jsonl").read_text().splitlines()) < 4
    resume_run(killed)

    def strip(path):
        return [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
                for line in (path / "metrics.jsonl").read_text().splitlines()]

    assert strip(killed) == strip(ref)
    a, b = (json.loads((p / "best_gait.json").read_text()) for p in (ref, killed))
    assert a["params"] == b["params"] and a["scores"] == b["scores"]


def test_episodic_learners_refuse_several_engines():
    with pytest.raises(ConfigError, match="one engine"):
        build_components(RunConfig(backend="mujoco,pybullet", optimizer="qlearning", controller="poses"),
                         get_registry())


def test_engines_run_side_by_side():
    """The engines' batches overlap in time (one lane each), the results land in variant order."""
    import threading
    import time

    cfg = RunConfig(backend="mujoco,pybullet", duration=1.0)
    comps = build_components(cfg, get_registry())
    try:
        spans = {}
        for v, ev in zip(comps.evaluator.variants, comps.evaluator.evaluators):
            def timed(*a, _ev=ev, _key=v.key, **k):
                t0 = time.perf_counter()
                out = type(_ev).__call__(_ev, *a, **k)
                spans[_key] = (t0, time.perf_counter(), threading.current_thread().name)
                return out
            ev.__call__ = timed  # instance attribute: MultiEvaluator calls evaluators[i](...)
        comps.evaluator.evaluators = [e.__call__ for e in comps.evaluator.evaluators]
        params = comps.controller.space.sample(np.random.default_rng(0), 4)
        res = comps.evaluator(params, with_rollout=False)
    finally:
        comps.close()
    (a0, a1, ta), (b0, b1, tb) = spans["mujoco"], spans["pybullet"]
    assert ta != tb and a0 < b1 and b0 < a1  # two threads, overlapping
    assert list(res.variant_scores) == ["mujoco", "pybullet"]
