"""Checks at the plugin boundary: what a backend or a fitness hands back is validated here.

A plugin that returns the wrong shape or a non-finite score is stopped with a :class:`PluginError`
naming it. A simulation that diverged is not an error: :func:`unstable_episodes` flags the episode
(NaN / inf state, base beyond :data:`MAX_DISTANCE` or above :data:`MAX_HEIGHT`, a base faster than
:data:`MAX_BASE_SPEED` or a joint faster than :data:`MAX_JOINT_SPEED`), the fitness scores it as a
failure and the run goes on. The thresholds hold for every engine, so a backend's own detection is
a floor, not the only line of defence. Engine-free.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gaitlab.api.errors import PluginError
from gaitlab.api.faults import bad_value
from gaitlab.api.types import Rollout

#: |x| or |y| of the base beyond this [m]: the robot was thrown away.
MAX_DISTANCE = 100.0
#: Base height above this [m]: the robot was shot into the air.
MAX_HEIGHT = 5.0
#: Base speed between two samples above this [m/s] (a walking hexapod stays below ~3 m/s).
MAX_BASE_SPEED = 20.0
#: Joint speed above this [rad/s] (servos of the default robot stay below ~100 rad/s).
MAX_JOINT_SPEED = 1000.0

#: Score given to an unstable episode whose fitness is not finite (see :func:`check_scores`).
UNSTABLE_NONFINITE_SCORE = -1e9

_FLOAT_FIELDS = ("base_pos", "base_quat", "base_start", "joint_pos", "joint_vel", "joint_torque", "foot_pos",
                 "foot_vel")


def unstable_episodes(rollout: Rollout) -> np.ndarray:
    """(B,) episodes whose state diverged: non-finite values, a base thrown beyond :data:`MAX_DISTANCE`
    or above :data:`MAX_HEIGHT`, moving faster than :data:`MAX_BASE_SPEED`, or a joint faster than
    :data:`MAX_JOINT_SPEED`."""
    b = rollout.batch_size
    bad = np.zeros(b, dtype=bool)
    for name in _FLOAT_FIELDS:
        arr = np.asarray(getattr(rollout, name), dtype=float).reshape(b, -1)
        bad |= ~np.all(np.isfinite(arr), axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        pos = np.concatenate([np.asarray(rollout.base_start, float)[:, None], np.asarray(rollout.base_pos, float)],
                             axis=1)
        bad |= np.any(np.abs(pos[..., :2]) > MAX_DISTANCE, axis=(1, 2)) | np.any(pos[..., 2] > MAX_HEIGHT, axis=1)
        t = np.asarray(rollout.t, dtype=float)
        dt = np.diff(np.concatenate([[0.0], t]))
        if t.size and np.all(dt > 0):
            speed = np.linalg.norm(np.diff(pos, axis=1), axis=2) / dt
            bad |= np.any(speed > MAX_BASE_SPEED, axis=1)
        bad |= np.any(np.abs(np.asarray(rollout.joint_vel, float)) > MAX_JOINT_SPEED, axis=(1, 2))
    return bad


def _wrong(component, kind: str, what: str) -> PluginError:
    """The error for a plugin that returned ``what``: a :class:`~gaitlab.api.faults.PluginFault` naming its
    package when ``component`` is the plugin itself, else a PluginError naming ``kind`` ``component`` (a name)."""
    if isinstance(component, str):
        return PluginError(f"{kind} {component!r} returned {what}")
    return bad_value(component, what)


def check_rollout(rollout, backend, batch: int, steps: int, n_joints: int, n_legs: int) -> Rollout:
    """The Rollout a backend returned, checked against the request and with diverged episodes flagged.

    Args:
        rollout: what ``backend.rollout`` returned.
        backend: the backend (a fault names it and its package), or its name.
        batch, steps, n_joints, n_legs: B, T, J and L of the request.

    Raises:
        PluginError: not a Rollout, or a field of the wrong shape.
    """
    if not isinstance(rollout, Rollout):
        raise _wrong(backend, "backend", f"{type(rollout).__name__} from rollout(), expected a Rollout")
    b, t, j, n = batch, steps, n_joints, n_legs
    expected = {"t": (t,), "base_pos": (b, t, 3), "base_quat": (b, t, 4), "base_start": (b, 3),
                "joint_pos": (b, t, j), "joint_vel": (b, t, j), "joint_torque": (b, t, j),
                "foot_pos": (b, t, n, 3), "foot_vel": (b, t, n, 3), "foot_contact": (b, t, n), "unstable": (b,)}
    for name, shape in expected.items():
        got = np.shape(getattr(rollout, name))
        if got != shape:
            raise _wrong(backend, "backend", f"Rollout.{name} of shape {got}, expected {shape}")
    try:
        flagged = np.asarray(rollout.unstable, dtype=bool)
    except (TypeError, ValueError):
        raise _wrong(backend, "backend", "a Rollout.unstable that is not boolean") from None
    unstable = flagged | unstable_episodes(rollout)
    if np.array_equal(unstable, rollout.unstable):
        return rollout
    return dataclasses.replace(rollout, unstable=unstable)


def check_scores(scores, fitness, rollout: Rollout) -> np.ndarray:
    """(B,) finite float scores from what the fitness ``fitness`` returned for ``rollout``.

    A non-finite score of an unstable episode becomes :data:`UNSTABLE_NONFINITE_SCORE` (the episode is a
    failure either way); a non-finite score of a stable one is the plugin's bug.

    Raises:
        PluginError: not numbers, the wrong shape, or a non-finite score for a stable episode.
    """
    b = rollout.batch_size
    try:
        arr = np.asarray(scores, dtype=float)
    except (TypeError, ValueError):
        raise _wrong(fitness, "fitness", f"{type(scores).__name__}, expected (B,) numbers") from None
    if arr.shape != (b,):
        raise _wrong(fitness, "fitness", f"shape {arr.shape}, expected ({b},)")
    bad = ~np.isfinite(arr)
    if np.any(bad):
        stable_bad = np.flatnonzero(bad & ~np.asarray(rollout.unstable, dtype=bool))
        if stable_bad.size:
            raise _wrong(fitness, "fitness", f"non-finite scores ({arr[stable_bad[0]]}) for "
                                             f"{stable_bad.size} stable episode{'s' if stable_bad.size > 1 else ''} "
                                             f"(first: {int(stable_bad[0])})")
        arr = np.where(bad, UNSTABLE_NONFINITE_SCORE, arr)
    return arr
