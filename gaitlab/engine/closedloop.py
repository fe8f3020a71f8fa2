"""Closed-loop episodes: a :class:`~gaitlab.api.interfaces.ClosedLoopController` played on the backends' step
interface (:meth:`Backend.session <gaitlab.api.interfaces.Backend.session>`), recorded as the same
:class:`~gaitlab.api.types.Rollout` as ``Backend.rollout`` gives, so fitness, measures and failure flags
apply unchanged. Engine-free.

Per control step k (T steps of ``control_dt``): the controller turns the observation at k dt_c into joint
targets (B, J), clipped to the joint limits; the run-time defects edit them (below); each session holds
them for ``substeps`` physics steps; Rollout sample k is the observation after the step ((k + 1) dt_c).

Batching: a backend whose capabilities declare ``batch`` (MuJoCo: sessions are independent MjData) steps
all B episodes side by side, the controller acting on the (B, ...) observations at once; otherwise
(PyBullet: one loaded robot per client) episodes run one after another, each a batch of one. Episodes are
independent either way, so a batch split into chunks (the ``processes`` executor) gives the same scores.

Defects:

* built into the robot (removed or shortened legs, locks, free joints, weak motors, friction, payload):
  the session's model is built from the damaged robot, as for ``rollout``;
* run-time target edits (latency, noise, locked servos' held targets): applied at every step to the
  targets issued so far, keeping the last row, which is exact for defects that declare
  :attr:`~gaitlab.api.defects.Defect.causal` (row k of their output depends on rows <= k only; the
  built-in ones do); a run-time defect that does not is refused (ConfigError);
* ``fault-at``: the session switches robot at the fault's control step (:meth:`StepSession.apply_fault`);
* pushes: refused (ConfigError): the step interface has no external forces.

Early stop: an episode whose body is upside down at a sample is no longer stepped; its later samples
repeat that one (as ``rollout(early_stop=True)`` does; the score is decided by the flip). A diverged
episode (state not finite, thrown beyond the checks' limits, or a MuJoCo warning, as ``mujoco.rollout``
stops at) is flagged unstable and not stepped further either.
"""

from __future__ import annotations

import numpy as np

from gaitlab.api.errors import ConfigError, PluginError, short_repr
from gaitlab.api.faults import bad_value, plugin_code
from gaitlab.api.types import Rollout
from gaitlab.engine.checks import MAX_DISTANCE, MAX_HEIGHT

#: Observation keys recorded into the Rollout, with their per-episode shapes (J joints, L legs).
RECORDED = ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel", "foot_contact")


def check_closed_loop(backend, defects, pushes) -> None:
    """ConfigError unless ``backend`` has a step interface and every defect can apply in a closed loop."""
    caps = type(backend).capabilities
    if not caps.step_session:
        raise ConfigError(f"backend {backend.name!r} has no step interface (capabilities.step_session): it cannot "
                          "play a closed-loop controller")
    if pushes:
        raise ConfigError("defect 'push' cannot apply to a closed-loop controller: the step interface has no "
                          "external forces")
    if defects:
        for d in defects.defects:
            if not _target_defect_ok(d):
                raise ConfigError(f"defect {d.name!r} edits joint targets without declaring itself causal (row k "
                                  "from rows <= k only), so it cannot apply to a closed-loop controller")


def _target_defect_ok(defect) -> bool:
    from gaitlab.api.defects import Defect

    return type(defect).modify_targets is Defect.modify_targets or defect.causal


def _needs_target_edits(defects) -> bool:
    from gaitlab.api.defects import Defect

    return bool(defects) and any(type(d).modify_targets is not Defect.modify_targets for d in defects.defects)


def _stack(observations: list) -> dict:
    """B observation dicts -> one dict of (B, ...) arrays."""
    return {key: np.stack([np.asarray(o[key]) for o in observations]) for key in observations[0]}


def _upside_down(quat: np.ndarray) -> np.ndarray:
    """(B, 4) base quaternions (w, x, y, z) -> (B,) body z axis pointing down (Rollout.up_z < 0)."""
    return 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2) < 0.0


def _blown_up(obs: dict) -> np.ndarray:
    """(B,) episodes whose state is no longer worth stepping: not finite, thrown away or shot up."""
    pos = obs["base_pos"]
    finite = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(obs["joint_pos"]), axis=1)
    with np.errstate(invalid="ignore"):
        far = np.any(np.abs(pos[:, :2]) > MAX_DISTANCE, axis=1) | (pos[:, 2] > MAX_HEIGHT)
    return ~finite | far


