"""Bounded resources: a batch beyond the memory or time budget is refused in one line before anything is
built; a batch that fits only in parts is evaluated in chunks, with the same scores as in one piece."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.engine import budget
from gaitlab.engine.budget import BudgetError, parse_bytes, parse_seconds
from gaitlab.engine.episode import EpisodeSpec, build_episode

FAST = ["--generations", "1", "--executor", "serial", "--quiet"]


def refused_fast(tmp_path, monkeypatch, capsys, *args):
    """``gaitlab run ARGS`` in this process: exit 2, one line on stderr, within a second, nothing built."""
    from gaitlab import cli
    from gaitlab.engine import episode
    from gaitlab.runs import lifecycle

    def never(*a, **k):
        raise AssertionError("a simulator was built before the budget check")

    monkeypatch.setattr(lifecycle, "build_components", never)
    monkeypatch.setattr(episode, "make_backend", never)
    t0, cpu0 = time.perf_counter(), time.process_time()
    rc = cli.main(["run", *FAST, *args, "--out", str(tmp_path / "run")])
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    # within a second of this process's CPU time (the wall clock also counts the other jobs of a shared CI
    # machine); the wall clock only guards against a hang
    assert cpu < 1.0 and elapsed < 30, f"refused after {cpu:.2f} s of CPU, {elapsed:.2f} s of wall clock"
    assert not (tmp_path / "run").exists()
    return lines[0]


def test_a_huge_population_is_refused_in_one_line_within_a_second(tmp_path, monkeypatch, capsys):
    line = refused_fast(tmp_path, monkeypatch, capsys, "--pop-size", "1000000000")
    assert "a batch of 1000000000 episodes needs about" in line and "TB of memory" in line, line
    assert "--max-memory" in line and "budget of 4 GB" in line, line


def test_a_population_that_takes_too_long_is_refused(tmp_path, monkeypatch, capsys):
    line = refused_fast(tmp_path, monkeypatch, capsys, "--pop-size", "100000")  # fits 4 GB in chunks
    assert "a batch of 100000 episodes" in line and "--max-batch-time" in line and "budget of 1 h" in line, line


@pytest.mark.parametrize("case", [("--timestep", "1e-6"), ("--duration", "5000")])
def test_a_fine_timestep_or_a_long_episode_is_refused(tmp_path, monkeypatch, capsys, case):
    """MuJoCo holds every physics step of an episode in flight: one episode alone is over the budget."""
    line = refused_fast(tmp_path, monkeypatch, capsys, *case)
    assert line.startswith("gaitlab: error: one episode of") and "GB of memory" in line, line
    assert "--max-memory" in line and "--timestep" in line and "--duration" in line, line


def test_pybullet_records_at_the_control_rate_and_is_bounded_by_time(tmp_path, monkeypatch, capsys):
    line = refused_fast(tmp_path, monkeypatch, capsys, "--backend", "pybullet", "--timestep", "1e-6")
    assert "a batch of 8 episodes" in line and "--max-batch-time" in line, line
    line = refused_fast(tmp_path, monkeypatch, capsys, "--backend", "pybullet", "--duration", "5000",
                        "--max-memory", "200MB")
    assert line.startswith("gaitlab: error: one episode of 5002 s") and "budget of 200 MB" in line, line  # GA: + 2 s jitter


def test_budgets_are_options_of_run_config_and_resume(tmp_path, monkeypatch, capsys):
    from gaitlab.runs.config import RunConfig

    assert RunConfig().max_memory == 4e9 and RunConfig().max_batch_time == 3600
    with pytest.raises(ConfigError, match="max_memory"):
        RunConfig(max_memory=0)
    with pytest.raises(ConfigError, match="max_batch_time"):
        RunConfig.from_dict({"max_batch_time": float("inf")})
    # the budget is raised with the option the message names: the same long episode is then accepted
    line = refused_fast(tmp_path, monkeypatch, capsys, "--duration", "5000", "--max-memory", "1GB")
    assert "budget of 1 GB" in line
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import check_budget

    plan = check_budget(RunConfig(duration=5000, max_memory=parse_bytes("10GB"), max_batch_time=1e9), get_registry())
    assert plan.chunk >= 1 and plan.memory <= 10e9


def test_sizes_and_durations_parse():
    assert parse_bytes("4GB") == 4e9 and parse_bytes("512MiB") == 512 * 2**20 and parse_bytes("1.5e9") == 1.5e9
    assert parse_seconds("1h") == 3600 and parse_seconds("30min") == 1800 and parse_seconds("90") == 90
    for bad in ("4XB", "-1GB", "0", "", "inf"):
        with pytest.raises(ConfigError):
            parse_bytes(bad)
    with pytest.raises(ConfigError):
        parse_seconds("soon")


# ------------------------------------------------------------------------------ chunked evaluation
def budget_for_chunk(ev, batch: int, chunk: int) -> float:
    """The memory budget under which ``ev`` evaluates ``batch`` episodes in chunks of ``chunk``."""
    lo, hi = 1.0, 1e12
    for _ in range(200):
        mid = (lo + hi) / 2
        ev.max_memory = mid
        try:
            c = ev.plan(batch, keep_rollout=True).chunk
        except BudgetError:
            c = 0
        lo, hi = (mid, hi) if c < chunk else (lo, mid)
    ev.max_memory = hi
    assert ev.plan(batch, keep_rollout=True).chunk == chunk
    return hi


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_a_chunked_batch_scores_bit_identically(engine):
    ep = build_episode(EpisodeSpec(backend=engine, duration=0.3, measures=("duty-factor",),
                                   backend_config={"threads": 2} if engine == "mujoco" else {}))
    try:
        ev = ep.evaluator
        rng = np.random.default_rng(3)
        params = ep.controller.space.sample(rng, 7)
        whole = ev(params)
        budget_for_chunk(ev, 7, 3)
        seen = []
        ev.progress = lambda done, total: seen.append((done, total))
        parts = ev(params)
        assert seen == [(3, 7), (6, 7), (7, 7)]
        assert parts.scores.tobytes() == whole.scores.tobytes()
        assert parts.measures.tobytes() == whole.measures.tobytes() and parts.failures == whole.failures
        assert np.array_equal(parts.rollout.base_pos, whole.rollout.base_pos)
        assert ev(params, with_rollout=False).rollout is None
    finally:
        ep.close()


def test_a_run_in_chunks_reports_progress_and_matches_one_in_a_piece(tmp_path, capsys):
    from gaitlab.cli import main
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import check_budget
    from gaitlab.runs.config import RunConfig

    base = ["run", "--generations", "2", "--pop-size", "8", "--duration", "0.5", "--seed", "5", "--init", "random",
            "--executor", "serial", "--optimizer-opt", "tmax_jitter=false",
            "--no-score-cache"]  # every generation plays its whole batch (the cache would replay the kept half)
    assert main([*base, "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    cfg = RunConfig(optimizer_config={"pop_size": 8, "tmax_jitter": False}, duration=0.5, executor="serial")
    one = check_budget(cfg, get_registry())
    assert one.chunk == 8
    per = budget.episode_bytes(50, 18, 6)
    tight = one.memory - 5 * per  # room for 3 of the 8 episodes at once (serial: one in flight)
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "chunks"), "--max-memory", str(tight)]) == 0
    out = capsys.readouterr().out
    assert "gen    1/2  episodes 3/8" in out and "episodes 6/8" in out and "gen    2/2  episodes 8/8" in out, out

    def scores(run):
        return [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
                for line in (run / "metrics.jsonl").read_text().splitlines()]

    assert scores(tmp_path / "chunks") == scores(tmp_path / "whole")
    assert ((tmp_path / "chunks" / "evaluations.jsonl").read_text().replace(" ", "")
            == (tmp_path / "whole" / "evaluations.jsonl").read_text().replace(" ", ""))


def test_the_memory_estimate_bounds_what_a_batch_allocates():
    """The peak of what a MuJoCo batch allocates (numpy arrays, the rollout's state and sensor buffers included:
    tracemalloc traces them) stays under the estimate, and the estimate is no more than 3 times that peak.
    (PyBullet is left out: tracemalloc slows its Python step loop a hundredfold; it holds no physics-rate
    buffers, and the control-rate part of the estimate is the same for both.)"""
    import tracemalloc

    ep = build_episode(EpisodeSpec(duration=2.0, backend_config={"threads": 2}))
    try:
        params = np.tile(ep.controller.preset("tripod"), (4, 1))
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            ep.evaluator(params, with_rollout=False)
            peak = tracemalloc.get_traced_memory()[1] - base
        finally:
            tracemalloc.stop()
        estimate = ep.evaluator.plan(4).memory
        assert peak <= estimate <= 3 * peak, (peak, estimate)
    finally:
        ep.close()


def test_resume_raises_a_budget_for_itself_only(tmp_path, monkeypatch):
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import resume_run
    from gaitlab.runs.store import RunStore

    store = RunStore.create(tmp_path / "run", RunConfig(duration=5000, executor="serial").to_dict())
    store.close()
    with pytest.raises(BudgetError, match="one episode of 5002 s"):
        resume_run(store.path)
    with pytest.raises(ConfigError, match="resume cannot change seed"):
        resume_run(store.path, seed=3)

    class Built(Exception):
        pass

    def built(*a, **k):
        raise Built

    from gaitlab.runs import lifecycle

    monkeypatch.setattr(lifecycle, "build_components", built)
    with pytest.raises(Built):  # the raised budget passed the check; the run would now be built
        resume_run(store.path, max_memory=parse_bytes("20GB"), max_batch_time=1e9)
    assert RunStore(store.path).read_config()["max_memory"] == 4e9  # config.json keeps the run's own
