"""CLI command ``render`` (registered in gaitlab/cli/app.py): a video of a gait walking. Heavy imports stay inside."""

from __future__ import annotations

import click

from gaitlab.api.errors import ConfigError


def gait_and_params(gait_file, preset, controller, robot=None):
    """(Gait, how to get its params from the built controller, a label) of a gait file or a preset."""
    from gaitlab.engine.gait_episode import gait_source

    src = gait_source(gait_file, preset, controller, robot)
    return src.gait, src.params_of, str(gait_file) if gait_file is not None else f"preset {preset!r}"


def render_clips(gait, params_of, backends: list[str], options, robot=None, scenario=None, defects=(),
                 duration=None, backend_config=None, registry=None):
    """Build the gait's episode on each backend (as ``gaitlab eval`` does) and render it; list of Clips."""
    from gaitlab.engine.gait_episode import gait_episode
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.render import render_episodes

    registry = registry or get_registry()
    episodes = []
    try:
        for b in backends:
            episodes.append(gait_episode(gait, b, registry, robot=robot, scenario=scenario, defects=defects,
                                         duration=duration, backend_config=backend_config))
        params = params_of(episodes[0].controller)
        return render_episodes(episodes, params, options)
    finally:
        for ep in episodes:
            ep.close()


@click.command()
@click.argument("gait_file", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", default=None, help="Render a controller preset instead of a gait file (e.g. tripod).")
@click.option("--controller", default=None,
              help="Controller of --preset (default: sincos on the parametric robots, sine on any other).")
@click.option("--backend", default="mujoco", show_default=True, help="Physics backend that plays and draws it.")
@click.option("--side-by-side", "side_by_side", is_flag=True,
              help="Several engines (--backends) in one video: same gait, same camera, synchronised, labelled.")
@click.option("--backends", default="mujoco,pybullet", show_default=True, help="Engines of --side-by-side.")
@click.option("--robot", default=None, help="Robot (default: the gait's, or hexapod).")
@click.option("--scenario", default=None, help="Damage scenario instead of the defects the gait was found for.")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...",
              help="A defect added to the gait's (or the scenario's) damage, repeatable.")
@click.option("--duration", type=float, default=None, help="Episode (and video) length [s] (default: the gait's).")
@click.option("--timestep", type=float, default=None, help="Physics timestep [s].")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="Video file: .mp4, .webm or .gif.")
@click.option("--fps", type=float, default=25.0, show_default=True, help="Frames per second.")
@click.option("--width", type=int, default=320, show_default=True, help="Frame width [pixels] (per engine).")
@click.option("--height", type=int, default=240, show_default=True, help="Frame height [pixels].")
@click.option("--quality", type=click.Choice(["fast", "high"]), default="fast", show_default=True,
              help="fast: no shadows, no multisampling (software GL); high: shadows and 4x multisampling.")
@click.option("--camera-distance", type=float, default=1.0, show_default=True, help="Camera distance [m].")
@click.option("--azimuth", type=float, default=135.0, show_default=True, help="Camera azimuth [deg] (0: along +x).")
@click.option("--elevation", type=float, default=-25.0, show_default=True, help="Camera elevation [deg].")
@click.option("--fixed-camera", is_flag=True, help="Keep the camera on the start point (default: follow the robot).")
@click.option("--no-overlay", is_flag=True, help="No time / distance / label text on the frames.")
def render(gait_file, preset, controller, backend, side_by_side, backends, robot, scenario, defects, duration,
           timestep, out, fps, width, height, quality, camera_distance, azimuth, elevation, fixed_camera,
           no_overlay):
    """Play a saved gait (GAIT_FILE) or a preset on a backend and write a video of it.

    The episode is evaluated exactly as 'gaitlab eval' does (the printed score is that evaluation's); the
    frames are its states, drawn headless (MuJoCo: EGL or OSMesa, MUJOCO_GL; PyBullet: TinyRenderer;
    Drake: its VTK render engine).
    """
    from gaitlab.engine.render import RenderOptions
    from gaitlab.reports.video import GAP, clip_frames, video_format, write_video

    engines = [b.strip() for b in backends.split(",") if b.strip()] if side_by_side else [backend]
    if side_by_side and len(engines) < 2:
        raise ConfigError(f"--side-by-side needs two or more --backends, got {backends!r}")
    options = RenderOptions(width=width, height=height, fps=fps, quality=quality, distance=camera_distance,
                            azimuth=azimuth, elevation=elevation, follow=not fixed_camera)
    total_width = len(engines) * width + GAP * (len(engines) - 1)
    video_format(out, total_width, height)  # a bad extension or a missing encoder fails before the work
    gait, params_of, source = gait_and_params(gait_file, preset, controller, robot)
    be_cfg = {"timestep": timestep} if timestep is not None else {}
    clips = render_clips(gait, params_of, engines, options, robot=robot, scenario=scenario, defects=defects,
                         duration=duration, backend_config=be_cfg)
    frames = clip_frames(clips, overlay=not no_overlay)
    write_video(out, frames, fps)
    scores = ", ".join(f"{c.engine} {c.score:.4f}" + (f" ({c.failure})" if c.failure else "") for c in clips)
    click.echo(f"{out}: {frames.shape[0]} frames {frames.shape[2]}x{frames.shape[1]} at {fps:g} fps; {source} "
               f"on {clips[0].info['defects']}; score {scores}")


