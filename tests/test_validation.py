"""``gaitlab validate`` on the real engines (short episodes, reduced sweeps), the report's HTML, and a
headless-Chromium screenshot of it (skipped when chromium is not installed)."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.reports.validation import TOLERANCES, compare, spearman

pytest.importorskip("matplotlib")


def gaitlab(*args):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("validate") / "report"
    proc = gaitlab("validate", "--preset", "tripod", "--backends", "mujoco,pybullet", "--duration", 2, "--seeds", 2,
                   "--frictions", "0.5,1", "--timesteps", "0.002,0.005", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "report:" in proc.stdout
    return out


@pytest.mark.slow
def test_report_content(report_dir):
    data = json.loads((report_dir / "report.json").read_text())
    gait = data["gait"]
    assert gait["backends"] == ["mujoco", "pybullet"]
    assert len(gait["episodes"]["mujoco"]) == 2  # nominal + one noisy seed
    flagged = {r["metric"]: r["flag"] for r in gait["comparison"] if not r.get("info")}
    assert set(flagged) == set(TOLERANCES)
    assert set(flagged.values()) <= {"pass", "warn"}
    for e in ("mujoco", "pybullet"):
        m = gait["metrics"][e]
        assert 0.1 < m["distance_m"] < 0.6  # the tripod walks ~0.14 m/s
        assert m["cot"] > 0 and len(m["slip_share"]) == 6
        assert [p["factor"] for p in gait["sweeps"]["friction"][e]] == [0.5, 1.0]
        assert [p["timestep"] for p in gait["sweeps"]["timestep"][e]] == [0.002, 0.005]
    assert flagged["flipped"] == "pass"
    assert gait["verdict"] and any("agree" in line for line in gait["verdict"])
    for name in data["figures"]:
        assert (report_dir / name).stat().st_size < 300_000
    md = (report_dir / "report.md").read_text()
    assert "## Verdict" in md and all(f"]({name})" in md for name in data["figures"])


@pytest.mark.slow  # a two-engine report with sweeps; tests/test_validation_clip.py writes one in the fast subset
def test_html_embeds_every_plot_and_has_no_external_references(report_dir):
    html = (report_dir / "report.html").read_text()
    figures = json.loads((report_dir / "report.json").read_text())["figures"]
    assert {"trajectory.png", "distance.png", "attitude.png", "gait_diagram.png", "foot_slip.png",
            "sweep_friction.png", "sweep_timestep.png"} <= set(figures)
    uris = re.findall(r'<img [^>]*src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(uris) == len(figures)
    for name, b64 in zip(figures, uris):
        assert base64.b64decode(b64) == (report_dir / name).read_bytes()
    # nothing the page would fetch: every src/href is a data URI or an in-page anchor
    for attr in re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', html):
        assert attr.startswith(("data:", "#")), attr
    assert not re.search(r"<(script|link|iframe|object|embed)\b", html, re.I)
    assert "url(" not in html and "@import" not in html
    assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", html, re.I)


@pytest.mark.slow
def test_chromium_renders_the_plots(report_dir, tmp_path):
    from gaitlab.reports.browser import find_chromium, screenshot

    if find_chromium() is None:
        pytest.skip("chromium is not installed")
    iio = pytest.importorskip("imageio.v3")
    png = screenshot(report_dir / "report.html", tmp_path / "shot.png", width=1200, height=6000)
    img = iio.imread(png)[..., :3].astype(int)
    assert img.shape[:2] == (6000, 1200)

    def near(rgb):  # pixels of an engine's line colour: they only appear inside the plots
        return np.all(np.abs(img - np.array(rgb)) < 40, axis=2)

    blue, red = near((31, 119, 180)), near((214, 39, 40))
    assert blue.sum() > 2000 and red.sum() > 2000
    rows = np.flatnonzero(blue.any(axis=1) | red.any(axis=1))
    assert rows.max() - rows.min() > 2500, "plots should run down the whole page"


@pytest.mark.slow
def test_validate_run_folder_ranks_its_top_gaits(tmp_path):
    from gaitlab.engine.registry import get_registry
    from gaitlab.reports.validation import installed_backends

    run = tmp_path / "run"
    proc = gaitlab("run", "--generations", 2, "--pop-size", 4, "--seed", 2, "--init", "random", "--duration", 2,
                   "--out", run, "--quiet")
    assert proc.returncode == 0, proc.stderr
    top = json.loads((run / "top_gaits.json").read_text())["gaits"]
    scores = [g["scores"]["mujoco"] for g in top]
    assert 1 < len(top) <= 8 and scores == sorted(scores, reverse=True)
    proc = gaitlab("validate", run, "--no-sweeps", "--top-k", 3, "--quiet")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((run / "report" / "report.json").read_text())
    r = data["runs"]["runs"][0]
    assert r["origin"] == "mujoco" and r["k"] == 3
    same = [k for k in range(3) if r["recorded_duration_s"][k] == 2.0]  # not a t_max-jittered generation
    assert same and np.allclose([r["scores"]["mujoco"][k] for k in same], [r["recorded"][k] for k in same],
                                atol=1e-9)  # deterministic re-evaluation
    engines = installed_backends(get_registry())  # the default: every installed engine (Drake too, if it is)
    assert set(r["spearman"]) == set(engines) - {"mujoco"}
    assert set(data["runs"]["transfer"][run.name]) == set(engines)
    html = (run / "report" / "report.html").read_text()
    assert "Transfer matrix" in html and html.count("data:image/png;base64,") == len(data["figures"])


@pytest.mark.parametrize("args, message", [
    ((), "give a gait file"),
    (("--preset", "tripod", "--timesteps", "0.004"), "does not divide the control period"),
    (("--preset", "tripod", "--backends", "mujoco,nope"), "unknown backend 'nope'"),
    (("--preset", "tripod", "--seeds", "0"), "--seeds must be >= 1"),
])
def test_errors_are_one_line(args, message):
    proc = gaitlab("validate", *args)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_spearman_and_compare():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert spearman([1, 2, 3, 4, 5], [5, 6, 7, 8, 7]) == pytest.approx(0.8207826816681233)  # scipy's answer
    assert spearman([1, 1], [2, 3]) is None and spearman([1], [2]) is None
    rows = {r["metric"]: r for r in compare({"a": {"distance_m": 1.0, "lateral_m": 0.0, "flipped": False},
                                             "b": {"distance_m": 1.14, "lateral_m": 0.2, "flipped": True}})}
    assert rows["distance_m"]["flag"] == "pass"  # within 15 %
    assert rows["distance_m"]["diff"]["b"] == pytest.approx(0.14)
    assert rows["lateral_m"]["flag"] == "warn"   # more than 0.1 m
    assert rows["flipped"]["flag"] == "warn"
    assert rows["cot"]["flag"] is None           # undefined on both


# ------------------------------------------------------------------------------- three engines (engine-free)
THREE = {"mujoco": {"distance_m": 2.0, "slip_distance_ratio": 0.12, "flipped": False, "lateral_m": 0.0},
         "pybullet": {"distance_m": 1.0, "slip_distance_ratio": 0.55, "flipped": True, "lateral_m": 0.05},
         "drake": {"distance_m": 1.9, "slip_distance_ratio": 0.15, "flipped": False, "lateral_m": 0.3}}


def test_three_engines_pairwise_agreement_and_the_outlier():
    from gaitlab.reports.validation import outlier_sentence

    rows = {r["metric"]: r for r in compare(THREE)}
    slip = rows["slip_distance_ratio"]
    assert slip["pairs"] == {"mujoco|pybullet": False, "mujoco|drake": True, "pybullet|drake": False}
    assert slip["outlier"] == "pybullet" and slip["flag"] == "warn"
    assert outlier_sentence(slip, list(THREE)) == ("PyBullet slides: 55 % slip where MuJoCo and Drake give 12 % and "
                                                   "15 % (tolerance 0.1).")
    assert rows["distance_m"]["outlier"] == "pybullet"
    assert outlier_sentence(rows["distance_m"], list(THREE)).startswith("PyBullet walks less far: 1 m where")
    assert rows["flipped"]["outlier"] == "pybullet"
    assert outlier_sentence(rows["flipped"], list(THREE)) == "PyBullet flips where MuJoCo and Drake do not."
    # lateral: mujoco ~ pybullet, pybullet ~ drake? no (0.25 > 0.1); mujoco ~ drake? no: drake is the outlier
    assert rows["lateral_m"]["outlier"] == "drake"
    assert rows["cot"]["outlier"] is None and rows["cot"]["flag"] is None  # undefined everywhere


def test_no_outlier_without_a_majority_or_with_two_engines():
    from gaitlab.reports.validation import find_outlier

    chain = {"a": {"distance_m": 1.0}, "b": {"distance_m": 1.12}, "c": {"distance_m": 1.3}}  # a~b, b~c, not a~c
    row = {r["metric"]: r for r in compare(chain)}["distance_m"]
    assert row["pairs"] == {"a|b": True, "a|c": False, "b|c": True}
    assert row["flag"] == "warn" and row["outlier"] is None
    two = {e: THREE[e] for e in ("mujoco", "pybullet")}
    assert all(r["outlier"] is None for r in compare(two))
    assert find_outlier(["a", "b", "c"], {"a|b": False, "a|c": False, "b|c": None}) is None  # c undefined


def test_three_engine_verdict_names_the_outlier_and_counts_them():
    from gaitlab.reports.validation.verdict import agreement_lines

    report = {"backends": list(THREE), "metrics": THREE}
    rows = [r for r in compare(THREE) if not r.get("info")]
    lines = agreement_lines(report, rows)
    assert lines[0].startswith("0 of 4 compared metrics agree between all 3 engines (mujoco, pybullet, drake)")
    assert "PyBullet slides: 55 % slip where MuJoCo and Drake give 12 % and 15 % (tolerance 0.1)." in lines
    assert any(line.startswith("The gait walks the same distance on MuJoCo and Drake but not on PyBullet")
               for line in lines)
    assert lines[-1] == ("Where two engines agree and one does not, the odd one out is PyBullet on 3 metrics "
                         "(forward distance, foot slip / distance, flipped); Drake on 1 metric (lateral drift).")


def test_default_engines_are_the_installed_ones():
    import importlib.util

    from gaitlab.engine.registry import PluginSpec, Registry, get_registry
    from gaitlab.reports.validation import installed_backends

    def registry(drake_requires):
        reg = Registry()
        for name, req in (("drake", drake_requires), ("pybullet", ("numpy",)), ("mujoco", ("numpy",)),
                          ("other", ())):
            reg.specs["backend"][name] = PluginSpec("backend", name, "gaitlab:__name__", req)
        return reg

    assert installed_backends(registry(("gaitlab_not_a_module",))) == ("mujoco", "pybullet", "other")
    assert installed_backends(registry(("numpy",))) == ("mujoco", "pybullet", "drake", "other")
    real = installed_backends(get_registry())
    assert real[:2] == ("mujoco", "pybullet")
    assert ("drake" in real) == (importlib.util.find_spec("pydrake") is not None)


def test_progress_bar_on_a_terminal():
    import io

    from rich.console import Console

    from gaitlab.cli.validate import _Progress

    progress = _Progress(quiet=False)
    progress.console = Console(file=io.StringIO(), force_terminal=True, width=120)
    with progress:
        assert progress.bar is not None  # a rich bar, not plain lines
        for k, what in enumerate(("mujoco: 1 episode(s) of 2 s", "drake: friction x0.5", "drake: standing height")):
            progress(what, k, 3)
            assert progress.bar.tasks[0].completed == k and progress.bar.tasks[0].description == what
        progress("done", 3, 3)
        assert progress.bar.tasks[0].finished
    quiet = _Progress(quiet=True)
    with quiet:
        quiet("mujoco: 1 episode(s) of 2 s", 0, 3)
        assert quiet.bar is None


def test_a_turning_gait_validated_with_one_episode_is_told_to_measure_the_spread():
    from gaitlab.reports.validation.verdict import agreement_lines

    turning = {e: {**m, "heading_error_deg": h} for (e, m), h in zip(THREE.items(), (107.0, 90.0, 155.0))}
    rows = [r for r in compare(turning) if not r.get("info")]
    hint = [line for line in agreement_lines({"backends": list(turning), "metrics": turning, "seeds": 1}, rows)
            if line.startswith("The gait turns")]
    assert hint == ["The gait turns (final heading mujoco 107 deg, pybullet 90 deg, drake 155 deg): its forward "
                    "distance depends on how far it turned, which small differences in contact change from one "
                    "episode to the next, and one episode per engine cannot tell an engine difference from that "
                    "spread; validate with --seeds 5 or more to compare the engines against it."]
    # with several episodes per engine the spread is measured; a straight gait gets no such line
    several = agreement_lines({"backends": list(turning), "metrics": turning, "seeds": 5}, rows)
    ahead = {e: {**m, "heading_error_deg": h} for (e, m), h in zip(THREE.items(), (5.0, -3.0, 30.0))}
    straight = agreement_lines({"backends": list(ahead), "metrics": ahead, "seeds": 1},
                               [r for r in compare(ahead) if not r.get("info")])
    assert not [line for line in several + straight if line.startswith("The gait turns")]
