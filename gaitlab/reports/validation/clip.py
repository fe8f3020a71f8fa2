"""The side-by-side clip of a validation report: the validated gait played on every engine that renders,
one panel per engine, the same camera path and frame times (:func:`gaitlab.engine.render.render_episodes`),
written next to the report as ``side_by_side.mp4`` and shown by its pages through that relative path.

A clip is an addition to the report, never a reason for it to fail: where no engine renders, the GL
library or the video encoder is missing, the report says why there is no clip instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: File name of the clip in the report folder (the pages link it by this relative path).
CLIP_FILE = "side_by_side.mp4"


@dataclass(frozen=True)
class ClipOptions:
    """How the clip is made: ``size`` (W, H) pixels per engine panel, ``fps`` frames per second and
    ``duration`` [s] (None: the validated episode's length; else at most that)."""

    size: tuple[int, int] = (240, 180)
    fps: float = 15.0
    duration: float | None = None


def render_side_by_side(subject, backends, out: str | Path, registry, options: ClipOptions | None = None,
                        backend_config: dict | None = None) -> dict:
    """Render ``subject`` (a :class:`~gaitlab.reports.validation.subject.Subject`; its first gait where it
    holds several) on each of ``backends`` whose class declares the render capability, side by side, into
    ``out / CLIP_FILE``.

    Returns the report's ``clip`` record: ``{"file": CLIP_FILE or None, "engines": [...], "note": str}``,
    ``file`` None (and ``note`` saying why) where no clip could be made.
    """
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.gait_episode import gait_episode
    from gaitlab.engine.render import RenderOptions, RenderUnavailable, render_episodes
    from gaitlab.formats.gait import Gait
    from gaitlab.reports.video import GAP, clip_frames, video_format, write_video

    options = options or ClipOptions()
    engines = [b for b in backends if registry.get("backend", b).capabilities.render]
    skipped = [b for b in backends if b not in engines]
    left_out = f"; {', '.join(skipped)} cannot render" if skipped else ""
    if not engines:
        return {"file": None, "engines": [], "note": f"no clip: none of {', '.join(backends)} renders"}
    w, h = options.size
    duration = float(subject.duration if options.duration is None else min(subject.duration, options.duration))
    gait = Gait(controller=subject.controller, params=np.atleast_2d(np.asarray(subject.params, dtype=float))[0],
                controller_config=dict(subject.controller_config), robot=subject.robot,
                defects=list(subject.defects), duration=duration, control_dt=subject.control_dt)
    out = Path(out)
    episodes, refused = [], []
    try:
        video_format(CLIP_FILE, len(engines) * w + GAP * (len(engines) - 1), h)  # the encoder, before the work
        for b in engines:
            try:
                episodes.append(gait_episode(gait, b, registry, backend_config=backend_config))
            except ConfigError as exc:  # this engine cannot take the robot or the damage: the others still draw
                refused.append(f"{b}: {exc}")
        if not episodes:
            return {"file": None, "engines": [], "note": "no clip: " + "; ".join(refused)}
        engines = [ep.spec.backend for ep in episodes]
        clips = render_episodes(episodes, gait.params, RenderOptions(width=w, height=h, fps=options.fps))
        frames = clip_frames(clips)
        out.mkdir(parents=True, exist_ok=True)
        write_video(out / CLIP_FILE, frames, options.fps)
    except (RenderUnavailable, ConfigError) as exc:
        return {"file": None, "engines": engines, "note": f"no clip: {exc}"}
    except Exception as exc:  # noqa: BLE001 - a clip never fails the report (a GL or encoder fault at draw time)
        return {"file": None, "engines": engines, "note": f"no clip: {type(exc).__name__}: {exc}"}
    finally:
        for ep in episodes:
            ep.close()
    if refused:
        left_out += "; left out: " + "; ".join(refused)
    scores = ", ".join(f"{c.engine} {c.score:.4f}" + (f" ({c.failure})" if c.failure else "") for c in clips)
    return {"file": CLIP_FILE, "engines": engines,
            "note": f"{len(frames)} frames of {w}x{h} per engine at {options.fps:g} fps, {duration:g} s; "
                    f"score {scores}{left_out}"}
