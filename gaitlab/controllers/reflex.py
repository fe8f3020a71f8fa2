"""A reflex controller (Cruse / Walknet style): local swing-stance rules in each leg, coupled to its neighbours.

Closed loop (:class:`gaitlab.api.interfaces.ClosedLoopController`): every control step it reads each leg's
coxa angle and foot contact and decides per leg, vectorised over the batch:

* **stance**: the coxa target moves back (towards negative angles: the foot goes back and the body
  forward) at ``stance_speed`` [rad/s], femur and tibia at their stance angles. When the *measured* coxa
  angle reaches the posterior extreme position ``PEP_i`` the leg lifts off (swing).
* **swing**: the foot is lifted (femur ``femur_stance - femur_lift``, tibia ``tibia_stance - tibia_lift``)
  and the coxa target moves forward at ``swing_speed``. When the measured coxa angle reaches the anterior
  extreme ``aep`` (or the swing has lasted twice its nominal time plus 0.2 s: a blocked leg gives up) the
  leg goes to
* **touch-down**: coxa held, femur and tibia back to their stance angles, until the foot **touches the
  floor** (``foot_contact``), then stance (after ``touchdown_timeout`` [s] without contact: stance anyway).

Coordination between neighbouring legs (legs ranked rear to front on each side, as in
:mod:`gaitlab.controllers.gaits`) shifts each leg's PEP, the switch point of its lift-off::

    PEP_i = pep - inhibit_ipsi   * (ipsilateral neighbours of i in swing or touch-down)   (Cruse rule 1)
                - inhibit_contra * (contralateral neighbour of i in swing or touch-down)
                + excite * (i's rear ipsilateral neighbour in early stance, coxa ahead of mid-stroke)  (rule 2)
                + cpg_gain * cos(phi_i)                                       (optional rhythm, below)

so a leg waits (lifts off later) while a neighbour is off the ground, and lifts off earlier once the leg
behind it has just found its footing: a back-to-front wave. The legs start in stance with coxa targets
spread over the stroke by the swing onsets of ``start_gait`` (config), which breaks the symmetry.

Rhythm (``rhythm = "cpg"``): the ``cpg`` controller's Kuramoto network (biases of ``start_gait``, its own
frequency ``omega`` and coupling genes) runs alongside, open loop, and biases each leg's PEP by
``cpg_gain cos(phi_i)``: a CPG-driven reflex, the combination of the later Walknet work.

Parameter layout (genes shared by all legs: the rules are the same in every leg), P = 11 (14 with the CPG)::

    [aep, pep [rad], stance_speed, swing_speed [rad/s], femur_stance, femur_lift, tibia_stance,
     tibia_lift [rad], inhibit_ipsi, inhibit_contra, excite [rad]  (, omega [rad/s], coupling [1/s],
     cpg_gain [rad])]

Removed legs get zero targets and count as neither swinging nor in early stance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.interfaces import ClosedLoopController
from gaitlab.api.robot import require_three_joint_legs
from gaitlab.api.types import ParamSpace
from gaitlab.controllers.gaits import GAITS, _ranks, swing_onsets

#: gene -> (low, high) hard bounds. Random gaits and the GA's mutations draw from the whole range (the rules
#: keep most gaits on their feet, so there is no need for a narrower start).
GENES = {
    "aep": (0.0, 0.9),
    "pep": (-0.9, 0.0),
    "stance_speed": (0.1, 10.0),
    "swing_speed": (0.5, 10.0),
    "femur_stance": (-0.4, 0.8),
    "femur_lift": (0.0, 1.0),
    "tibia_stance": (-0.4, 0.8),
    "tibia_lift": (-0.6, 0.8),
    "inhibit_ipsi": (0.0, 0.6),
    "inhibit_contra": (0.0, 0.6),
    "excite": (0.0, 0.6),
}
CPG_GENES = {
    "omega": (1.0, 12.0),
    "coupling": (0.0, 10.0),
    "cpg_gain": (0.0, 0.6),
}

STANCE, SWING, TOUCHDOWN = 0, 1, 2


@dataclass(frozen=True)
class ReflexConfig:
    """Options of the ``reflex`` controller.

    Attributes:
        rhythm: ``none`` (pure reflexes) or ``cpg`` (a CPG biases the lift-off points; 3 more genes).
        start_gait: ``tripod``, ``ripple`` or ``wave``: spreads the legs' starting coxa targets over the
            stroke by that gait's swing onsets (and gives the CPG its phase biases).
        touchdown_timeout: longest touch-down without floor contact before the leg goes to stance [s].
    """

    rhythm: Literal["none", "cpg"] = "none"
    start_gait: str = "tripod"
    touchdown_timeout: float = 0.3

    def __post_init__(self):
        if self.rhythm not in ("none", "cpg"):
            raise ValueError(f"rhythm must be 'none' or 'cpg', got {self.rhythm!r}")
        if self.start_gait not in GAITS:
            raise ValueError(f"start_gait must be one of {', '.join(GAITS)}, got {self.start_gait!r}")
        if not 0 < self.touchdown_timeout <= 5:
            raise ValueError(f"touchdown_timeout must be in (0, 5] s, got {self.touchdown_timeout}")


@dataclass
class ReflexState:
    """Per-episode state of B episodes of L legs.

    Attributes:
        p: gene name -> (B, 1) values; mode: (B, L) STANCE / SWING / TOUCHDOWN; coxa: (B, L) coxa targets
        [rad]; timer: (B, L) time in the current mode [s]; dt: control period [s]; phases: (B, T, L) CPG
        phases [rad] or None.
    """

    p: dict
    mode: np.ndarray
    coxa: np.ndarray
    timer: np.ndarray
    dt: float
    phases: np.ndarray | None


def neighbour_matrices(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L, L) 0/1 matrices, row i: i's ipsilateral neighbours (adjacent ranks on its side), its contralateral
    neighbour (same rank, other side) and its rear ipsilateral neighbour (rank one lower)."""
    rank, _, left = _ranks(robot)
    same = left[:, None] == left[None, :]
    gap = rank[None, :] - rank[:, None]
    ipsi = same & (np.abs(gap) == 1)
    contra = ~same & (gap == 0)
    rear = same & (gap == -1)
    present = robot.present[None, :]
    return tuple((m & present).astype(float) for m in (ipsi, contra, rear))


