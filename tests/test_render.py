"""Rendering on both engines, headless: the frames show the evaluated episode (not blank, the robot moves,
the damage is marked, the score is the evaluation's) and 'gaitlab render' writes files that decode back
with the expected frame count and size. MuJoCo's tests skip only where no headless GL library exists."""

from __future__ import annotations

import os

import numpy as np
import pytest

from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.engine.render import RenderOptions, RenderUnavailable, render_episodes
from gaitlab.robots.marks import LOCKED, TORSO

pytest.importorskip("PIL")
iio = pytest.importorskip("imageio.v3")

DAMAGE = ({"name": "remove-leg", "leg": 1}, {"name": "lock-joint", "leg": 0, "joint": "tibia", "angle": 0.3})
SMALL = dict(width=160, height=120, fps=10.0)


@pytest.fixture(scope="module")
def can_render_mujoco():
    """Skip MuJoCo rendering where the GL library is truly missing (RenderUnavailable names it)."""
    import gaitlab.backends.mujoco  # noqa: F401  (sets MUJOCO_GL=egl unless set)
    from gaitlab.backends.render_mujoco import unavailable_message

    mujoco = pytest.importorskip("mujoco")
    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 24, 32).close()
    except Exception as exc:
        pytest.skip(str(RenderUnavailable(unavailable_message(exc))))


@pytest.fixture(params=["mujoco", "pybullet"])
def engine(request):
    if request.param == "mujoco":
        request.getfixturevalue("can_render_mujoco")
    return request.param


def near(frame: np.ndarray, rgba, tol: float = 0.06) -> np.ndarray:
    """(H, W) pixels of a part's colour under any lighting: chromaticity (r, g, b) / (r + g + b) within
    ``tol`` of the colour's, not too dark."""
    px = frame.astype(float) + 1e-9
    chroma = px / px.sum(axis=2, keepdims=True)
    ref = np.array(rgba[:3]) / sum(rgba[:3])
    return np.all(np.abs(chroma - ref) < tol, axis=2) & (px.sum(axis=2) > 90)


def test_a_clip_shows_the_evaluated_episode(engine):
    ep = build_episode(EpisodeSpec(backend=engine, duration=1.0))
    try:
        params = ep.controller.preset("tripod")
        before = ep.evaluator(params[None]).scores[0]
        # a fixed camera looking along +y: the robot walks across the picture
        (clip,) = render_episodes([ep], params, RenderOptions(**SMALL, follow=False, azimuth=90))
        after = ep.evaluator(params[None]).scores[0]
    finally:
        ep.close()
    frames = clip.frames
    assert frames.shape == (10, 120, 160, 3) and frames.dtype == np.uint8
    assert clip.engine == engine and clip.score == before == after  # the evaluation's score; physics untouched
    assert np.allclose(clip.t, 0.1 * np.arange(1, 11))
    assert clip.distance[-1] == pytest.approx(clip.score, abs=1e-9)
    assert all(f.std() > 10 for f in frames), "blank frame"
    assert np.abs(frames[1:].astype(int) - frames[:-1]).mean(axis=(1, 2, 3)).min() > 0.1, "frames repeat"
    torso = [np.argwhere(near(f, TORSO)) for f in frames]
    assert all(len(p) > 100 for p in torso)
    shift = torso[-1].mean(axis=0) - torso[0].mean(axis=0)  # (row, column) [px]
    assert shift[1] > 8 and abs(shift[0]) < shift[1], f"the robot's pixels moved {shift} px"
    assert near(frames[0], LOCKED).sum() < 3  # nothing marked red on the intact robot


def test_damage_is_marked(engine):
    ep = build_episode(EpisodeSpec(backend=engine, duration=0.2, defects=DAMAGE))
    try:
        (clip,) = render_episodes([ep], ep.controller.preset("tripod"), RenderOptions(**SMALL))
    finally:
        ep.close()
    assert len(clip.frames) == 2
    assert near(clip.frames[0], LOCKED).sum() > 30  # the locked tibia and the removed leg's stump


def test_side_by_side_shares_camera_and_frame_times(can_render_mujoco):
    eps = [build_episode(EpisodeSpec(backend=b, duration=0.3)) for b in ("mujoco", "pybullet")]
    try:
        clips = render_episodes(eps, eps[0].controller.preset("tripod"), RenderOptions(width=64, height=48, fps=10))
    finally:
        for ep in eps:
            ep.close()
    assert [c.engine for c in clips] == ["mujoco", "pybullet"]
    assert np.array_equal(clips[0].t, clips[1].t) and clips[0].frames.shape == clips[1].frames.shape == (3, 48, 64, 3)
    # the same camera: the robot stands at nearly the same place in both pictures
    a, b = (np.argwhere(near(c.frames[0], TORSO)).mean(axis=0) for c in clips)
    assert np.linalg.norm(a - b) < 3


def _main(args, capsys):
    from gaitlab.cli import main

    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("ext, side_by_side", [("gif", False), ("mp4", True)])
