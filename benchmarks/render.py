"""Rendering speed (issue 14): how long a clip of one episode takes on each engine, headless.

    python benchmarks/render.py            # a 10 s clip at 320x240, 25 fps, on MuJoCo and PyBullet (fast
                                           # quality) and 2 s of MuJoCo's high quality; a Markdown table
    python benchmarks/render.py --quick    # a 2 s clip at 160x120 on both engines, 1 repeat (CI)

Each repeat is what 'gaitlab render --preset tripod --out walk.mp4' does, timed in parts: building the
episode (robot, model), evaluating it (the score), drawing the frames (``Backend.render``), the overlay
(Pillow) and encoding the MP4 (ffmpeg). The target of issue 14 is under 10 s in all for a 10 s clip at
320x240 on MuJoCo. Wall times are medians over the repeats; CPU time is user + system of this process and
its children (ffmpeg). Quoted in docs/performance.md ("Rendering").
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 10.0


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def measure(backend: str, duration: float, width: int, height: int, fps: float, quality: str, folder: Path) -> dict:
    from gaitlab.engine.episode import EpisodeSpec, build_episode
    from gaitlab.engine.render import RenderOptions, render_episodes
    from gaitlab.reports.video import clip_frames, write_video

    t0, c0 = time.perf_counter(), _cpu()
    ep = build_episode(EpisodeSpec(backend=backend, duration=duration))
    t_build = time.perf_counter()
    try:
        params = ep.controller.preset("tripod")
        ep.evaluator(params[None])  # the evaluation alone (render_episodes evaluates once more, then draws)
        t_eval = time.perf_counter()
        (clip,) = render_episodes([ep], params, RenderOptions(width=width, height=height, fps=fps, quality=quality))
        t_draw = time.perf_counter()
    finally:
        ep.close()
    frames = clip_frames([clip])
    t_overlay = time.perf_counter()
    path = write_video(folder / f"{backend}-{quality}.mp4", frames, fps)
    t_end = time.perf_counter()
    n = len(frames)
    return {"backend": backend, "quality": quality, "frames": n, "build_s": t_build - t0,
            "eval_s": t_eval - t_build, "draw_s": t_draw - t_eval - (t_eval - t_build), "overlay_s": t_overlay - t_draw,
            "encode_s": t_end - t_overlay, "total_s": (t_end - t0) - (t_eval - t_build), "cpu_s": _cpu() - c0,
            "bytes": path.stat().st_size}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 2 s clip at 160x120 on both engines, one repeat")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--duration", type=float, default=10.0, help="clip length [s]")
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.duration, args.size = 1, 2.0, "160x120"
    width, height = (int(v) for v in args.size.split("x"))
    cases = [("mujoco", "fast", args.duration), ("pybullet", "fast", args.duration)]
    drake = importlib.util.find_spec("pydrake") is not None
    if drake:  # Drake's VTK render engine
        cases.append(("drake", "fast", args.duration))
    if not args.quick:
        cases.append(("mujoco", "high", 2.0))  # shadows and 4x multisampling in software: for figures
    import gaitlab.backends.mujoco  # noqa: F401  (imports are not part of a clip's time)
    import gaitlab.backends.pybullet  # noqa: F401
    import gaitlab.reports.video  # noqa: F401

    if drake:
        import gaitlab.backends.drake  # noqa: F401
    from gaitlab.engine.render import RenderUnavailable

    load0 = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="gaitlab-render-bench-") as tmp:
        for backend, quality, duration in cases:
            try:
                runs = [measure(backend, duration, width, height, args.fps, quality, Path(tmp))
                        for _ in range(args.repeats)]
            except RenderUnavailable as exc:  # no headless GL library here: say so, measure the rest
                print(f"{backend} {quality}: skipped: {exc}", file=sys.stderr)
                continue
            med = {k: statistics.median(r[k] for r in runs) if isinstance(runs[0][k], float) else runs[0][k]
                   for k in runs[0]}
            rows.append({**med, "duration": duration})
            print(f"{backend} {quality}: {med['total_s']:.2f} s", file=sys.stderr, flush=True)
    import mujoco
    import pybullet  # noqa: F401

    from gaitlab.backends.pybullet import import_pybullet

    pb = import_pybullet()
    print(f"## Rendering\n\n`python benchmarks/render.py{' --quick' if args.quick else ''}`: clips of the tripod "
          f"at {width}x{height}, {args.fps:g} fps, written as MP4 (median of {args.repeats}); "
          f"MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl')} (Mesa's software renderer, no GPU), PyBullet's "
          f"TinyRenderer{', Drake' + chr(39) + 's VTK render engine' if drake else ''}. {platform.processor() or platform.machine()}, {os.cpu_count()} cores, mujoco "
          f"{mujoco.__version__}, pybullet API {pb.getAPIVersion()}; load average {load0:.2f} at the start and "
          f"{os.getloadavg()[0]:.2f} at the end (the cores are shared).\n")
    print("| engine | quality | clip | frames | build | evaluate | draw | overlay | encode | **total** | "
          "frames/s (draw) | CPU | file |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['backend']} | {r['quality']} | {r['duration']:g} s | {r['frames']} | {r['build_s']:.2f} s | "
              f"{r['eval_s']:.2f} s | "
              f"{r['draw_s']:.2f} s | {r['overlay_s']:.2f} s | {r['encode_s']:.2f} s | **{r['total_s']:.2f} s** | "
              f"{r['frames'] / r['draw_s']:.0f} | {r['cpu_s']:.2f} s | {r['bytes'] / 1e3:.0f} kB |")
    mj = next((r for r in rows if r["backend"] == "mujoco" and r["quality"] == "fast"), None)
    if not args.quick and mj is not None and args.duration == 10 and (width, height) == (320, 240):
        ok = "met" if mj["total_s"] < TARGET_S else "NOT met"
        print(f"\nTarget: a 10 s clip at 320x240 on MuJoCo in under {TARGET_S:g} s: {ok} ({mj['total_s']:.2f} s).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
