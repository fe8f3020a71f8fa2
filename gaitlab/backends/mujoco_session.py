"""Closed-loop stepping on MuJoCo (:meth:`gaitlab.backends.mujoco.MujocoBackend.session`)."""

from __future__ import annotations

import numpy as np

from gaitlab.api.interfaces import StepSession


class MujocoSession(StepSession):
    """Closed-loop stepping with ``mujoco.mj_step`` on a private MjData (sessions of one model are independent,
    so a batch of them can be stepped side by side).

    After each step the session runs ``mj_forward`` on the reached state (it changes neither the state nor
    the solver's warm start, so the physics is that of ``rollout``) to read the contact, foot and torque
    sensors of that state; ``joint_torque`` and ``foot_contact`` are then those of the state under the last
    targets (``rollout`` reads them under the next ones, which a closed loop cannot know yet).

    Args: ``mujoco`` (the module), ``model`` (a :class:`gaitlab.backends.mujoco.MujocoModel`) and the
    :class:`gaitlab.backends.mujoco.MujocoBackend` that built it (for the models of faults).
    """

    def __init__(self, mujoco, model, backend=None):
        self._mj = mujoco
        self.backend = backend
        self.home = model
        self._jp = model.robot.joint_present
        self._lp = model.robot.present
        self._bind(model)
        self.reset()

    def _bind(self, model, data=None) -> None:
        self.model = model
        self.data = self._mj.MjData(model.model) if data is None else data
        m = model.model
        names = np.array(model.robot.file_joint_names)[self._jp]
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in names], dtype=int)
        self._vadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in names], dtype=int)

    def reset(self) -> dict:
        mj = self._mj
        if self.model is not self.home:
            self._bind(self.home)
        mj.mj_resetData(self.model.model, self.data)
        mj.mj_setState(self.model.model, self.data, self.model.initial_state, mj.mjtState.mjSTATE_FULLPHYSICS)
        mj.mj_forward(self.model.model, self.data)
        return self.observe()

    def step(self, targets: np.ndarray, n_substeps: int) -> dict:
        self.data.ctrl[:] = np.asarray(targets, dtype=float)[self._jp]
        self._mj.mj_step(self.model.model, self.data, nstep=int(n_substeps) * self.model.divide)
        self._mj.mj_forward(self.model.model, self.data)
        return self.observe()

    @property
    def diverged(self) -> bool:
        """MuJoCo raised a warning (NaN / huge acceleration, full contact buffer...): the episode diverged."""
        return bool(self.data.warning.number.any())

    def apply_fault(self, robot) -> None:
        """Continue on the model of ``robot`` from the full physics state reached (a fresh MjData: the solver's
        warm start restarts from zero, as in ``rollout``'s second call). Should ``robot`` need more sub-steps
        than the model before the fault (servo gains raised mid-episode), the session takes them from the
        fault on, where ``rollout`` plays the whole episode with them."""
        if self.backend is None:
            raise NotImplementedError("a MujocoSession without its backend cannot build the fault's model")
        mj = self._mj
        after = self.backend._fault_model(self.home, robot)
        spec = mj.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mj.mj_stateSize(self.model.model, spec))
        mj.mj_getState(self.model.model, self.data, state, spec)
        ctrl = self.data.ctrl.copy()
        self._bind(after)
        mj.mj_setState(after.model, self.data, state, spec)
        self.data.ctrl[:] = ctrl
        mj.mj_forward(after.model, self.data)

    def observe(self) -> dict:
        # joints from qpos / qvel; the sensors are those mj_forward computed for this state
        d, robot, lay = self.data, self.model.robot, self.model.layout
        n_j, n_l = robot.n_joints, robot.n_legs
        q, dq, tau = np.zeros(n_j), np.zeros(n_j), np.zeros(n_j)
        q[self._jp] = d.qpos[self._qadr]
        dq[self._jp] = d.qvel[self._vadr]
        sens = d.sensordata
        tau[self._jp] = sens[lay["joint_torque"]]
        foot_pos, foot_vel = np.zeros((n_l, 3)), np.zeros((n_l, 3))
        contact = np.zeros(n_l, dtype=bool)
        foot_pos[self._lp] = sens[lay["foot_pos"]].reshape(-1, 3)
        foot_vel[self._lp] = sens[lay["foot_vel"]].reshape(-1, 3)
        contact[self._lp] = sens[lay["touch"]] > 1e-6
        # the base from its sensors, as rollout records it (the framequat sensor is normalised; qpos may differ
        # from it in the last bits)
        return {"time": float(d.time), "base_pos": sens[lay["base_pos"]].copy(), "base_quat": sens[lay["base_quat"]].copy(),
                "joint_pos": q, "joint_vel": dq, "joint_torque": tau, "foot_pos": foot_pos, "foot_vel": foot_vel,
                "foot_contact": contact}