def test_render_command_writes_a_video_that_decodes_back(tmp_path, capsys, can_render_mujoco, ext, side_by_side):
    if ext == "mp4":
        pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / f"walk.{ext}"
    args = ["render", "--preset", "tripod", "--scenario", "study-light", "--duration", 1, "--fps", 10,
            "--width", 160, "--height", 120, "--out", out]
    rc, stdout, err = _main(args + (["--side-by-side"] if side_by_side else []), capsys)
    assert rc == 0, err
    frames = iio.imread(out)
    width = 2 * 160 + 4 if side_by_side else 160
    assert frames.shape[:3] == (10, 120, width)
    assert frames[..., :3].std() > 10
    assert "10 frames" in stdout and "score mujoco" in stdout and ("pybullet" in stdout) == side_by_side


@pytest.mark.parametrize("args, message", [
    (("--preset", "tripod", "--out", "walk.avi"), "unknown video extension '.avi'"),
    (("--preset", "tripod", "--width", 161, "--out", "walk.mp4"), "even width and height"),
    (("--preset", "tripod", "--fps", 0, "--out", "walk.gif"), "fps must be in"),
    (("--out", "walk.gif"), "give either a GAIT_FILE or --preset"),
    (("--preset", "tripod", "--side-by-side", "--backends", "mujoco", "--out", "walk.gif"), "two or more"),
])
def test_render_command_bad_input_is_one_line(tmp_path, capsys, args, message):
    rc, _, err = _main(["render", *args], capsys)
    assert rc == 2 and message in err and err.count("\n") == 1, err


def test_webm_decodes_back(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from gaitlab.reports.video import write_video

    frames = np.full((6, 48, 64, 3), 230, dtype=np.uint8)
    for f in range(6):  # a dark square moving right
        frames[f, 16:32, 8 * f:8 * f + 16] = 20
    back = iio.imread(write_video(tmp_path / "clip.webm", frames, 10.0))
    assert back.shape == (6, 48, 64, 3)
    assert np.abs(back.astype(int) - frames).mean() < 8


def test_view_without_a_display_says_so(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, _, err = _main(["view", "--preset", "tripod"], capsys)
    assert rc == 2 and "needs a display" in err and "gaitlab render" in err and err.count("\n") == 1


def test_an_imported_model_renders_on_mujoco_and_pybullet(tmp_path, capsys, can_render_mujoco):
    from pathlib import Path

    gym = pytest.importorskip("gymnasium")
    ant = Path(gym.__file__).parent / "envs" / "mujoco" / "assets" / "ant.xml"
    if not ant.is_file():
        pytest.skip("gymnasium's MuJoCo assets are not installed")
    gait = tmp_path / "ant.json"
    rc, _, err = _main(["run", "--robot", ant, "--controller", "sine", "--init", "random", "--generations", 1,
                        "--pop-size", 4, "--duration", 0.5, "--out", tmp_path / "run", "--quiet", "--no-report"], capsys)
    assert rc == 0, err
    gait.write_text((tmp_path / "run" / "best_gait.json").read_text())
    rc, out, err = _main(["render", gait, "--out", tmp_path / "ant.gif", "--duration", 0.5, "--width", 80, "--height",
                          60, "--fps", 10], capsys)
    assert rc == 0, err
    frames = iio.imread(tmp_path / "ant.gif", index=None)
    assert frames.shape == (5, 60, 80, 3) and frames.std() > 10
    rc, out, err = _main(["render", gait, "--backend", "pybullet", "--out", tmp_path / "ant-pb.gif", "--duration",
                          0.5, "--width", 80, "--height", 60, "--fps", 10], capsys)
    assert rc == 0, err
    pb = iio.imread(tmp_path / "ant-pb.gif", index=None)
    assert pb.shape == (5, 60, 80, 3) and pb.std() > 10
    # the robot is drawn where the camera follows it, at the centre: the centre differs from the floor around it
    centre = pb[:, 20:40, 30:50].astype(float).mean(axis=(1, 2))
    rim = np.concatenate([pb[:, :8], pb[:, -8:]], axis=1).astype(float).mean(axis=(1, 2))
    assert np.all(np.abs(centre - rim).max(axis=-1) > 20)


def test_mujoco_renders_after_dm_control_was_imported():
    """dm_control is imported without its renderer (MUJOCO_GL=disable): MuJoCo's own renderer must still work
    in that process (it chose its OpenGL platform before the switch). Each in a fresh process."""
    import subprocess
    import sys

    render = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/>"
              "</worldbody></mujoco>'); r = mujoco.Renderer(m, 32, 32); r.update_scene(mujoco.MjData(m)); "
              "print(r.render().shape)")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    alone = subprocess.run([sys.executable, "-c", render], capture_output=True, text=True, timeout=120, env=env)
    if alone.returncode != 0:
        pytest.skip("MuJoCo cannot render offscreen here (no EGL)")
    after = subprocess.run([sys.executable, "-c", "from gaitlab.robots.mjcf import import_dm_control; "
                            "import_dm_control(); " + render], capture_output=True, text=True, timeout=120, env=env)
    assert after.returncode == 0 and "(32, 32, 3)" in after.stdout, after.stderr[-500:]