class ReflexController(ClosedLoopController):
    """Per-leg swing/stance reflexes with neighbour coupling, optionally CPG-biased (module docstring)."""

    name = "reflex"
    Config = ReflexConfig

    def __init__(self, robot, config=None):
        super().__init__(robot, config)
        require_three_joint_legs(robot, self.name)
        self.genes = dict(GENES)
        if self.config.rhythm == "cpg":
            self.genes.update(CPG_GENES)
        names = tuple(self.genes)
        low = np.array([self.genes[g][0] for g in names])
        high = np.array([self.genes[g][1] for g in names])
        self.space = ParamSpace(tuple(f"reflex.{g}" for g in names), low, high, low, high)
        self.ipsi, self.contra, self.rear = neighbour_matrices(robot)
        self.onsets = swing_onsets(robot, self.config.start_gait)  # (L,)
        self.present = robot.present
        lim = robot.nominal_joint_limits.reshape(robot.n_legs, 3, 2)
        self.coxa_low, self.coxa_high = lim[:, 0, 0], lim[:, 0, 1]

    def unpack(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """(B, P) params -> gene name -> (B, 1) values (units in the module docstring)."""
        params = np.asarray(params, dtype=float)
        return {g: params[:, i:i + 1] for i, g in enumerate(self.genes)}

    # ------------------------------------------------------------------------------ closed loop
    def reset(self, params: np.ndarray, t: np.ndarray) -> ReflexState:
        params = np.atleast_2d(np.asarray(params, dtype=float))
        if params.shape[1] != self.space.size:
            raise ConfigError(f"controller {self.name!r}: params must be (B, {self.space.size}), got {params.shape}")
        b, n_l = params.shape[0], self.robot.n_legs
        p = self.unpack(params)
        t = np.asarray(t, dtype=float)
        dt = float(t[1] - t[0]) if t.size > 1 else 0.01
        start = p["pep"] + (p["aep"] - p["pep"]) * self.onsets[None, :]  # (B, L): onset 0 -> at the PEP
        phases = None
        if self.config.rhythm == "cpg":
            from gaitlab.controllers.cpg import CPGController
            from gaitlab.controllers.gaits import gait_phases

            cpg = CPGController(self.robot)
            psi = gait_phases(self.robot, self.config.start_gait)
            cpg_params = np.stack([cpg.pack(float(o), float(c), psi) for o, c in zip(p["omega"][:, 0],
                                                                                       p["coupling"][:, 0])])
            phases = cpg.phases(cpg_params, t)  # (B, T, L)
        return ReflexState(p=p, mode=np.full((b, n_l), STANCE), coxa=start.copy(), timer=np.zeros((b, n_l)),
                           dt=dt, phases=phases)

    def lift_off_points(self, state: ReflexState, coxa: np.ndarray, k: int) -> np.ndarray:
        """(B, L) coxa angles [rad] at which legs in stance lift off now (the coupled PEP of the module doc),
        from the modes in ``state`` and the (B, L) measured coxa angles."""
        p = state.p
        off_ground = (state.mode != STANCE).astype(float)
        early = ((state.mode == STANCE) & (coxa > 0.5 * (p["aep"] + p["pep"]))).astype(float)
        pep = (p["pep"] - p["inhibit_ipsi"] * (off_ground @ self.ipsi.T)
               - p["inhibit_contra"] * (off_ground @ self.contra.T) + p["excite"] * (early @ self.rear.T))
        if state.phases is not None:
            pep = pep + p["cpg_gain"] * np.cos(state.phases[:, min(k, state.phases.shape[1] - 1)])
        return pep

    def act(self, obs: dict, k: int, state: ReflexState) -> tuple[np.ndarray, ReflexState]:
        p, dt = state.p, state.dt
        b, n_l = state.mode.shape
        q = np.asarray(obs["joint_pos"], dtype=float).reshape(b, n_l, 3)
        coxa = q[:, :, 0]
        contact = np.asarray(obs["foot_contact"], dtype=bool).reshape(b, n_l)
        pep = self.lift_off_points(state, coxa, k)
        mode, timer = state.mode, state.timer
        nominal_swing = (p["aep"] - p["pep"]) / p["swing_speed"]  # (B, 1) [s]
        lift_off = (mode == STANCE) & (coxa <= pep)
        land = (mode == SWING) & ((coxa >= p["aep"]) | (timer > 2.0 * nominal_swing + 0.2))
        stand = (mode == TOUCHDOWN) & (contact | (timer > self.config.touchdown_timeout))
        new_mode = mode.copy()
        new_mode[lift_off] = SWING
        new_mode[land] = TOUCHDOWN
        new_mode[stand] = STANCE
        changed = new_mode != mode
        timer = np.where(changed, 0.0, timer + dt)
        # coxa targets: back in stance, forward in swing, held at touch-down
        step = np.where(new_mode == STANCE, -p["stance_speed"] * dt, np.where(new_mode == SWING, p["swing_speed"] * dt, 0.0))
        coxa_t = np.where(changed & (new_mode == TOUCHDOWN), coxa, state.coxa) + step
        coxa_t = np.clip(coxa_t, self.coxa_low, self.coxa_high)
        lifted = new_mode == SWING
        femur = np.where(lifted, p["femur_stance"] - p["femur_lift"], p["femur_stance"])
        tibia = np.where(lifted, p["tibia_stance"] - p["tibia_lift"], p["tibia_stance"])
        targets = np.stack([coxa_t, femur, tibia], axis=-1)
        targets[:, ~self.present] = 0.0
        state.mode, state.coxa, state.timer = new_mode, coxa_t, timer
        return targets.reshape(b, 3 * n_l), state

    # ------------------------------------------------------------------------------ presets
    def presets(self) -> dict[str, np.ndarray]:
        """``tripod``: hand-set rules, started from the tripod spread, under which the two tripods keep taking
        turns (stance and swing about equally long, strong inhibition between neighbours; tuned on both
        engines: contact shares of the tripods correlate at about -0.8)."""
        values = {"aep": 0.35, "pep": -0.35, "stance_speed": 2.0, "swing_speed": 3.0, "femur_stance": 0.1,
                  "femur_lift": 0.3, "tibia_stance": 0.1, "tibia_lift": 0.3, "inhibit_ipsi": 0.5,
                  "inhibit_contra": 0.5, "excite": 0.1, "omega": 6.0, "coupling": 3.0, "cpg_gain": 0.1}
        return {"tripod": np.array([values[g] for g in self.genes])}


__all__ = ["ReflexConfig", "ReflexController", "ReflexState", "neighbour_matrices"]
