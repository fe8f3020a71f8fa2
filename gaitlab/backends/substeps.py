"""Sub-steps for stiff servos on light segments: how many equal sub-steps of a physics step a robot needs.

A leg cut short keeps its servos on a segment with a few per cent of its inertia; at the usual steps MuJoCo
diverges on it and PyBullet's explicit servo chatters (docs/robot.md, "Stiff servos on light segments"). The
backends build such a robot at ``timestep / k``:

* MuJoCo (:func:`step_divisions`): omega h of the stiffest servo mode (:func:`servo_frequency`) at most
  ``servo_step_limit``;
* PyBullet (:func:`servo_divisions`): the explicit servo step, linearised, does not grow
  (:func:`servo_step_radius` <= 1).

numpy only; :func:`servo_frequency` imports mujoco when called.
"""

from __future__ import annotations

import numpy as np

#: Most sub-steps a physics step is divided into (a robot that needs more, such as servo gains a thousand
#: times too high, is played at ``timestep / MAX_DIVIDE`` and may still diverge: flagged).
MAX_DIVIDE = 32


def servo_frequency(model, data) -> tuple[float, str]:
    """The natural frequency of a compiled robot's stiffest servo mode, in the pose of ``data``.

    The position servos (actuators with an affine bias ``-kp q``) make a stiffness K = diag(kp gear^2) on the
    joints they drive; with M the joints' block of the joint-space inertia (``mj_fullM``, base held), the
    modes solve K v = omega^2 M v. Armature enters M, so it lowers omega.

    Args:
        model, data: ``mujoco.MjModel`` and an ``MjData`` after ``mj_forward`` (the pose to linearise at).

    Returns:
        (omega [rad/s], name of the joint that moves most in that mode); (0.0, "") for a robot without
        position servos.
    """
    import mujoco

    dofs, kp = [], []
    for a in range(model.nu):
        stiffness = -float(model.actuator_biasprm[a, 1]) * float(model.actuator_gear[a, 0]) ** 2
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or stiffness <= 0:
            continue
        dofs.append(int(model.jnt_dofadr[model.actuator_trnid[a, 0]]))
        kp.append(stiffness)
    if not dofs:
        return 0.0, ""
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    m = full[np.ix_(dofs, dofs)]
    # K v = w^2 M v with K diagonal: the symmetric form K^-1/2 M K^-1/2 u = w^-2 u
    s = 1.0 / np.sqrt(np.asarray(kp))
    lam, vec = np.linalg.eigh(s[:, None] * m * s[None, :])
    k = int(np.argmin(lam))
    joint = int(np.argmax(np.abs(s * vec[:, k])))
    jid = int(model.dof_jntid[dofs[joint]])
    return float(1.0 / np.sqrt(lam[k])), model.joint(jid).name


def step_divisions(omega: float, timestep: float, limit: float) -> int:
    """Sub-steps of ``timestep`` [s] that keep ``omega`` [rad/s] x sub-step at or under ``limit`` (1 when it
    already is, or when ``limit`` is 0; at most :data:`MAX_DIVIDE`)."""
    if limit <= 0 or omega * timestep <= limit:
        return 1
    return min(MAX_DIVIDE, int(np.ceil(omega * timestep / limit - 1e-9)))


def servo_step_radius(mass: np.ndarray, kp: np.ndarray, kv: np.ndarray, h: float) -> float:
    """Spectral radius of one explicit servo step of the joints, linearised (no contacts, base held).

    The step PyBullet takes with gaitlab's servos: ``v' = v + h M^-1 (-kp q - kv v)``, ``q' = q + h v'``
    (semi-implicit Euler, the PD torque from the state before the step). Above 1 a mode grows every step.

    Args:
        mass: (J', J') the joints' block of the joint-space inertia [kg m^2]; kp, kv: (J',) gains
            [N m/rad], [N m s/rad]; h: step [s].
    """
    n = len(kp)
    inv = np.linalg.inv(mass)
    stiff, damp = h * inv * kp[None, :], h * inv * kv[None, :]
    v_row = np.hstack([-stiff, np.eye(n) - damp])  # v' = [-h M^-1 K, I - h M^-1 C] [q; v]
    q_row = np.hstack([np.eye(n), np.zeros((n, n))]) + h * v_row
    return float(np.max(np.abs(np.linalg.eigvals(np.vstack([q_row, v_row])))))


def servo_divisions(mass: np.ndarray, kp: np.ndarray, kv: np.ndarray, h: float) -> int:
    """The fewest equal sub-steps of ``h`` [s] whose explicit servo step does not grow (radius <= 1; at most
    :data:`MAX_DIVIDE`)."""
    for k in range(1, MAX_DIVIDE + 1):
        if servo_step_radius(mass, kp, kv, h / k) <= 1.0 + 1e-9:
            return k
    return MAX_DIVIDE
