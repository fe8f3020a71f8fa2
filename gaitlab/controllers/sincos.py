"""The study's joint law: theta_i(t) = A sin(B t + C) + D cos(E t + F) + G, per joint.

Parameters are laid out joint-major, 7 genes per joint (one "joint chromosome"):
``[A, B, C, D, E, F, G]`` for joint 0, then joint 1, ... : P = 7 J (126 for the hexapod).

Units: A, D, G in rad; B, E in rad/s; C, F in rad.

Options shrink the search space (the full law is always what runs):

* ``shared_frequency``: one frequency omega [rad/s] for every joint (B = E = omega), as in the
  study's hand-made gaits; the vector starts with omega and each joint keeps ``[A, C, D, F, G]``.
* ``symmetry``: ``mirror`` gives each left leg the parameters of its mirror-image right leg;
  ``mirror-antiphase`` does the same with the phases C, F shifted by pi (half a cycle), which is how
  a tripod's left and right legs relate. Only the right legs' genes are searched.

The search space (bounds and init ranges of every gene, by name) is ``controller.space``;
``expand(params)`` gives the full (B, J, 7) table of any reduced vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import mirror_legs, require_three_joint_legs
from gaitlab.api.types import ParamSpace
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
    """Options of the ``sincos`` controller.

    Attributes:
        shared_frequency: one omega for every joint's B and E.
        symmetry: ``none``, ``mirror`` or ``mirror-antiphase`` (left legs follow their mirror right legs).
    """

    shared_frequency: bool = False
    symmetry: Literal["none", "mirror", "mirror-antiphase"] = "none"


class SinCosController(Controller):
    """theta_i(t) = A_i sin(B_i t + C_i) + D_i cos(E_i t + F_i) + G_i, clipped to joint limits."""

    name = "sincos"
    Config = SinCosConfig
    genes = GENES

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        self._source, self._shift = self._leg_map()
        self.free_legs = sorted(set(self._source.tolist()))
        self.space = self._make_space()

    def _leg_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(L,) the leg whose genes drive each leg, and (L,) the phase shift [rad] applied."""
        n_l = self.robot.n_legs
        source, shift = np.arange(n_l), np.zeros(n_l)
        if self.config.symmetry == "none":
            return source, shift
        from gaitlab.api.errors import ConfigError

        images = mirror_legs(self.robot)
        for i, leg in enumerate(self.robot.legs):
            if leg.side > 0:  # a left leg: the right leg at its mirror image drives it
                j = images[i]
                if j is None or self.robot.legs[j].side >= 0:
                    raise ConfigError(f"controller 'sincos': symmetry {self.config.symmetry!r} needs a mirror "
                                      f"image of leg {leg.name}")
                source[i] = j
                shift[i] = math.pi if self.config.symmetry == "mirror-antiphase" else 0.0
        return source, shift

    @property
    def joint_genes(self) -> tuple[str, ...]:
        """Genes searched per joint."""
        return ("A", "C", "D", "F", "G") if self.config.shared_frequency else self.genes

    def _make_space(self) -> ParamSpace:
        names, low, high, ilo, ihi, choices = [], [], [], [], [], {}
        if self.config.shared_frequency:
            names.append("omega")
            low.append(BOUNDS["B"][0])
            high.append(BOUNDS["B"][1])
            ilo.append(min(FREQUENCY_CHOICES))
            ihi.append(max(FREQUENCY_CHOICES))
            choices[0] = FREQUENCY_CHOICES
        jnames = self.robot.joint_names
        for leg in self.free_legs:
            for k, kind in enumerate(JOINT_KINDS):
                for g in self.joint_genes:
                    idx = len(names)
                    names.append(f"{jnames[3 * leg + k]}.{g}")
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
        chromosome = 1 if self.config.shared_frequency else len(self.genes)
        return ParamSpace(tuple(names), np.array(low), np.array(high), np.array(ilo), np.array(ihi), choices,
                          chromosome=chromosome)

    @property
    def reduced(self) -> bool:
        return self.config.shared_frequency or self.config.symmetry != "none"

    def expand(self, params: np.ndarray) -> np.ndarray:
        """(B, P) search vectors -> (B, J, 7) full ``[A, B, C, D, E, F, G]`` table."""
        params = np.atleast_2d(np.asarray(params, dtype=float))
        b = params.shape[0]
        if not self.reduced:
            return params.reshape(b, self.n_joints, 7)
        off = 1 if self.config.shared_frequency else 0
        per_leg = params[:, off:].reshape(b, len(self.free_legs), 3, len(self.joint_genes))
        if self.config.shared_frequency:
            omega = params[:, :1, None]
            a, c, d, f, g = (per_leg[..., k] for k in range(5))
            full = np.stack([a, np.broadcast_to(omega, a.shape), c, d, np.broadcast_to(omega, a.shape), f, g], -1)
        else:
            full = per_leg
        slot = {leg: k for k, leg in enumerate(self.free_legs)}
        out = full[:, [slot[s] for s in self._source]].copy()  # (B, L, 3, 7)
        shift = self._shift[None, :, None]
        out[..., 2] = np.mod(out[..., 2] + shift, 2 * math.pi)
        out[..., 5] = np.mod(out[..., 5] + shift, 2 * math.pi)
        return out.reshape(b, self.n_joints, 7)

    def reduce(self, full: np.ndarray) -> np.ndarray:
        """(P_full,) full parameters -> (P,) search vector (exact only for gaits with this symmetry)."""
        table = np.asarray(full, dtype=float).reshape(self.robot.n_legs, 3, 7)[self.free_legs]
        if not self.config.shared_frequency:
            return table.reshape(-1)
        omega = float(np.max(table[..., [1, 4]]))
        return np.concatenate([[omega], table[..., [0, 2, 3, 5, 6]].reshape(-1)])

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._law(self.expand(params), t)

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        full = {"tripod": self.tripod(), "ripple": self.ripple(), "wave": self.wave()}
        if not self.reduced:
            return full
        out = {}
        t = 0.01 * np.arange(1000)
        for name, p in full.items():  # keep the gaits this parameterisation expresses exactly
            z = self.reduce(p)
            if np.allclose(self._law(self.expand(z), t), self._law(p.reshape(1, self.n_joints, 7), t), atol=1e-9):
                out[name] = z
        return out

    @staticmethod
    def _law(table: np.ndarray, t: np.ndarray) -> np.ndarray:
        p = table[:, None]
        tt = t[None, :, None]
        return p[..., 0] * np.sin(p[..., 1] * tt + p[..., 2]) + p[..., 3] * np.cos(p[..., 4] * tt + p[..., 5]) + p[..., 6]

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
