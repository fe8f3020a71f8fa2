"""Video files of rendered clips (:mod:`gaitlab.engine.render`): overlay, side by side, MP4 / WebM / GIF.

The overlay writes the label (engine), the time and the forward distance on each frame with Pillow;
files are written with imageio (MP4 and WebM through imageio-ffmpeg's bundled ffmpeg, GIF through Pillow).
Install with ``pip install 'gaitlab[video]'``.
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError

#: Extension -> (format name, needs ffmpeg).
FORMATS = {".mp4": ("mp4", True), ".webm": ("webm", True), ".gif": ("gif", False)}
#: Pixels between the panels of a side-by-side clip.
GAP = 4


def video_format(path: str | os.PathLike, width: int | None = None, height: int | None = None) -> str:
    """The format of ``path`` from its extension (``mp4``, ``webm``, ``gif``); ConfigError for an unknown
    extension, a missing encoder or (MP4 / WebM) an odd frame size."""
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise ConfigError(f"unknown video extension {ext or '(none)'!r} of {str(path)!r}: use .mp4, .webm or .gif")
    fmt, ffmpeg = FORMATS[ext]
    try:
        import imageio  # noqa: F401
        from PIL import Image  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"writing videos needs imageio and Pillow ({exc}): pip install 'gaitlab[video]'") from None
    if ffmpeg:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ConfigError(f"writing {ext} needs imageio-ffmpeg: pip install 'gaitlab[video]' (or write a .gif)") \
                from None
        if (width is not None and width % 2) or (height is not None and height % 2):
            raise ConfigError(f"{ext} frames need an even width and height, got {width}x{height}")
    return fmt


@functools.lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)  # Pillow >= 10.1: a scalable font
    except TypeError:
        return ImageFont.load_default()


def annotate(frames: np.ndarray, t: np.ndarray, distance: np.ndarray, label: str = "", note: str = "") -> np.ndarray:
    """Frames (F, H, W, 3) uint8 with ``label`` (top left), the time ``t`` (F,) [s] (top right), the forward
    ``distance`` (F,) [m] (bottom left) and ``note`` (bottom right) drawn on dark boxes; a new array.

    Each text is drawn with Pillow on the small patch it covers, not on the whole frame."""
    from PIL import Image, ImageDraw

    out = frames.copy()
    n, h, w = frames.shape[:3]
    font = _font(max(9, round(h / 18)))
    pad = max(2, h // 80)

    def text(f: int, s: str, right: bool, bottom: bool) -> None:
        left, top, r, b = font.getbbox(s)
        tw, th = r - left + 2 * pad, b - top + 2 * pad
        x0 = w - 2 * pad - tw if right else pad
        y0 = h - 2 * pad - th if bottom else pad
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x0 + tw, w), min(y0 + th, h)
        patch = Image.fromarray(out[f, y0:y1, x0:x1])
        draw = ImageDraw.Draw(patch, "RGBA")
        draw.rectangle((0, 0, tw, th), fill=(0, 0, 0, 150))
        draw.text((pad - left, pad - top), s, font=font, fill=(255, 255, 255, 255))
        out[f, y0:y1, x0:x1] = np.asarray(patch)

    for f in range(n):
        if label:
            text(f, label, False, False)
        text(f, f"t {t[f]:5.2f} s", True, False)
        text(f, f"distance {distance[f]:+.2f} m", False, True)
        if note:
            text(f, note, True, True)
    return out


def side_by_side(panels: list[np.ndarray], gap: int = GAP) -> np.ndarray:
    """(F, H, W, 3) panels with the same F and H -> (F, H, sum W + gap (n - 1), 3), white gaps between."""
    f = min(p.shape[0] for p in panels)
    parts = []
    for i, p in enumerate(panels):
        if i:
            parts.append(np.full((f, p.shape[1], gap, 3), 255, dtype=np.uint8))
        parts.append(p[:f])
    return np.concatenate(parts, axis=2)


def clip_frames(clips, labels: list[str] | None = None, overlay: bool = True) -> np.ndarray:
    """The frames of one clip, or of several side by side, each annotated with its label (default: engine)."""
    labels = labels or [c.engine for c in clips]
    panels = []
    for clip, label in zip(clips, labels):
        note = clip.failure or ""
        panels.append(annotate(clip.frames, clip.t, clip.distance, label, note) if overlay else clip.frames)
    return panels[0] if len(panels) == 1 else side_by_side(panels)


def write_video(path: str | os.PathLike, frames: np.ndarray, fps: float) -> Path:
    """Write (F, H, W, 3) uint8 ``frames`` at ``fps`` to ``path`` (format from the extension)."""
    path = Path(path)
    fmt = video_format(path, frames.shape[2], frames.shape[1])
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        import imageio.v3 as iio

        # GIF delays are in hundredths of a second: ms rounded to 10
        iio.imwrite(path, frames, extension=".gif", duration=round(100 / fps) * 10, loop=0)
        return path
    import imageio.v2 as iio2

    codec = "libx264" if fmt == "mp4" else "libvpx-vp9"
    # x264 superfast at crf 28: two thirds of the CPU time of veryfast at crf 23 for these clips, 10 % smaller
    params = (["-crf", "33", "-b:v", "0", "-deadline", "realtime"] if fmt == "webm"
              else ["-crf", "28", "-preset", "superfast"])
    writer = iio2.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec=codec, pixelformat="yuv420p",
                             macro_block_size=2, ffmpeg_log_level="error", output_params=params)
    try:
        for frame in frames:
            writer.append_data(frame)
    finally:
        writer.close()
    return path


def encode_video(frames: np.ndarray, fps: float, fmt: str = "mp4") -> bytes:
    """The bytes of a ``fmt`` (``mp4``, ``webm``, ``gif``) file of ``frames`` (to embed in a report)."""
    with tempfile.TemporaryDirectory(prefix="gaitlab-video-") as tmp:
        path = write_video(Path(tmp) / f"clip.{fmt}", frames, fps)
        return path.read_bytes()
