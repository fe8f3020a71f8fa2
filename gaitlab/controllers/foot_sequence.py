"""Leg-tip sequences (Gupta et al.): a gait as N foot positions per leg, repeated every period.

Each leg i has N key points ``p_ik`` (body frame, metres), given as offsets from the leg's neutral foot
point ``n_i`` (the foot centre at all-zero joint angles: femur horizontal, tibia vertical). Over one
period ``T`` the foot passes through the key points at the phases ``k / N`` (k = 0 .. N-1), on a
**periodic Catmull-Rom spline** (uniform): the path goes through every key point, is continuous with a
continuous velocity (C1), and closes on itself, so the gait repeats without a jerk. Between key points
k and k+1, at fraction u in [0, 1)::

    p(u) = 0.5 (2 p_k + (p_{k+1} - p_{k-1}) u + (2 p_{k-1} - 5 p_k + 4 p_{k+1} - p_{k+2}) u^2
                + (3 p_k - p_{k-1} - 3 p_{k+1} + p_{k+2}) u^3)         (indices modulo N)

Foot points become joint targets by the analytic inverse kinematics of
:mod:`gaitlab.controllers.legik` (coxa from the direction, femur and tibia from the planar two-link
problem), for the geometry of the robot **as built** (a shortened leg's own lengths: the controller
is given the damaged robot, and a foot-space gait means "put the foot there", which on a shortened leg
takes other angles). Targets out of reach are moved onto the leg's workspace (distance from the femur
joint clipped into [|f - t|, f + t] less 1 mm), then the joint limits clip the angles. Removed legs get
zero targets (their joints do not exist). Open loop: MuJoCo batches it like any ``trajectory``.

Parameter layout, P = 3 N L + 1 (73 for the hexapod with the default N = 4)::

    [leg0.p0.dx, leg0.p0.dy, leg0.p0.dz, leg0.p1.dx, ..., leg0.p{N-1}.dz,    leg 0: offsets [m]
     leg1.p0.dx, ...,                                                      leg 1, ...
     period]                                                               [s]

``dx`` forward, ``dy`` to the left, ``dz`` up, in the body frame (the same for every leg, so a
forward-walking stance moves every foot towards -x). Bounds: dx in [-0.07, 0.07], dy in [-0.04, 0.04],
dz in [-0.04, 0.07] m, period in [0.3, 3] s (initial ranges narrower, see ``BOUNDS`` and ``INIT``).

Presets: ``tripod`` (the two alternating leg groups of :func:`gaitlab.controllers.gaits.swing_onsets`:
a trot on the quadruped), ``ripple`` and (with ``points >= 2 L``) ``wave``: every leg follows the same loop (stance straight back
along x on the floor, swing forward lifted) sampled at N phases shifted by the leg's swing onset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace
from gaitlab.controllers import legik
from gaitlab.controllers.gaits import GAITS, swing_onsets

AXES = ("dx", "dy", "dz")
#: Hard bounds and initial ranges (low, high) of the offsets [m] and the period [s].
BOUNDS = {"dx": (-0.07, 0.07), "dy": (-0.04, 0.04), "dz": (-0.04, 0.07), "period": (0.3, 3.0)}
INIT = {"dx": (-0.04, 0.04), "dy": (-0.015, 0.015), "dz": (-0.01, 0.04), "period": (0.5, 1.5)}


@dataclass(frozen=True)
class FootSequenceConfig:
    """Options of the ``foot-sequence`` controller.

    Attributes:
        points: N, key points per leg and period (>= 3: the spline needs a closed loop).
    """

    points: int = 4

    def __post_init__(self):
        if not isinstance(self.points, int) or isinstance(self.points, bool) or not 3 <= self.points <= 32:
            raise ValueError(f"points must be an integer in [3, 32], got {self.points!r}")


def catmull_rom_periodic(keys: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """A closed uniform Catmull-Rom spline through N key points.

    Args:
        keys: (..., N, D) key points, passed at phases k / N.
        phase: (T,) phases in cycles (any real; taken modulo 1).

    Returns:
        (..., T, D) points of the spline at ``phase``.
    """
    n = keys.shape[-2]
    s = np.mod(np.asarray(phase, dtype=float), 1.0) * n
    k = np.minimum(np.floor(s).astype(int), n - 1)
    u = (s - k)[:, None]  # (T, 1)
    p0, p1, p2, p3 = (keys[..., (k + o) % n, :] for o in (-1, 0, 1, 2))
    return 0.5 * (2.0 * p1 + (p2 - p0) * u + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u ** 2
                  + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u ** 3)


class FootSequenceController(Controller):
    """N foot key points per leg on a periodic spline, joint targets by analytic IK (module docstring)."""

    name = "foot-sequence"
    Config = FootSequenceConfig

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        self.geometry = legik.LegGeometry.of(robot)
        #: (L, 3) neutral foot points in the body frame [m]: the feet at all-zero joint angles.
        self.neutral = legik.forward(self.geometry, np.zeros((robot.n_legs, 3)))
        self.n_points = self.config.points
        self.space = self._make_space()

    def _make_space(self) -> ParamSpace:
        names, low, high, ilo, ihi = [], [], [], [], []
        for leg in self.robot.leg_names:
            for k in range(self.n_points):
                for a in AXES:
                    names.append(f"{leg}.p{k}.{a}")
                    low.append(BOUNDS[a][0])
                    high.append(BOUNDS[a][1])
                    ilo.append(INIT[a][0])
                    ihi.append(INIT[a][1])
        names.append("period")
        low.append(BOUNDS["period"][0])
        high.append(BOUNDS["period"][1])
        ilo.append(INIT["period"][0])
        ihi.append(INIT["period"][1])
        return ParamSpace(tuple(names), np.array(low), np.array(high), np.array(ilo), np.array(ihi))

    # ------------------------------------------------------------------------------ layout
    def unpack(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, P) params -> (B, L, N, 3) key-point offsets [m] and (B,) periods [s]."""
        params = np.asarray(params, dtype=float)
        b = params.shape[0]
        return params[:, :-1].reshape(b, self.robot.n_legs, self.n_points, 3), params[:, -1]

    def pack(self, offsets: np.ndarray, period: float) -> np.ndarray:
        """(L, N, 3) offsets [m] and a period [s] -> (P,) params."""
        offsets = np.asarray(offsets, dtype=float)
        expected = (self.robot.n_legs, self.n_points, 3)
        if offsets.shape != expected:
            raise ConfigError(f"controller {self.name!r}: offsets must be {expected}, got {offsets.shape}")
        return np.concatenate([offsets.reshape(-1), [float(period)]])

    # ------------------------------------------------------------------------------ gait
    def foot_targets(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P) params, (T,) times [s] -> (B, T, L, 3) foot targets in the body frame [m]."""
        offsets, period = self.unpack(params)
        keys = self.neutral[None, :, None, :] + offsets  # (B, L, N, 3)
        t = np.asarray(t, dtype=float)
        out = np.empty((params.shape[0], t.size, self.robot.n_legs, 3))
        for i in range(params.shape[0]):  # each episode its own period
            out[i] = np.moveaxis(catmull_rom_periodic(keys[i], t / period[i]), 0, 1)
        return out

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P) params, (T,) times [s] -> (B, T, J) joint angles [rad] (unclipped; removed legs zero)."""
        feet = self.foot_targets(params, t)
        q, _ = legik.inverse(self.geometry, feet)  # (B, T, L, 3)
        q[:, :, ~self.geometry.present] = 0.0
        return q.reshape(params.shape[0], t.size, 3 * self.robot.n_legs)

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        """``tripod`` and ``ripple``; ``wave`` (one leg at a time, a swing of 1/L cycle) from ``points >= 2 L`` on:
        fewer key points leave its swing without a lifted point (measured with 6 points on the hexapod: it
        walks backwards)."""
        return {g: self.gait(g) for g in GAITS if g != "wave" or self.n_points >= 2 * self.robot.n_legs}

    def gait(self, gait: str, stride: float = 0.05, lift: float = 0.04, press: float = 0.005,
             period: float = 0.8) -> np.ndarray:
        """Every leg on the same loop, shifted by its swing onset in ``gait``.

        The loop, over one cycle from the swing onset: swing forward along x from ``-stride/2`` to
        ``+stride/2`` on a half-sine arc ``lift`` high (first ``1 - duty`` of the cycle), then stance straight
        back at ``-press`` (pressed slightly into the floor, so the body rides a little higher). The
        duty factor is 1/2 for ``tripod``, 2/3 for ``ripple`` and 5/6 for ``wave``.

        Args:
            gait: ``tripod``, ``ripple`` or ``wave``; stride: step length [m]; lift: swing height [m];
            press: stance depth below the neutral point [m]; period: cycle time [s].

        Returns:
            (P,) parameters.
        """
        if gait not in GAITS:
            raise ConfigError(f"controller {self.name!r}: no gait {gait!r}; gaits: {', '.join(GAITS)}")
        duty = {"tripod": 0.5, "ripple": 2.0 / 3.0, "wave": 5.0 / 6.0}[gait]
        onsets = swing_onsets(self.robot, gait)  # (L,) cycle fraction at which each leg starts its swing
        phase = np.arange(self.n_points) / self.n_points
        offsets = np.zeros((self.robot.n_legs, self.n_points, 3))
        for i, s0 in enumerate(onsets):
            c = np.mod(phase - s0, 1.0)  # cycle fraction since this leg's swing onset
            swing = c < (1.0 - duty)
            u = np.where(swing, c / (1.0 - duty), (c - (1.0 - duty)) / duty)
            offsets[i, :, 0] = np.where(swing, -0.5 * stride + stride * u, 0.5 * stride - stride * u)
            offsets[i, :, 2] = np.where(swing, lift * np.sin(np.pi * u), -press)
        return self.pack(np.clip(offsets, [BOUNDS[a][0] for a in AXES], [BOUNDS[a][1] for a in AXES]), period)


__all__ = ["FootSequenceConfig", "FootSequenceController", "catmull_rom_periodic"]