def _size(ctx, param, value):
    """click callback: ``"WxH"`` -> (W, H) pixels."""
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT, got {value!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise click.BadParameter(f"width and height must be even and >= 16, got {value!r}")
    return w, h


@click.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Folder of report.html, report.md and report_files/ (default: the run folder).")
@click.option("--no-clip", is_flag=True, help="No video of the best gait.")
@click.option("--clip-size", default="240x180", show_default=True, callback=_size, help="Clip frame size WxH.")
@click.option("--clip-fps", type=float, default=15.0, show_default=True, help="Clip frames per second.")
@click.option("--clip-duration", type=float, default=None, help="Clip length [s] (default: the gait's episode).")
def report(run_dir, out, no_clip, clip_size, clip_fps, clip_duration):
    """Write the report of a run folder: report.html (self-contained: the score per generation, population
    diversity, the best gait's path, gait diagram and clip, the damage, the config) and report.md."""
    from gaitlab.reports.run_report import ReportOptions, write_run_report

    options = ReportOptions(clip=not no_clip, clip_size=clip_size, clip_fps=clip_fps, clip_duration=clip_duration)
    files = write_run_report(run_dir, out, options)
    click.echo(f"report: {files['report.html']} (and {files['report.md'].name})")


@click.command()
@click.argument("gait_file", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", default=None, help="View a controller preset instead of a gait file (e.g. tripod).")
@click.option("--controller", default=None,
              help="Controller of --preset (default: sincos on the parametric robots, sine on any other).")
@click.option("--robot", default=None, help="Robot (default: the gait's, or hexapod).")
@click.option("--scenario", default=None, help="Damage scenario instead of the defects the gait was found for.")
@click.option("--defect", "defects", multiple=True, metavar="NAME:K=V,...", help="A defect added, repeatable.")
@click.option("--duration", type=float, default=None, help="Episode length [s] (default: the gait's).")
@click.option("--speed", type=float, default=1.0, show_default=True, help="Playback speed (1: real time).")
@click.option("--once", is_flag=True, help="Play the episode once (default: loop until the window is closed).")
def view(gait_file, preset, controller, robot, scenario, defects, duration, speed, once):
    """Watch a gait in MuJoCo's interactive viewer (needs a display): the evaluated episode, replayed."""
    import os

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("gaitlab view needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); without one, "
                          "write a video: gaitlab render ... --out walk.mp4")
    if not speed > 0:
        raise ConfigError(f"--speed must be > 0, got {speed}")
    os.environ.setdefault("MUJOCO_GL", "glfw")  # the viewer's window, before mujoco is imported
    from gaitlab.engine.gait_episode import gait_episode
    from gaitlab.engine.registry import get_registry
    from gaitlab.engine.render import frame_states

    gait, params_of, source = gait_and_params(gait_file, preset, controller, robot)
    ep = gait_episode(gait, "mujoco", get_registry(), robot=robot, scenario=scenario, defects=defects, duration=duration)
    try:
        params = params_of(ep.controller)
        result = ep.evaluator(params[None])
        states = frame_states(result.rollout, 0, ep.robot, 1.0 / ep.evaluator.control_dt, ep.evaluator.control_dt,
                              intact=ep.intact, fault=ep.evaluator.fault)
        click.echo(f"{source} on {ep.defects.describe()}: score {result.scores[0]:.4f}; close the window to stop")
        import mujoco

        from gaitlab.backends.render_mujoco import view as mujoco_view

        mujoco_view(mujoco, ep.model, states, speed=speed, loop=not once)
    finally:
        ep.close()
