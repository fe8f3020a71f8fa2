"""The run report: 'gaitlab run' writes report.html / report.md at the end (a self-contained page: every
figure and the clip of the best gait embedded; what 'gaitlab report RUN_DIR' writes), and headless Chromium
(skipped when absent) opens the page with every image and the video loaded."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import re

import numpy as np
import pytest

from gaitlab.reports.run_report import diversity

pytest.importorskip("matplotlib")
pytest.importorskip("PIL")
iio = pytest.importorskip("imageio.v3")


class Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def gaitlab(*args):
    """``gaitlab ARGS`` in this process (the engines and matplotlib load once for the module), with the run
    report on (conftest switches it off for every other test)."""
    import io

    from gaitlab.cli import main

    saved = os.environ.pop("GAITLAB_NO_REPORT", None)
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in args])
    finally:
        if saved is not None:
            os.environ["GAITLAB_NO_REPORT"] = saved
    return Result(rc, out.getvalue(), err.getvalue())


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path_factory.mktemp("report") / "run"
    proc = gaitlab("run", "--generations", 3, "--pop-size", 4, "--duration", 1, "--scenario", "study-light",
                   "--seed", 3, "--init", "random", "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert f"report: {out / 'report.html'}" in proc.stdout
    return out


@pytest.mark.slow
def test_the_page_embeds_every_figure_and_the_clip(run_dir):
    html = (run_dir / "report.html").read_text()
    files = run_dir / "report_files"
    pngs = sorted(p.name for p in files.glob("*.png"))
    assert pngs == ["damage.png", "diversity.png", "gait_diagram.png", "path.png", "scores.png"]
    uris = re.findall(r'<img [^>]*src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert sorted(base64.b64decode(u) for u in uris) == sorted((files / n).read_bytes() for n in pngs)
    (clip,) = re.findall(r'<video [^>]*>\s*<source type="video/mp4" src="data:video/mp4;base64,([A-Za-z0-9+/=]+)"',
                         html)
    assert base64.b64decode(clip) == (files / "best.mp4").read_bytes()
    frames = iio.imread(files / "best.mp4")
    assert frames.shape[:3] == (15, 180, 240)  # 1 s at 15 fps, 240x180
    # nothing the page would fetch, no scripts
    for attr in re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', html):
        assert attr.startswith(("data:", "#")), attr
    assert not re.search(r"<(script|link|iframe|object|embed)\b", html, re.I)
    metrics = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert f"{metrics[-1]['best_so_far']:.4f}" in html
    assert "shorten-leg" in html and '"scenario": "study-light"' in html.replace("&#34;", '"')
    md = (run_dir / "report.md").read_text()
    assert all(f"](report_files/{n})" in md for n in pngs) and "](report_files/best.mp4)" in md


@pytest.mark.slow
def test_chromium_loads_every_image_and_the_video(run_dir):
    from gaitlab.reports.browser import find_chromium, media_status

    if find_chromium() is None:
        pytest.skip("chromium is not installed")
    media = media_status(run_dir / "report.html")
    assert len(media["images"]) == 5
    for img in media["images"]:
        assert img["complete"] and img["width"] > 100 and img["height"] > 100, img
    (video,) = media["videos"]
    assert video["error"] == 0 and video["readyState"] >= 2, video
    assert (video["width"], video["height"]) == (240, 180) and video["duration"] == pytest.approx(1.0, abs=0.1)


def test_report_bad_input_is_one_line(tmp_path):
    proc = gaitlab("report", tmp_path / "nope")
    assert proc.returncode == 2 and "does not exist" in proc.stderr and proc.stderr.count("\n") == 1


def test_no_report_opts_out(tmp_path):
    out = tmp_path / "run"
    proc = gaitlab("run", "--generations", 1, "--pop-size", 4, "--duration", 0.2, "--out", out, "--quiet",
                   "--no-report")
    assert proc.returncode == 0, proc.stderr
    assert not (out / "report.html").exists() and "report:" not in proc.stdout


def test_diversity_is_zero_for_a_converged_population_and_about_0_29_for_a_uniform_one():
    rng = np.random.default_rng(0)
    low, high = np.zeros(50), np.full(50, 4.0)
    same = [{"generation": 0, "params": [1.0] * 50}] * 8
    uniform = [{"generation": 1, "params": rng.uniform(0, 4, 50).tolist()} for _ in range(400)]
    d = diversity(same + uniform, low, high)
    assert d[0] == 0.0 and d[1] == pytest.approx(1 / np.sqrt(12), rel=0.05)
