"""The progress display: rich's time left and rates in the plain lines, a study's bar over its runs, and the
note on a jittered-t_max generation whose best is above the best so far."""

from __future__ import annotations

from gaitlab.cli.progress import _with_progress, jitter_note, study_progress


def _rec(g, best, so_far, duration=10.0):
    return {"generation": g, "best_score": best, "mean_score": 0.0, "best_so_far": so_far, "evaluations": 8 * (g + 1),
            "flipped": 0, "unstable": 0, "wall_s": 0.01, "duration_s": duration}


def test_a_jittered_generation_above_the_best_so_far_says_why(capsys):
    assert jitter_note(_rec(0, 1.0, 1.0)) == ""
    assert "11.37 s episodes, jittered t_max" in jitter_note(_rec(1, 1.4, 1.0, 11.37))

    def fn(progress, batches):
        for g, (best, so_far, dur) in enumerate([(1.0, 1.0, 10.0), (1.4, 1.0, 11.37), (1.2, 1.2, 10.0)]):
            batches(g, 4, 8)
            progress(_rec(g, best, so_far, dur))
        return "done"

    assert _with_progress(fn, 3, quiet=False) == "done"
    lines = capsys.readouterr().out.splitlines()
    gens = [line for line in lines if line.startswith("gen") and "best so far" in line]
    assert len(gens) == 3 and "episodes 4/8" in lines[0]
    assert "jittered t_max" in gens[1] and "jittered t_max" not in gens[0] + gens[2]
    assert gens[0].endswith("- evals/s  ETA --:--")  # rich estimates from the second generation on
    assert "evals/s  ETA 00:00" in gens[2] and "- evals/s" not in gens[2]


def test_a_study_prints_each_run_with_the_time_left(capsys):
    with study_progress(2) as note:
        note("first run")
        note("second run")
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("first run  (ETA") and out[1] == "second run  (ETA 00:00)", out
