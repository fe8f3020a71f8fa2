"""A central pattern generator: one phase oscillator per leg, coupled all-to-all (Kuramoto style).

Oscillator dynamics, for legs i = 0 .. L-1 with phases phi_i [rad]::

    dphi_i/dt = omega + sum_{j != i} w_ij sin(phi_j - phi_i - psi_ij),   w_ij = k / (L - 1),
    psi_ij = psi_j - psi_i

``psi_i`` is leg i's phase bias; only differences matter, so the biases are read relative to leg 0
(``psi_i - psi_0``). With identical frequencies and all-to-all coupling k > 0 the locked pattern
``phi_i - phi_0 = psi_i - psi_0`` attracts almost every initial condition (the network is a plain
Kuramoto model in the rotated phases ``phi_i - psi_i``), at a rate of about k L / (L - 1) [1/s] near
the locked state. The oscillators are integrated inside :meth:`CPGController.trajectory` with a
fixed-step RK4 scheme (step ``CPGConfig.dt``), vectorised over the batch, and interpolated linearly to
the requested times.

Joint angles of leg i follow its oscillator (open loop)::

    coxa  = o_c + a_c sin(phi_i)                 (swings forward while cos(phi_i) > 0)
    femur = o_f - a_f cos(phi_i + delta_i)        (lifts the foot during the forward swing for delta = 0)
    tibia = o_t - a_t cos(phi_i + delta_i)        (follows the femur, keeping the shank near vertical)

Parameter layout, P = 2 + 8 L (50 for the hexapod), in pairs (``chromosome = 2``: a joint's
amplitude and offset stay together, as do the network's and each leg's phase genes)::

    [omega, k,                                         network: [rad/s], [1/s]
     psi_0, delta_0, a_c0, o_c0, a_f0, o_f0, a_t0, o_t0,   leg 0: [rad] x 8
     psi_1, delta_1, ...                               leg 1, ...]

The initial phases phi_i(0) come from ``CPGConfig.initial_phases`` (L values [rad]); by default the
network starts locked, ``phi_i(0) = psi_i - psi_0``, so a preset walks from the first step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace
from gaitlab.controllers.gaits import gait_phases

NETWORK_GENES = ("omega", "coupling")
LEG_GENES = ("psi", "lift_phase", "coxa.amp", "coxa.offset", "femur.amp", "femur.offset",
             "tibia.amp", "tibia.offset")

TWO_PI = 2.0 * math.pi

#: Hard bounds (low, high) and initial ranges (low, high) per gene.
BOUNDS = {
    "omega": (0.0, 12.0), "coupling": (0.0, 10.0), "psi": (0.0, TWO_PI), "lift_phase": (-math.pi, math.pi),
    "amp": (0.0, 1.0), "offset": (-1.0, 1.0),
}
INIT = {
    "omega": (2.0, 8.0), "coupling": (0.5, 5.0), "psi": (0.0, TWO_PI), "lift_phase": (-1.0, 1.0),
    "amp": (0.0, 0.5), "coxa.offset": (-0.3, 0.3), "femur.offset": (-0.2, 0.5), "tibia.offset": (-0.2, 0.5),
}


@dataclass(frozen=True)
class CPGConfig:
    """Options of the ``cpg`` controller.

    Attributes:
        initial_phases: (L,) oscillator phases phi_i(0) [rad]; None starts the network locked at the
            biases, phi_i(0) = psi_i - psi_0.
        dt: internal integration step [s] of the RK4 scheme.
    """

    initial_phases: tuple[float, ...] | None = None
    dt: float = 0.005

    def __post_init__(self):
        if not 0 < self.dt <= 0.05:
            raise ValueError(f"dt must be in (0, 0.05] s, got {self.dt}")


class CPGController(Controller):
    """Coupled phase oscillators (one per leg) mapped to joint angles; see the module docstring."""

    name = "cpg"
    Config = CPGConfig

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        n_legs = robot.n_legs
        if self.config.initial_phases is not None and len(self.config.initial_phases) != n_legs:
            raise ConfigError(
                f"controller 'cpg': option 'initial_phases' needs {n_legs} values (one per leg), "
                f"got {len(self.config.initial_phases)}")
        self.space = self._make_space()

    @property
    def n_legs(self) -> int:
        return self.robot.n_legs

    def _make_space(self) -> ParamSpace:
        names, low, high, ilo, ihi = [], [], [], [], []

        def add(name: str, gene: str) -> None:
            key = gene.split(".")[-1] if gene not in BOUNDS else gene
            names.append(name)
            low.append(BOUNDS[key][0])
            high.append(BOUNDS[key][1])
            a, b = INIT[gene] if gene in INIT else INIT[key]
            ilo.append(a)
            ihi.append(b)

        for g in NETWORK_GENES:
            add(f"cpg.{g}", g)
        for leg in self.robot.leg_names:
            for g in LEG_GENES:
                add(f"{leg}.{g}", g)
        return ParamSpace(tuple(names), np.array(low), np.array(high), np.array(ilo), np.array(ihi),
                          chromosome=2)

    # ------------------------------------------------------------------------------ layout
    def unpack(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """Split (B, P) params into named arrays.

        Returns:
            ``omega`` (B,) [rad/s], ``coupling`` (B,) [1/s], and (B, L) arrays [rad] ``psi``,
            ``lift_phase``, ``coxa_amp``, ``coxa_offset``, ``femur_amp``, ``femur_offset``, ``tibia_amp``,
            ``tibia_offset``.
        """
        params = np.asarray(params, dtype=float)
        legs = params[:, 2:].reshape(params.shape[0], self.n_legs, len(LEG_GENES))
        out = {"omega": params[:, 0], "coupling": params[:, 1]}
        for k, g in enumerate(LEG_GENES):
            out[g.replace(".", "_")] = legs[:, :, k]
        return out

    def pack(self, omega: float, coupling: float, psi, lift_phase=0.0, coxa_amp=0.35, coxa_offset=0.0,
             femur_amp=0.35, femur_offset=0.1, tibia_amp=0.35, tibia_offset=0.1) -> np.ndarray:
        """One (P,) parameter vector; each leg argument is a scalar or an (L,) array (units as in
        :meth:`unpack`); ``psi`` is wrapped into [0, 2 pi)."""
        n = self.n_legs
        cols = [np.mod(np.broadcast_to(np.asarray(psi, dtype=float), (n,)), TWO_PI)]
        for v in (lift_phase, coxa_amp, coxa_offset, femur_amp, femur_offset, tibia_amp, tibia_offset):
            cols.append(np.broadcast_to(np.asarray(v, dtype=float), (n,)))
        legs = np.stack(cols, axis=1)  # (L, 8)
        return np.concatenate([[float(omega), float(coupling)], legs.reshape(-1)])

    # ------------------------------------------------------------------------------ oscillators
    def phases(self, params: np.ndarray, t: np.ndarray, initial_phases: np.ndarray | None = None) -> np.ndarray:
        """Oscillator phases over time.

        Args:
            params: (B, P) or (P,) parameter vectors.
            t: (T,) times [s], >= 0 (any order).
            initial_phases: phi(0) [rad], (L,) or (B, L); None uses ``config.initial_phases`` (or the
                locked start, phi_i(0) = psi_i - psi_0).

        Returns:
            (B, T, L) unwrapped phases phi_i(t) [rad] ((T, L) for a (P,) input).
        """
        params = np.asarray(params, dtype=float)
        single = params.ndim == 1
        p2 = self._check_params(params[None] if single else params, params.shape)
        out = self._phases(p2, np.asarray(t, dtype=float), initial_phases)
        return out[0] if single else out

    def _check_params(self, p2: np.ndarray, shape) -> np.ndarray:
        if p2.ndim != 2 or p2.shape[1] != self.space.size:
            raise ValueError(f"controller {self.name!r}: params must be (B, {self.space.size}), got {shape}")
        return p2

    def _initial(self, p: dict, b: int, initial_phases) -> np.ndarray:
        """(B, L) phi(0) [rad]."""
        if initial_phases is None:
            initial_phases = self.config.initial_phases
        if initial_phases is None:
            return p["psi"] - p["psi"][:, :1]
        phi0 = np.asarray(initial_phases, dtype=float)
        if phi0.shape not in ((self.n_legs,), (b, self.n_legs)):
            raise ValueError(f"initial_phases must be ({self.n_legs},) or ({b}, {self.n_legs}), got {phi0.shape}")
        return np.broadcast_to(phi0, (b, self.n_legs)).copy()

    def _phases(self, params: np.ndarray, t: np.ndarray, initial_phases=None) -> np.ndarray:
        """(B, P), (T,) -> (B, T, L) phases [rad], integrated by RK4 in the rotated frame theta = phi - psi."""
        if t.ndim != 1:
            raise ValueError(f"t must be (T,), got shape {t.shape}")
        if t.size and (not np.all(np.isfinite(t)) or t.min() < 0):
            raise ValueError("t must be finite and >= 0 s")
        b, n_legs = params.shape[0], self.n_legs
        p = self.unpack(params)
        psi = p["psi"]
        theta = self._initial(p, b, initial_phases) - psi  # (B, L)
        omega = p["omega"][:, None]
        gain = p["coupling"][:, None] / max(n_legs - 1, 1)

        def rate(th: np.ndarray) -> np.ndarray:
            # sum_j sin(th_j - th_i) = S cos(th_i) - C sin(th_i), with C, S the sums of cos, sin
            c, s = np.cos(th), np.sin(th)
            return omega + gain * (s.sum(1, keepdims=True) * c - c.sum(1, keepdims=True) * s)

        out = np.empty((b, t.size, n_legs))
        h = self.config.dt
        n_steps = int(math.ceil(t.max() / h - 1e-9)) if t.size else 0
        if n_steps == 0:
            out[:] = theta[:, None]
            return out + psi[:, None]
        pos = t / h
        k = np.clip(np.floor(pos).astype(int), 0, n_steps - 1)  # step whose interval holds each sample
        frac = pos - k
        order = np.argsort(k, kind="stable")
        bounds = np.searchsorted(k[order], np.arange(n_steps + 1))
        for step in range(n_steps):
            k1 = rate(theta)
            k2 = rate(theta + 0.5 * h * k1)
            k3 = rate(theta + 0.5 * h * k2)
            k4 = rate(theta + h * k3)
            nxt = theta + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            lo, hi = bounds[step], bounds[step + 1]
            if hi > lo:
                js = order[lo:hi]
                out[:, js] = theta[:, None] + (nxt - theta)[:, None] * frac[js][None, :, None]
            theta = nxt
        return out + psi[:, None]

    # ------------------------------------------------------------------------------ joints
    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P) params, (T,) times [s] -> (B, T, J) joint angles [rad] (unclipped)."""
        b = params.shape[0]
        phi = self._phases(params, t)  # (B, T, L)
        p = {key: v[:, None] for key, v in self.unpack(params).items() if v.ndim == 2}  # (B, 1, L)
        lift = np.cos(phi + p["lift_phase"])
        coxa = p["coxa_offset"] + p["coxa_amp"] * np.sin(phi)
        femur = p["femur_offset"] - p["femur_amp"] * lift
        tibia = p["tibia_offset"] - p["tibia_amp"] * lift
        return np.stack([coxa, femur, tibia], axis=-1).reshape(b, t.size, 3 * self.n_legs)

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        return {"tripod": self.tripod(), "ripple": self.ripple(), "wave": self.wave()}

    def gait(self, gait: str, omega: float = 6.0, coupling: float = 3.0, coxa_amp: float = 0.35,
             lift: float = 0.35, stance: float = 0.1) -> np.ndarray:
        """The network locked to a classic gait's phase pattern, stepping like ``sincos``'s tripod.

        Args:
            gait: ``tripod``, ``ripple`` or ``wave`` (biases from
                :func:`gaitlab.controllers.gaits.gait_phases`).
            omega: stride frequency [rad/s]; coupling: k [1/s]; coxa_amp: coxa amplitude [rad];
            lift: femur / tibia amplitude [rad]; stance: femur / tibia offset [rad].

        Returns:
            (P,) parameters.
        """
        return self.pack(omega, coupling, gait_phases(self.robot, gait), lift_phase=0.0, coxa_amp=coxa_amp,
                         coxa_offset=0.0, femur_amp=lift, femur_offset=stance, tibia_amp=lift,
                         tibia_offset=stance)

    def tripod(self, **kwargs) -> np.ndarray:
        """Biases 0 / pi alternating: legs {0, 2, 4} in antiphase with {1, 3, 5} -> (P,)."""
        return self.gait("tripod", **kwargs)

    def ripple(self, **kwargs) -> np.ndarray:
        """Rear-to-front waves on each side, lag 2 pi / 3 per leg, sides pi apart -> (P,)."""
        return self.gait("ripple", **{**_WIDE_STEP, **kwargs})

    def wave(self, **kwargs) -> np.ndarray:
        """One leg at a time, rear to front on the right, then the left, lag 2 pi / 6 -> (P,)."""
        return self.gait("wave", **{**_WIDE_STEP, **kwargs})


#: Ripple and wave keep more legs on the ground than the tripod: a longer, flatter step keeps their speed.
_WIDE_STEP = {"coxa_amp": 0.45, "lift": 0.3}

__all__ = ["CPGConfig", "CPGController", "LEG_GENES", "NETWORK_GENES"]
