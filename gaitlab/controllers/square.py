"""Smoothed square waves, two per leg: the open-loop controller of Cully et al. 2015's IT&E experiments.

Each leg has two periodic signals of period ``period`` (1 s): one drives the coxa, the other the femur and
the tibia together (the same angle on both, which keeps the shank vertical: the tibia's pitch is
``q_femur - q_tibia``, see :mod:`gaitlab.controllers.legik`). A signal has three genes in [0, 1]:

* ``amp``: amplitude a, as a share of the joint's range (``coxa_range``, ``femur_range`` [rad]);
* ``phase``: shift of the wave, as a share of the period;
* ``duty``: the share of the period the wave is high (+a) rather than low (-a).

The wave is sampled at ``SAMPLES`` = 100 points per period, smoothed by a circular Gaussian filter
(``SIGMA`` = 3 samples, truncated at ``HALF_WIDTH`` = 10 samples either side, normalised), then shifted
by ``floor(100 phase)`` samples; at time t the joint takes the sample ``floor(100 t / period) mod 100``,
as in the reference implementation of Cully et al. (resibots' hexapod controller, whose signals are
drawn at 100 samples per second). So the coxa steps between two positions and holds, and the femur lifts
(negative: the foot up) or presses (positive: the foot down, the body up) in blocks: the gaits are
stepping gaits, not the continuous oscillations of ``sincos`` or ``sine``.

Parameter layout, P = 6 L (36 for the hexapod): per leg ``[coxa.amp, coxa.phase, coxa.duty,
femur.amp, femur.phase, femur.duty]``, legs in the robot's order. Every gene is bounded to [0, 1] and
drawn uniformly from it. Units of the output: rad. A removed leg's joints do not exist in the model, so
its genes do nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace
from gaitlab.controllers.gaits import swing_onsets

#: Samples of one period, the Gaussian filter's standard deviation and half width (in samples).
SAMPLES, SIGMA, HALF_WIDTH = 100, 3.0, 10
SIGNALS = ("coxa", "femur")
GENES = ("amp", "phase", "duty")


@dataclass(frozen=True)
class SquareConfig:
    """Options of the ``square`` controller.

    Attributes:
        period: period of every signal [s] (Cully et al.: 1 s).
        coxa_range: coxa angle at amplitude 1 [rad] (Cully et al.: pi / 8).
        femur_range: femur (and tibia) angle at amplitude 1 [rad] (Cully et al.: pi / 4).
    """

    period: float = 1.0
    coxa_range: float = math.pi / 8
    femur_range: float = math.pi / 4

    def __post_init__(self):
        if not 0.1 <= self.period <= 10:
            raise ConfigError(f"period must be in [0.1, 10] s, got {self.period}")
        if not (0 < self.coxa_range <= 1.5 and 0 < self.femur_range <= 1.5):
            raise ConfigError("coxa_range and femur_range must be in (0, 1.5] rad")


def _kernel() -> np.ndarray:
    """(2 HALF_WIDTH + 1,) the normalised Gaussian filter."""
    d = np.arange(-HALF_WIDTH, HALF_WIDTH + 1, dtype=float)
    k = np.exp(-d * d / (2 * SIGMA * SIGMA))
    return k / k.sum()


KERNEL = _kernel()


def square_waves(amp: np.ndarray, phase: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """One period of smoothed, shifted square waves.

    Args:
        amp, phase, duty: (...,) genes in [0, 1] (see the module docstring).

    Returns:
        (..., SAMPLES) the signals in [-1, 1] times ``amp``: sample i is the wave at i / SAMPLES of the
        period.
    """
    amp, phase, duty = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (amp, phase, duty)))
    i = np.arange(SAMPLES)
    up = np.floor(SAMPLES * duty + 1e-9).astype(int)  # the reference's int(100 duty), robust to 0.29 * 100
    raw = np.where(i < up[..., None], 1.0, -1.0)
    smooth = np.zeros_like(raw)
    for k, w in zip(range(-HALF_WIDTH, HALF_WIDTH + 1), KERNEL):  # circular convolution
        smooth += w * np.roll(raw, -k, axis=-1)
    start = np.floor(SAMPLES * phase + 1e-9).astype(int) % SAMPLES
    idx = (i + start[..., None]) % SAMPLES  # the wave shifted left by ``start`` samples
    return amp[..., None] * np.take_along_axis(smooth, idx, axis=-1)


class SquareController(Controller):
    """Two smoothed square waves per leg (coxa; femur and tibia), 6 genes a leg (Cully et al. 2015)."""

    name = "square"
    Config = SquareConfig
    genes = GENES

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        n = robot.n_legs * len(SIGNALS) * len(GENES)
        names = tuple(f"{leg}.{s}.{g}" for leg in robot.leg_names for s in SIGNALS for g in GENES)
        self.space = ParamSpace(names, np.zeros(n), np.ones(n), np.zeros(n), np.ones(n), chromosome=len(GENES))
        self._scale = np.array([self.config.coxa_range, self.config.femur_range])

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P) params, (T,) times [s] -> (B, T, J) joint angles [rad] (unclipped)."""
        b, n_l = params.shape[0], self.robot.n_legs
        g = params.reshape(b, n_l, len(SIGNALS), len(GENES))
        waves = square_waves(g[..., 0], g[..., 1], g[..., 2]) * self._scale[:, None]  # (B, L, 2, S)
        k = np.floor(np.asarray(t, dtype=float) / self.config.period * SAMPLES + 1e-9).astype(int) % SAMPLES
        coxa, femur = waves[:, :, 0][..., k], waves[:, :, 1][..., k]  # (B, L, T)
        q = np.stack([coxa, femur, femur], axis=-1)  # (B, L, T, 3): femur and tibia share a signal
        return q.transpose(0, 2, 1, 3).reshape(b, t.size, 3 * n_l)

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        return {"tripod": self.tripod()}

    def tripod(self, coxa_amp: float = 1.0, femur_amp: float = 0.3) -> np.ndarray:
        """The two leg groups of :func:`gaitlab.controllers.gaits.swing_onsets` half a period apart -> (P,).

        Each leg's coxa is forward (high) for half a period from its swing onset; the femur lifts the foot
        (low) for the half period centred on the coxa's forward step and presses it down for the backward
        one (the stance). With the default amplitudes (the whole coxa range, 30 % of the femur's) it walks
        2.4 m on MuJoCo and 2.6 m on PyBullet in 10 s; its steps land as impacts, so the feet bounce and a
        full tripod carries the body only a few per cent of the time (a ``sincos`` tripod: over a quarter)."""
        onset = swing_onsets(self.robot, "tripod")  # (L,) in [0, 1)
        p = np.zeros((self.robot.n_legs, len(SIGNALS), len(GENES)))
        for leg, s in enumerate(onset):
            # a shift of ``phase`` moves the wave's rise from sample 0 to sample -phase (mod 1)
            p[leg, 0] = [coxa_amp, (-s) % 1.0, 0.5]
            p[leg, 1] = [femur_amp, (0.75 - s) % 1.0, 0.5]
        return p.reshape(-1)


__all__ = ["GENES", "SIGNALS", "SquareConfig", "SquareController", "square_waves"]
