"""The study's joint law: theta_i(t) = A sin(B t + C) + D cos(E t + F) + G, per joint.

Parameters are laid out joint-major, 7 genes per joint (one "joint chromosome"):
``[A, B, C, D, E, F, G]`` for joint 0, then joint 1, ... : P = 7 J (126 for the hexapod).

Units: A, D, G in rad; B, E in rad/s; C, F in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitlab.core.interfaces import Controller
from gaitlab.core.types import ParamSpace
from gaitlab.robots.spec import JOINT_KINDS

GENES = ("A", "B", "C", "D", "E", "F", "G")

#: Hard bounds per gene (low, high).
BOUNDS = {"A": (0.0, 1.0), "B": (0.0, 12.0), "C": (0.0, 2 * math.pi), "D": (0.0, 1.0),
          "E": (0.0, 12.0), "F": (0.0, 2 * math.pi), "G": (-1.0, 1.0)}
#: The study's initial ranges; B and E are drawn from a discrete set.
INIT = {"A": (0.0, 0.5), "C": (0.0, 3.14), "D": (0.0, 0.5), "F": (0.0, 3.14)}
INIT_G = {"coxa": (-1.0, 1.0), "femur": (0.0, 1.0), "tibia": (0.0, 1.0)}
FREQUENCY_CHOICES = (0.0, 2.0, 4.0, 6.0)


@dataclass(frozen=True)
class SinCosConfig:
    """Options of the ``sincos`` controller (none yet beyond the study's law)."""


class SinCosController(Controller):
    """theta_i(t) = A_i sin(B_i t + C_i) + D_i cos(E_i t + F_i) + G_i, clipped to joint limits."""

    name = "sincos"
    Config = SinCosConfig
    genes = GENES

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        self.space = self._make_space()

    def _make_space(self) -> ParamSpace:
        names, low, high, ilo, ihi, choices = [], [], [], [], [], {}
        for jname in self.robot.joint_names:
            kind = jname.split(".")[-1]
            for g in self.genes:
                idx = len(names)
                names.append(f"{jname}.{g}")
                lo, hi = BOUNDS[g]
                low.append(lo)
                high.append(hi)
                if g in ("B", "E"):
                    choices[idx] = FREQUENCY_CHOICES
                    ilo.append(min(FREQUENCY_CHOICES))
                    ihi.append(max(FREQUENCY_CHOICES))
                else:
                    a, b = INIT_G[kind] if g == "G" else INIT[g]
                    ilo.append(a)
                    ihi.append(b)
        return ParamSpace(tuple(names), np.array(low), np.array(high), np.array(ilo), np.array(ihi), choices,
                          chromosome=len(self.genes))

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        b = params.shape[0]
        p = params.reshape(b, self.n_joints, 7)[:, None]  # (B, 1, J, 7)
        tt = t[None, :, None]  # (1, T, 1)
        a, bb, c, d, e, f, g = (p[..., k] for k in range(7))
        return a * np.sin(bb * tt + c) + d * np.cos(e * tt + f) + g

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        return {"tripod": self.tripod(), "ripple": self.ripple(), "wave": self.wave()}

    def tripod(self, omega: float = 6.0, coxa_amp: float = 0.35, lift: float = 0.35,
               stance: float = 0.1) -> np.ndarray:
        """The tripod gait (study, Table 2 idea): legs 1, 3, 5 in antiphase with legs 2, 4, 6.

        Each coxa swings as ``coxa_amp sin(omega t + phi)``; while it swings forward the femur lifts
        the foot (``-lift cos(omega t + phi)``) and the tibia follows the femur to keep the shank
        near vertical. phi = 0 for legs with even index (legs 1, 3, 5), pi for the others.

        Args:
            omega: stride frequency [rad/s] (6 rad/s, about 1 stride per second).
            coxa_amp: coxa amplitude [rad]; lift: femur/tibia amplitude [rad];
            stance: femur/tibia offset [rad] (a slightly taller stance).

        Returns:
            (P,) parameters.
        """
        p = np.zeros((self.robot.n_legs, 3, 7))
        for leg in range(self.robot.n_legs):
            phi = 0.0 if leg % 2 == 0 else math.pi
            p[leg, 0] = [coxa_amp, omega, phi, 0.0, 0.0, 0.0, 0.0]
            lift_phase = (phi + math.pi) % (2 * math.pi)
            p[leg, 1] = [0.0, 0.0, 0.0, lift, omega, lift_phase, stance]
            p[leg, 2] = [0.0, 0.0, 0.0, lift, omega, lift_phase, stance]
        return p.reshape(-1)

    def gait(self, phases: np.ndarray, omega: float = 6.0, coxa_amp: float = 0.35, lift: float = 0.35,
             stance: float = 0.1) -> np.ndarray:
        """A phase-pattern gait: the tripod's step law for every leg, shifted by the leg's phase.

        Leg i's coxa swings as ``coxa_amp sin(omega t + phi_i)``; femur and tibia lift the foot while
        it swings forward (``stance - lift cos(omega t + phi_i)``). ``tripod()`` is this law with
        phi = 0 for legs 0, 2, 4 and pi for legs 1, 3, 5.

        Args:
            phases: (L,) leg phases phi_i [rad] (see :func:`gaitlab.controllers.gaits.gait_phases`).
            omega: stride frequency [rad/s]; coxa_amp: coxa amplitude [rad];
            lift: femur / tibia amplitude [rad]; stance: femur / tibia offset [rad].

        Returns:
            (P,) parameters.
        """
        phases = np.asarray(phases, dtype=float)
        if phases.shape != (self.robot.n_legs,):
            raise ValueError(f"phases must have shape ({self.robot.n_legs},), got {phases.shape}")
        two_pi = 2 * math.pi
        p = np.zeros((self.robot.n_legs, 3, 7))
        for leg, phi in enumerate(phases):
            lift_phase = (phi + math.pi) % two_pi
            p[leg, 0] = [coxa_amp, omega, phi % two_pi, 0.0, 0.0, 0.0, 0.0]
            p[leg, 1] = [0.0, 0.0, 0.0, lift, omega, lift_phase, stance]
            p[leg, 2] = [0.0, 0.0, 0.0, lift, omega, lift_phase, stance]
        return p.reshape(-1)

    def ripple(self, omega: float = 6.0, coxa_amp: float = 0.45, lift: float = 0.3,
               stance: float = 0.1) -> np.ndarray:
        """The ripple gait: rear-to-front waves on each side (lag 1/3 cycle per leg), the two sides
        half a cycle apart. Arguments as in :meth:`gait` -> (P,)."""
        from gaitlab.controllers.gaits import gait_phases

        return self.gait(gait_phases(self.robot, "ripple"), omega, coxa_amp, lift, stance)

    def wave(self, omega: float = 6.0, coxa_amp: float = 0.45, lift: float = 0.3,
             stance: float = 0.1) -> np.ndarray:
        """The wave gait: one leg at a time, rear to front on the right side, then on the left
        (lag 2 pi / 6 per leg on the hexapod). Arguments as in :meth:`gait` -> (P,)."""
        from gaitlab.controllers.gaits import gait_phases

        return self.gait(gait_phases(self.robot, "wave"), omega, coxa_amp, lift, stance)


__all__ = ["GENES", "JOINT_KINDS", "SinCosController"]
