"""Gait metrics computed from a Rollout, the same way for every engine.

Everything here reads only the engine-neutral :class:`~gaitlab.api.types.Rollout` fields, so a metric
means the same thing on MuJoCo and on PyBullet. Conventions: world z up, +x forward (the fitness
direction); the robot starts facing +x. A sample k of a Rollout stands for the control interval that
ends at ``t[k]``; time integrals weight each sample by ``dt_k = t[k] - t[k-1]`` (``t[-1] := 0``).

Constants (documented thresholds, see docs/validation.md):

* :data:`SLIP_SPEED_THRESHOLD` 0.05 m/s: a foot touching the floor whose centre moves faster than
  this horizontally counts as slipping. The foot is a sphere fixed to the tibia, so a foot that rolls
  without slipping still moves its centre by omega r (1.2 cm/s per rad/s of shank rotation for r = 12
  mm); the threshold sits above that and above the contact creep of soft-contact solvers.
* :data:`FALL_HEIGHT_FRACTION` 0.5: the body fell when its centre dropped below half its start height.
* :data:`STRAIGHTNESS_WINDOW` 1.0 s: the base path is sampled every second for path length and
  straightness, so the body's side-to-side sway within a stride does not count as curving.
* :data:`G` 9.81 m/s^2.
"""

from __future__ import annotations

import math

import numpy as np

from gaitlab.api.types import Rollout

G = 9.81
SLIP_SPEED_THRESHOLD = 0.05
FALL_HEIGHT_FRACTION = 0.5
STRAIGHTNESS_WINDOW = 1.0
#: below this distance [m] ratios per distance (cost of transport, slip ratio) are undefined (None)
MIN_DISTANCE = 0.01


# ----------------------------------------------------------------------------- array helpers
def forward_distance(rollout: Rollout) -> np.ndarray:
    """(B,) x displacement of the base from its start to the last sample [m]."""
    return rollout.base_pos[:, -1, 0] - rollout.base_start[:, 0]


def score_distance(rollout: Rollout, flipped_score: float = -10.0, unstable_score: float = -10.0) -> np.ndarray:
    """(B,) forward distance, replaced by ``flipped_score`` / ``unstable_score`` for failed episodes."""
    score = forward_distance(rollout).astype(float)
    score = np.where(rollout.flipped, flipped_score, score)
    score = np.where(rollout.unstable | ~np.isfinite(score), unstable_score, score)
    return score


#: The failures an episode may have, as :func:`failure_reasons` names them.
FAILURES = ("flipped", "unstable")


def failure_reasons(rollout: Rollout) -> list[str | None]:
    """Per episode ``"unstable"``, ``"flipped"`` or None (unstable wins: a diverged episode's pose means nothing)."""
    out: list[str | None] = []
    for unstable, flipped in zip(rollout.unstable, rollout.flipped):
        out.append("unstable" if unstable else "flipped" if flipped else None)
    return out


def failure_flags(failures) -> dict[str, np.ndarray]:
    """(B,) failure strings of :func:`failure_reasons` -> ``{"flipped": (B,) bool, "unstable": (B,) bool}``: the
    one place flags are read back from them (an optimizer's ``info``, a run's per-generation counts)."""
    failures = list(failures)
    return {reason: np.array([f == reason for f in failures], dtype=bool) for reason in FAILURES}


def sample_weights(t: np.ndarray) -> np.ndarray:
    """(T,) duration [s] each sample stands for: ``t[k] - t[k-1]``, the first ``t[0]``."""
    t = np.asarray(t, dtype=float)
    return np.diff(t, prepend=0.0)


