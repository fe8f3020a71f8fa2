"""Playing an episode into pictures: the engine-free half of rendering.

A clip is made in three steps, so that what is drawn is the episode that was scored:

1. the episode is evaluated like any other (``Episode.evaluator``: the same targets, defects, engine
   call, checks and score as ``gaitlab eval`` and a run);
2. its Rollout is sampled at the video's frame times (:func:`frame_states`: base pose and joint angles)
   and a camera path follows the robot (:func:`follow_camera`);
3. the backend draws those poses (:meth:`gaitlab.api.interfaces.Backend.render`): it sets the kinematic
   state of a copy of the model and renders it, without stepping the physics, so rendering cannot
   change a score.

The overlay (time, distance, labels) and the video file are :mod:`gaitlab.reports.video`'s.
Units: metres, seconds, degrees for the camera angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gaitlab.api.errors import ConfigError, GaitlabError

QUALITIES = ("fast", "high")
#: The floor both engines draw: a grid of GRID_STEP [m] lines, a darker one every GRID_MAJOR [m], on FLOOR_RGBA.
GRID_STEP, GRID_MAJOR = 0.1, 0.5
FLOOR_RGBA = (0.86, 0.87, 0.89, 1.0)
GRID_RGBA = (0.35, 0.38, 0.42, 1.0)
GRID_MAJOR_RGBA = (0.15, 0.17, 0.2, 1.0)


class RenderUnavailable(GaitlabError):
    """The engine cannot render here (no headless GL library, no renderer): shown as one line."""


@dataclass(frozen=True)
class RenderOptions:
    """How a clip looks.

    Attributes:
        width, height: frame size [pixels].
        fps: frames per second of the video (frames are the Rollout's samples nearest to k / fps).
        quality: ``"fast"`` (no shadow map, no multisampling, no reflections: software GL renders about
            10x faster) or ``"high"`` (shadows and 4x multisampling, for figures).
        distance: camera distance from the point it looks at [m].
        azimuth: camera direction about the vertical [deg] (0: looking along +x, 90: along +y).
        elevation: camera pitch [deg] (negative: looking down).
        fovy: vertical field of view [deg].
        follow: the camera follows the robot (its smoothed base path); False: it stays on the start point.
        smooth: window of the moving average that smooths the followed path [s].
    """

    width: int = 320
    height: int = 240
    fps: float = 25.0
    quality: str = "fast"
    distance: float = 1.0
    azimuth: float = 135.0
    elevation: float = -25.0
    fovy: float = 45.0
    follow: bool = True
    smooth: float = 0.5

    def __post_init__(self):
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"frame size must be 16..4096 pixels a side, got {self.width}x{self.height}")
        if not (isinstance(self.fps, (int, float)) and 0 < self.fps <= 200):
            raise ConfigError(f"fps must be in (0, 200], got {self.fps}")
        if self.quality not in QUALITIES:
            raise ConfigError(f"quality must be one of {', '.join(QUALITIES)}, got {self.quality!r}")
        if not (0.05 <= self.distance <= 50):
            raise ConfigError(f"camera distance must be in [0.05, 50] m, got {self.distance}")
        if not (-89 <= self.elevation <= 89) or not (5 <= self.fovy <= 150):
            raise ConfigError("camera elevation must be in [-89, 89] deg and fovy in [5, 150] deg")
        if not self.smooth >= 0:
            raise ConfigError(f"smooth must be >= 0 s, got {self.smooth}")


@dataclass
class FrameStates:
    """The poses to draw, one per frame.

    Attributes:
        t: (F,) times [s] (Rollout sample times).
        base_pos: (F, 3) torso position [m]; base_quat: (F, 4) torso orientation (w, x, y, z).
        joint_pos: (F, J) joint angles [rad] (zeros for the joints of removed legs).
        robot: the (damaged) robot as built; ``intact``: the undamaged robot it is compared with to mark
            the damage (None: only what the damaged robot shows by itself, e.g. locks).
        switch: index of the first frame drawn as ``robot_after`` (a mid-episode fault), or None.
    """

    t: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    joint_pos: np.ndarray
    robot: object
    intact: object = None
    switch: int | None = None
    robot_after: object = None

    def __len__(self) -> int:
        return int(self.t.size)

    def robot_at(self, f: int):
        """The robot drawn in frame ``f``."""
        return self.robot_after if self.switch is not None and f >= self.switch else self.robot


@dataclass
class CameraPath:
    """A camera per frame: it looks at ``lookat`` (F, 3) [m] from ``distance`` [m], ``azimuth`` and
    ``elevation`` [deg] (MuJoCo's free-camera convention), with a vertical field of view ``fovy`` [deg]."""

    lookat: np.ndarray
    distance: float
    azimuth: float
    elevation: float
    fovy: float

    def forward(self) -> np.ndarray:
        """(3,) unit viewing direction."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

    def eye(self) -> np.ndarray:
        """(F, 3) camera positions [m]."""
        return self.lookat - self.distance * self.forward()


@dataclass
class Clip:
    """A rendered episode.

    Attributes:
        frames: (F, H, W, 3) uint8 RGB.
        t: (F,) times [s]; distance: (F,) forward (+x) displacement of the base from its start [m].
        fps: frames per second; engine: the backend's name; score: the episode's score (the
            evaluation's); failure: ``"flipped"``, ``"unstable"`` or None.
        label: a caption (engine, gait, damage).
    """

    frames: np.ndarray
    t: np.ndarray
    distance: np.ndarray
    fps: float
    engine: str
    score: float
    failure: str | None = None
    label: str = ""
    info: dict = field(default_factory=dict)


def frame_indices(n_samples: int, control_dt: float, fps: float) -> np.ndarray:
    """(F,) Rollout sample indices of the frames: frame f shows the sample nearest to (f + 1) / fps, for
    the F = round(n_samples control_dt fps) frames that fit in the episode (sample k is at (k + 1) dt)."""
    n_frames = max(1, int(round(n_samples * control_dt * fps)))
    k = np.rint(np.arange(1, n_frames + 1) / (fps * control_dt)).astype(int) - 1
    return np.clip(k, 0, n_samples - 1)


def frame_states(rollout, i: int, robot, fps: float, control_dt: float, intact=None, fault=None) -> FrameStates:
    """Episode ``i`` of ``rollout`` sampled at ``fps`` (see :func:`frame_indices`); ``fault`` (a
    :class:`gaitlab.api.defects.Fault` or None) switches the drawn robot at its time."""
    k = frame_indices(rollout.t.size, control_dt, fps)
    t = rollout.t[k]
    switch = None
    if fault is not None:
        after = np.flatnonzero(t >= fault.time)
        switch = int(after[0]) if after.size else None
    pos, quat, q = (np.array(a[i, k], dtype=float) for a in (rollout.base_pos, rollout.base_quat, rollout.joint_pos))
    # a diverged episode: past its last valid sample (NaN, or the zeros of an engine that stopped recording)
    # the robot is drawn as it was then
    valid = (np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(q), axis=1)
             & (np.abs(np.linalg.norm(np.nan_to_num(quat), axis=1) - 1) < 1e-3))
    if not valid.all():
        good = np.flatnonzero(valid)
        src = np.maximum.accumulate(np.where(valid, np.arange(valid.size), -1))
        if good.size == 0:
            pos[:] = rollout.base_start[i]
            quat[:] = (1.0, 0.0, 0.0, 0.0)
            q[:] = 0.0
        else:
            src = np.where(src < 0, good[0], src)
            pos, quat, q = pos[src], quat[src], q[src]
    return FrameStates(t=t, base_pos=pos, base_quat=quat, joint_pos=q, robot=robot, intact=intact, switch=switch,
                       robot_after=fault.robot if fault is not None else None)


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """(F, D) -> (F, D) centred moving average over n samples, edges padded with the end values."""
    if n <= 1 or x.shape[0] < 2:
        return x.copy()
    pad = n // 2
    padded = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], n - 1 - pad, 0)])
    kernel = np.ones(n) / n
    return np.stack([np.convolve(padded[:, d], kernel, mode="valid") for d in range(x.shape[1])], axis=1)


def follow_camera(paths: list[np.ndarray], options: RenderOptions, start: np.ndarray | None = None) -> CameraPath:
    """A camera that follows the mean of the (F, 3) base ``paths`` (one per engine in a side-by-side
    clip, so both panels share one camera), smoothed over ``options.smooth`` s, looking at 60 % of the
    start height; with ``options.follow`` False it stays on ``start`` (default: the first point)."""
    mean = np.mean(np.stack([np.asarray(p, dtype=float) for p in paths]), axis=0)
    mean = np.where(np.isfinite(mean), mean, 0.0)
    origin = mean[0] if start is None else np.asarray(start, dtype=float)
    if options.follow:
        n = max(1, int(round(options.smooth * options.fps)))
        look = _moving_average(mean, n)
    else:
        look = np.broadcast_to(origin, mean.shape).copy()
    look[:, 2] = 0.6 * origin[2]
    return CameraPath(lookat=look, distance=options.distance, azimuth=options.azimuth,
                      elevation=options.elevation, fovy=options.fovy)


def check_can_render(backend) -> None:
    """ConfigError unless ``backend``'s class declares the render capability."""
    if not type(backend).capabilities.render:
        raise ConfigError(f"backend {backend.name!r} cannot render: its capabilities do not declare it")


def _draw(episode, states: FrameStates, camera: CameraPath, options: RenderOptions) -> np.ndarray:
    from gaitlab.api.faults import bad_value, plugin_code

    backend = episode.backend
    with plugin_code(backend):
        frames = backend.render(episode.model, states, camera, options)
    expected = (len(states), options.height, options.width, 3)
    if not isinstance(frames, np.ndarray) or frames.shape != expected or frames.dtype != np.uint8:
        got = frames.shape if isinstance(frames, np.ndarray) else type(frames).__name__
        raise bad_value(backend, f"frames {got} from render, expected a uint8 array {expected}")
    return frames


def render_episodes(episodes: list, params: np.ndarray, options: RenderOptions) -> list[Clip]:
    """Evaluate ``params`` (P,) on every built :class:`gaitlab.engine.episode.Episode` and draw each
    episode's Rollout; with several episodes (a side-by-side) they share one camera path and frame times.

    Returns:
        one Clip per episode, in order; ``Clip.score`` is the evaluation's score (rendering only reads the
        Rollout).
    """
    for ep in episodes:
        check_can_render(ep.backend)
    params = np.asarray(params, dtype=float)
    results = [ep.evaluator(params[None]) for ep in episodes]
    states = [frame_states(r.rollout, 0, ep.robot, options.fps, ep.evaluator.control_dt, intact=ep.intact,
                           fault=ep.evaluator.fault) for ep, r in zip(episodes, results)]
    n = min(len(s) for s in states)
    for s in states:  # same frame count when the engines' episodes have the same length
        for name in ("t", "base_pos", "base_quat", "joint_pos"):
            setattr(s, name, getattr(s, name)[:n])
    start = results[0].rollout.base_start[0]
    camera = follow_camera([s.base_pos for s in states], options, start=start)
    clips = []
    for ep, r, s in zip(episodes, results, states):
        frames = _draw(ep, s, camera, options)
        dist = s.base_pos[:, 0] - r.rollout.base_start[0, 0]
        clips.append(Clip(frames=frames, t=s.t.copy(), distance=dist, fps=options.fps, engine=ep.backend.name,
                          score=float(r.scores[0]), failure=r.failures[0],
                          info={"defects": ep.defects.describe() if ep.defects else "intact"}))
    return clips