def closed_loop_rollout(backend, model, controller, params: np.ndarray, t: np.ndarray, control_dt: float,
                        defects=None, fault=None, early_stop: bool = False, played: list | None = None) -> Rollout:
    """Play B closed-loop episodes.

    Args:
        backend, model: a backend with a step interface and ``backend.build(robot)``.
        controller: a :class:`~gaitlab.api.interfaces.ClosedLoopController` of ``model``'s robot.
        params: (B, P) parameter vectors; t: (T,) control step start times k dt_c [s].
        control_dt: control period [s]; defects: the DefectSet (run-time target edits); fault: optional
            :class:`gaitlab.api.defects.Fault`; early_stop: stop stepping flipped episodes.
        played: optional list that receives the (B, T, J) joint targets sent to the engine [rad] (after the
            run-time defects; a stopped episode's later rows repeat its last).

    Returns:
        The Rollout of the B episodes (T samples, sample k at (k + 1) dt_c).
    """
    params = np.atleast_2d(np.asarray(params, dtype=float))
    b = params.shape[0]
    if type(backend).capabilities.batch:
        groups = [slice(0, b)]
    else:
        groups = [slice(i, i + 1) for i in range(b)]
    sent = [] if played is not None else None
    parts = [_play_group(backend, model, controller, params[g], t, control_dt, defects, fault, early_stop, sent)
             for g in groups]
    if played is not None:
        played.append(np.concatenate(sent, axis=0))
    if len(parts) == 1:
        return parts[0]
    from gaitlab.api.types import concat_rollouts

    return concat_rollouts(parts)


def _play_group(backend, model, controller, params, t, control_dt, defects, fault, early_stop, sent) -> Rollout:
    """B episodes stepped side by side (each its own session); see :func:`closed_loop_rollout`."""
    b, n_t = params.shape[0], t.size
    n_j = controller.robot.n_joints
    limits = controller.limits
    n_sub = backend.substeps(control_dt)
    k_fault = backend.fault_step(fault, control_dt, n_t)
    with plugin_code(backend):
        sessions = [backend.session(model) for _ in range(b)]
        first = [s.reset() for s in sessions]
    obs = _stack(first)
    base_start = np.asarray(obs["base_pos"], dtype=float).copy()
    rec = {key: np.zeros((b, n_t, *np.shape(obs[key])[1:]), dtype=bool if key == "foot_contact" else float)
           for key in RECORDED}
    with plugin_code(controller):
        state = controller.reset(params, t)
    history = np.zeros((b, n_t, n_j)) if _needs_target_edits(defects) else None
    sent_targets = np.zeros((b, n_t, n_j)) if sent is not None else None
    active = np.ones(b, dtype=bool)  # still stepped
    diverged = np.zeros(b, dtype=bool)
    for k in range(n_t):
        if k == k_fault:
            with plugin_code(backend):
                for i in np.flatnonzero(active):
                    try:
                        sessions[i].apply_fault(fault.robot)
                    except NotImplementedError as exc:
                        raise ConfigError(f"backend {backend.name!r}: a fault-at defect cannot apply to a "
                                          f"closed-loop controller ({exc})") from None
        with plugin_code(controller):
            out = controller.act(obs, k, state)
        if not (isinstance(out, tuple) and len(out) == 2):
            raise bad_value(controller, f"{short_repr(out)} from act, expected (targets, state)")
        targets, state = out
        targets = np.array(targets, dtype=float)
        if targets.shape == (b, n_j):
            targets[~active] = 0.0  # stopped episodes: whatever their stale observation gave
        if targets.shape != (b, n_j) or not np.all(np.isfinite(targets)):
            raise bad_value(controller, f"joint targets of shape {targets.shape} (expected {(b, n_j)}) or non-finite "
                                        f"ones from act")
        targets = np.clip(targets, limits[:, 0], limits[:, 1])
        if history is not None:  # causal run-time defects: row k of the edited history so far
            history[:, k] = targets
            edited = np.asarray(defects.modify_targets(history[:, :k + 1], t[:k + 1]), dtype=float)
            targets = edited[:, k]
            if targets.shape != (b, n_j) or not np.all(np.isfinite(targets)):
                raise PluginError(f"defects {defects.describe()} returned non-finite or misshaped joint targets")
        if sent_targets is not None:
            sent_targets[active, k] = targets[active]
            sent_targets[~active, k] = sent_targets[~active, k - 1]
        new = []
        with plugin_code(backend):
            for i, s in enumerate(sessions):
                if active[i]:
                    o = s.step(targets[i], n_sub)
                    if s.diverged:
                        diverged[i] = True
                    new.append(o)
                else:
                    new.append({key: rec[key][i, k - 1] for key in RECORDED} | {"time": obs["time"][i]})
        obs = _stack(new)
        for key in RECORDED:
            rec[key][:, k] = obs[key]
        stop = _blown_up(obs)
        diverged |= stop & active
        stop |= diverged  # an engine that gave up on an episode (a MuJoCo warning): not stepped any further
        if early_stop:
            stop |= _upside_down(obs["base_quat"])
        active &= ~stop
        if not active.any():
            for key in RECORDED:
                rec[key][:, k + 1:] = rec[key][:, k:k + 1]
            if sent_targets is not None:
                sent_targets[:, k + 1:] = sent_targets[:, k:k + 1]
            break
    if sent is not None:
        sent.append(sent_targets)
    return Rollout(t=control_dt * np.arange(1, n_t + 1), base_start=base_start, unstable=diverged,
                   engine=backend.name, **rec)


__all__ = ["check_closed_loop", "closed_loop_rollout"]