def euler_angles(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3) roll, pitch, yaw [rad] (intrinsic z-y'-x'').

    roll is about the body's forward axis, pitch about its lateral axis (nose down positive),
    yaw about world z (0 = facing +x, positive turning left).
    """
    q = np.asarray(quat, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def wrap_angle(a):
    """Angle(s) [rad] wrapped into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def foot_tangential_speed(rollout: Rollout) -> np.ndarray:
    """(B, T, L) horizontal speed of each foot centre [m/s] (whether or not it touches the floor)."""
    v = rollout.foot_vel
    return np.hypot(v[..., 0], v[..., 1])


def slip_distance(rollout: Rollout) -> np.ndarray:
    """(B, L) horizontal path [m] each foot centre travelled while touching the floor."""
    w = sample_weights(rollout.t)
    speed = np.where(rollout.foot_contact, foot_tangential_speed(rollout), 0.0)
    return np.einsum("btl,t->bl", speed, w)


def mean_slip_distance(rollout: Rollout) -> np.ndarray:
    """(B,) mean of :func:`slip_distance` over the legs that touched the floor at least once [m] (0 if none)."""
    dist = slip_distance(rollout)
    touched = rollout.foot_contact.any(axis=1)
    n = touched.sum(axis=1)
    return np.where(n > 0, (dist * touched).sum(axis=1) / np.maximum(n, 1), 0.0)


def joint_power(rollout: Rollout) -> np.ndarray:
    """(B, T) mechanical power sum_j |torque_j * joint speed_j| of the servos [W]."""
    return np.abs(rollout.joint_torque * rollout.joint_vel).sum(axis=2)


def mechanical_energy(rollout: Rollout) -> np.ndarray:
    """(B,) E = integral of sum_j |torque_j * joint speed_j| dt [J] (negative work counted as spent).

    Torques and speeds are the control-rate samples, so this is a rectangle rule at the control period.
    """
    return joint_power(rollout) @ sample_weights(rollout.t)


def cost_of_transport(rollout: Rollout, mass: float) -> np.ndarray:
    """(B,) mechanical cost of transport E / (m g d) [-] with d the horizontal base displacement.

    Args:
        mass: the robot's total mass m [kg] (``RobotSpec.total_mass``).

    NaN where d < :data:`MIN_DISTANCE`.
    """
    d = np.hypot(*(rollout.base_pos[:, -1, :2] - rollout.base_start[:, :2]).T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d >= MIN_DISTANCE, mechanical_energy(rollout) / (mass * G * d), np.nan)


def path_points(xy: np.ndarray, start: np.ndarray, t: np.ndarray, window: float = STRAIGHTNESS_WINDOW) -> np.ndarray:
    """(K, 2) base positions every ``window`` seconds: the start, the samples at t = window, 2 window, ..., the end."""
    t = np.asarray(t, dtype=float)
    marks = np.arange(window, t[-1], window) if t.size and t[-1] > window else np.zeros(0)
    idx = np.searchsorted(t, marks - 1e-9)
    idx = idx[idx < t.size - 1]
    return np.vstack([np.asarray(start, dtype=float)[None, :2], xy[idx, :2], xy[-1:, :2]])


def path_length(xy: np.ndarray, start: np.ndarray, t: np.ndarray, window: float = STRAIGHTNESS_WINDOW) -> float:
    """Length [m] of the base path sampled every ``window`` s (see :func:`path_points`)."""
    pts = path_points(xy, start, t, window)
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


# ----------------------------------------------------------------------------- one episode
def _f(x) -> float | None:
    """A finite float, or None (JSON null) for an undefined value."""
    x = float(x)
    return x if math.isfinite(x) else None


def basic_metrics(rollout: Rollout, i: int = 0, mass: float | None = None,
                  slip_threshold: float = SLIP_SPEED_THRESHOLD) -> dict[str, float | bool | list | None]:
    """Gait metrics of episode ``i``: a JSON-ready dict, the same on every engine.

    Args:
        rollout: a Rollout (B episodes); i: the episode.
        mass: total robot mass [kg], needed for the cost of transport (None: ``cot`` is None).
        slip_threshold: tangential foot speed [m/s] above which a touching foot slips.

    Returns (per-leg values are lists of L floats, legs in the robot's order; None = undefined):
        distance_m: forward (x) displacement of the base [m]; lateral_m: y displacement (lateral
        drift) [m]; speed_mps: distance / episode time [m/s]; displacement_m: horizontal
        displacement [m]; drift_deg: direction of that displacement from +x [deg];
        heading_error_deg: final yaw of the body from +x, in [-180, 180) [deg];
        path_length_m: length of the base path sampled every 1 s [m]; straightness:
        displacement / path length (1 = straight line; None when the path is < 1 cm);
        roll_rms_deg, pitch_rms_deg: RMS body roll and pitch about level [deg];
        roll_max_deg, pitch_max_deg: largest |roll|, |pitch| [deg]; roll_max_t_s, pitch_max_t_s: when [s];
        height_mean_m: mean base height [m]; height_std_m [m] and height_var_m2 [m^2]: its
        standard deviation and variance; min_height_m: lowest base height [m];
        min_up_z: lowest z of the body's up axis (1 upright, < 0 upside down);
        duty_factor: per leg, share of samples with the foot on the floor [-];
        duty_factor_mean: their mean over the legs that touched the floor [-];
        slip_speed_mps: per leg, mean horizontal foot-centre speed while touching [m/s] (0 for a
        leg that never touched); slip_share: per leg, share of its contact samples slipping
        (speed > slip_threshold) [-]; slip_distance_m: per leg, horizontal foot path while
        touching [m]; slip_speed_mean_mps, slip_share_mean: the same pooled over every contact
        sample of every leg; slip_distance_ratio: mean slip_distance_m of the legs that touched /
        displacement [-] (0.5: each foot slid half the distance the body travelled);
        energy_j: mechanical work of the servos, integral of sum |torque x joint speed| [J];
        power_mean_w: energy / episode time [W]; cot: energy / (mass g displacement) [-];
        flipped: the body turned upside down; fell: flipped, or the base dropped below half its
        start height; unstable: the simulation diverged.
    """
    ep = rollout.episode(i)
    t = ep.t
    t_end = float(t[-1]) if t.size else 0.0
    dist = float(forward_distance(ep)[0])
    pos = ep.base_pos[0]
    start = ep.base_start[0]
    dxy = pos[-1, :2] - start[:2]
    displacement = float(np.hypot(*dxy))
    rpy = euler_angles(ep.base_quat[0])
    roll, pitch = np.degrees(rpy[:, 0]), np.degrees(rpy[:, 1])
    heading = float(np.degrees(wrap_angle(rpy[-1, 2]))) if t.size else 0.0
    plen = path_length(pos, start, t) if t.size else 0.0
    z = pos[:, 2]

    contact = ep.foot_contact[0]  # (T, L)
    n_contact = contact.sum(axis=0)  # (L,)
    touched = n_contact > 0
    speed = foot_tangential_speed(ep)[0]  # (T, L)
    slipping = contact & (speed > slip_threshold)
    slip_speed = np.where(touched, (speed * contact).sum(axis=0) / np.maximum(n_contact, 1), 0.0)
    slip_share = np.where(touched, slipping.sum(axis=0) / np.maximum(n_contact, 1), 0.0)
    slip_dist = slip_distance(ep)[0]
    n_all = int(n_contact.sum())
    energy = float(mechanical_energy(ep)[0])
    duty = contact.mean(axis=0) if t.size else np.zeros(contact.shape[1])
    return {
        "distance_m": dist,
        "lateral_m": float(dxy[1]),
        "speed_mps": dist / t_end if t_end > 0 else 0.0,
        "height_mean_m": float(np.mean(z)),
        "min_up_z": float(np.min(ep.up_z[0])),
        "duty_factor": [float(x) for x in duty],
        "flipped": bool(ep.flipped[0]),
        "unstable": bool(ep.unstable[0]),
        "displacement_m": displacement,
        "drift_deg": float(np.degrees(np.arctan2(dxy[1], dxy[0]))) if displacement >= MIN_DISTANCE else None,
        "heading_error_deg": heading,
        "path_length_m": plen,
        "straightness": _f(displacement / plen) if plen >= MIN_DISTANCE else None,
        "roll_rms_deg": float(np.sqrt(np.mean(roll ** 2))),
        "roll_max_deg": float(np.max(np.abs(roll))),
        "pitch_rms_deg": float(np.sqrt(np.mean(pitch ** 2))),
        "pitch_max_deg": float(np.max(np.abs(pitch))),
        "roll_max_t_s": float(t[np.argmax(np.abs(roll))]),
        "pitch_max_t_s": float(t[np.argmax(np.abs(pitch))]),
        "height_std_m": float(np.std(z)),
        "height_var_m2": float(np.var(z)),
        "min_height_m": float(np.min(z)),
        "duty_factor_mean": float(np.mean(duty[touched])) if touched.any() else 0.0,
        "slip_speed_mps": [float(x) for x in slip_speed],
        "slip_share": [float(x) for x in slip_share],
        "slip_distance_m": [float(x) for x in slip_dist],
        "slip_speed_mean_mps": float((speed * contact).sum() / n_all) if n_all else 0.0,
        "slip_share_mean": float(slipping.sum() / n_all) if n_all else 0.0,
        "slip_distance_ratio": (float(np.mean(slip_dist[touched]) / displacement)
                                if displacement >= MIN_DISTANCE and touched.any() else None),
        "energy_j": energy,
        "power_mean_w": energy / t_end if t_end > 0 else 0.0,
        "cot": _f(cost_of_transport(ep, mass)[0]) if mass is not None else None,
        "fell": bool(ep.flipped[0] or np.min(z) < FALL_HEIGHT_FRACTION * float(start[2])),
    }


def gait_metrics(rollout: Rollout, mass: float | None = None,
                 slip_threshold: float = SLIP_SPEED_THRESHOLD) -> list[dict]:
    """:func:`basic_metrics` of every episode of ``rollout``."""
    return [basic_metrics(rollout, i, mass=mass, slip_threshold=slip_threshold) for i in range(rollout.batch_size)]
