"""The simplest joint law: theta_i(t) = A_i sin(B_i t + C_i), per joint (about the robot's ``neutral_pose``
where it has one: an imported robot's standing pose; the parametric robots' is all zero).

Parameters are laid out joint-major, 3 genes per joint (one "joint chromosome"):
``[A, B, C]`` for joint 0, then joint 1, ... : P = 3 J (54 for the hexapod).

Units: A in rad; B in rad/s; C in rad. Bounds and initial ranges are those of the ``sincos``
controller's A, B, C (B drawn from the study's discrete frequencies {0, 2, 4, 6} rad/s).

Without an offset term every joint oscillates about its zero angle (femur horizontal, tibia vertical),
and a femur lift that leads the coxa swing by a quarter cycle is written as a phase shift:
``-lift cos(x) = lift sin(x + 3 pi / 2)``.

Presets ``tripod``, ``ripple`` and ``wave`` exist for every robot: the coxa-femur-tibia law of :meth:`SineController.gait`
on the parametric robots, and :meth:`SineController.generic_gait` (the same leg phases, the first joint of a
leg swinging, the others a quarter cycle ahead) on legs of any other joints, an imported robot's, so that a
run's default start (the GA's ``init = tripod``) works on any legged robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitlab.api.interfaces import Controller
from gaitlab.api.robot import three_joint_legs
from gaitlab.api.types import ParamSpace
from gaitlab.controllers.gaits import gait_phases
from gaitlab.controllers.sincos import BOUNDS, FREQUENCY_CHOICES, INIT

GENES = ("A", "B", "C")

#: Ripple and wave keep more legs on the ground than the tripod: a longer, flatter step (tuned on both
#: engines) keeps their speed up.
_WIDE_STEP = {"coxa_amp": 0.45, "lift": 0.3}


@dataclass(frozen=True)
class SineConfig:
    """Options of the ``sine`` controller (none)."""


class SineController(Controller):
    """theta_i(t) = A_i sin(B_i t + C_i), clipped to the joint limits."""

    name = "sine"
    Config = SineConfig
    genes = GENES

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        self.space = self._make_space()
        # a robot that stands in a pose other than all-zero angles (an imported one) oscillates about it
        neutral = robot.neutral_pose
        self._neutral = None if neutral is None else np.asarray(neutral, dtype=float).reshape(self.n_joints)

    def _make_space(self) -> ParamSpace:
        names, low, high, ilo, ihi, choices = [], [], [], [], [], {}
        for jname in self.robot.joint_names:
            for g in self.genes:
                idx = len(names)
                names.append(f"{jname}.{g}")
                lo, hi = BOUNDS[g]
                low.append(lo)
                high.append(hi)
                if g == "B":
                    choices[idx] = FREQUENCY_CHOICES
                    ilo.append(min(FREQUENCY_CHOICES))
                    ihi.append(max(FREQUENCY_CHOICES))
                else:
                    a, b = INIT[g]
                    ilo.append(a)
                    ihi.append(b)
        return ParamSpace(tuple(names), np.array(low), np.array(high), np.array(ilo), np.array(ihi), choices,
                          chromosome=len(self.genes))

    def _trajectory(self, params: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(B, P) params, (T,) times [s] -> (B, T, J) joint angles [rad] (unclipped)."""
        b = params.shape[0]
        p = params.reshape(b, self.n_joints, 3)[:, None]  # (B, 1, J, 3)
        tt = t[None, :, None]  # (1, T, 1)
        q = p[..., 0] * np.sin(p[..., 1] * tt + p[..., 2])
        return q if self._neutral is None else q + self._neutral

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        if not three_joint_legs(self.robot):  # any other legs (an imported robot): the generic law
            return {g: self.generic_gait(gait_phases(self.robot, g)) for g in ("tripod", "ripple", "wave")}
        return {"tripod": self.tripod(), "ripple": self.ripple(), "wave": self.wave()}

    def generic_gait(self, phases: np.ndarray, omega: float = 6.0, amplitude: float = 0.1) -> np.ndarray:
        """A phase-pattern gait for legs of any number of joints (an imported robot's), about the neutral pose.

        Leg i's first joint (base outwards) swings as ``a sin(omega t + phi_i)``; its other joints move a
        quarter cycle ahead (``a sin(omega t + phi_i + 3 pi / 2)``), as the femur and tibia of :meth:`gait`.
        Each amplitude ``a`` is ``amplitude``, cut to 0.4 of the joint's range (a joint that stands at a
        limit, as a neutral angle moved into the range may, moves to one side of it, clipped the other half
        cycle). Which way a joint's positive
        angle turns is the model file's: the pattern is a start for the search, not a tuned gait.

        Args:
            phases: (L,) leg phases phi_i [rad] (:func:`gaitlab.controllers.gaits.gait_phases`).
            omega: stride frequency [rad/s]; amplitude: the largest joint amplitude [rad].

        Returns:
            (P,) parameters, joint-major ``[A, B, C]``.
        """
        phases = np.asarray(phases, dtype=float)
        if phases.shape != (self.robot.n_legs,):
            raise ValueError(f"phases must have shape ({self.robot.n_legs},), got {phases.shape}")
        two_pi = 2 * math.pi
        limits = np.asarray(self.robot.joint_limits, dtype=float)
        a_lo, a_hi = BOUNDS["A"]
        amp = np.clip(np.minimum(amplitude, 0.4 * (limits[:, 1] - limits[:, 0])), a_lo, a_hi)
        p = np.zeros((self.n_joints, 3))
        for leg, phi in enumerate(phases):
            for k, j in enumerate(self.robot.leg_joints[leg]):
                c = phi if k == 0 else phi + 1.5 * math.pi
                p[j] = [amp[j], omega, c % two_pi]
        return p.reshape(-1)

    def gait(self, phases: np.ndarray, omega: float = 6.0, coxa_amp: float = 0.35,
             lift: float = 0.35) -> np.ndarray:
        """A phase-pattern gait: every leg steps with the same law, shifted by its phase.

        Leg i's coxa swings as ``coxa_amp sin(omega t + phi_i)``; while it swings forward the femur
        lifts the foot (``-lift cos(omega t + phi_i)``, i.e. C = phi_i + 3 pi / 2) and the tibia
        follows the femur, keeping the shank near vertical.

        Args:
            phases: (L,) leg phases phi_i [rad] (see :func:`gaitlab.controllers.gaits.gait_phases`).
            omega: stride frequency [rad/s]; coxa_amp: coxa amplitude [rad];
            lift: femur / tibia amplitude [rad].

        Returns:
            (P,) parameters.
        """
        phases = np.asarray(phases, dtype=float)
        if phases.shape != (self.robot.n_legs,):
            raise ValueError(f"phases must have shape ({self.robot.n_legs},), got {phases.shape}")
        two_pi = 2 * math.pi
        p = np.zeros((self.robot.n_legs, 3, 3))
        for leg, phi in enumerate(phases):
            lift_phase = (phi + 1.5 * math.pi) % two_pi
            p[leg, 0] = [coxa_amp, omega, phi % two_pi]
            p[leg, 1] = [lift, omega, lift_phase]
            p[leg, 2] = [lift, omega, lift_phase]
        return p.reshape(-1)

    def tripod(self, **kwargs) -> np.ndarray:
        """Legs {0, 2, 4} in antiphase with legs {1, 3, 5} (the study's legs 1, 3, 5 vs 2, 4, 6) -> (P,).

        Keyword arguments go to :meth:`gait`.
        """
        return self.gait(gait_phases(self.robot, "tripod"), **kwargs)

    def ripple(self, **kwargs) -> np.ndarray:
        """Rear-to-front waves on each side, lag 1/3 cycle per leg, sides half a cycle apart -> (P,)."""
        return self.gait(gait_phases(self.robot, "ripple"), **{**_WIDE_STEP, **kwargs})

    def wave(self, **kwargs) -> np.ndarray:
        """One leg at a time, rear to front on the right, then on the left (lag 2 pi / 6) -> (P,)."""
        return self.gait(gait_phases(self.robot, "wave"), **{**_WIDE_STEP, **kwargs})


__all__ = ["GENES", "SineController"]
