"""MuJoCo backend: models built with dm-control's mjcf, populations rolled out by ``mujoco.rollout``.

A whole batch of episodes runs in C on a thread pool with precomputed controls; every Rollout field
comes out of MJCF sensors (see :mod:`gaitlab.robots.mjcf`), so no Python runs per physics step.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import threading
from dataclasses import dataclass

import numpy as np

from gaitlab.api.interfaces import Backend, BackendCapabilities
from gaitlab.api.types import RolloutCost
from gaitlab.engine.checks import MAX_DISTANCE as EXPLODED_DISTANCE
from gaitlab.engine.checks import MAX_HEIGHT as EXPLODED_HEIGHT

os.environ.setdefault("MUJOCO_GL", "egl")  # dm_control must not try to open an X display

from gaitlab.api.types import Rollout
from gaitlab.backends.substeps import servo_frequency, step_divisions
from gaitlab.robots.mjcf import build_mjcf, sensor_layout
from gaitlab.robots.spec import RobotSpec


class _UnstableWarningFilter(logging.Filter):
    """Drops MuJoCo's "simulation is unstable" warnings (dm-control logs them through absl, one per
    diverged episode): gaitlab flags those episodes itself (``Rollout.unstable``, the ``unstable`` count
    of metrics.jsonl and of the progress lines)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "The simulation is unstable" not in record.getMessage()


logging.getLogger("absl").addFilter(_UnstableWarningFilter())


def _join(parts, b: int) -> Rollout:
    """Join chunk Rollouts along the batch axis as they arrive, into arrays allocated once: the peak memory
    is the batch's Rollout plus the chunks in flight, not twice the batch (as with a list and concatenate)."""
    out: dict = {}
    first = None
    i = 0
    for part in parts:
        if first is None:
            first = part
            if part.batch_size == b:
                return part
            for f in dataclasses.fields(Rollout):
                v = getattr(part, f.name)
                if f.name != "t" and isinstance(v, np.ndarray) and v.ndim and v.shape[0] == part.batch_size:
                    out[f.name] = np.empty((b, *v.shape[1:]), dtype=v.dtype)
        n = part.batch_size
        for name, arr in out.items():
            arr[i:i + n] = getattr(part, name)
        i += n
    return dataclasses.replace(first, **out)


@dataclass(frozen=True)
class MujocoConfig:
    """Options of the MuJoCo backend.

    Attributes:
        timestep: physics step [s].
        solver_iterations: constraint-solver iterations per step.
        threads: rollout threads; 0 uses every core.
        chunk: episodes per ``mujoco.rollout`` call. The calls of a batch are queued on ``threads``
            threads, each taking the next chunk when it is free, so a small chunk keeps every core busy
            to the end of the batch (one big call waits for its slowest episode) and bounds memory (an
            episode of 10 s at 2 ms holds about 6 MB of state and sensor data while it runs).
        stop_interval: with early stop (``rollout(..., early_stop=True)``), simulated time between two
            checks for a flip [s] (rounded to whole control steps): an episode is played in segments of
            this length, each continuing from the last one's full physics state and solver warm start, so
            the episodes that do not stop are bit-identical to one uninterrupted ``mujoco.rollout``. Shorter
            segments stop flipped episodes sooner but cost time when nothing flips (measured: 1 s none,
            0.5 s ~10 %, 0.25 s ~18 % on tripod gaits; docs/performance.md).
        cone: friction cone, ``elliptic`` (gaitlab's, docs/robot.md) or ``pyramidal`` (MuJoCo's default).
        impratio: ratio of frictional to normal constraint impedance (gaitlab's 10; MuJoCo's default 1).
        contact_steps: the robot geoms' contact time constant in physics steps (solref[0] = contact_steps x
            timestep; gaitlab's 2: stiff foot contacts).
        servo_step_limit: the largest ``omega h`` a robot is integrated with, where omega [rad/s] is the
            natural frequency of its stiffest servo mode (:func:`gaitlab.backends.substeps.servo_frequency`) and h the physics step.
            On a light segment MuJoCo diverges from omega h of about 1.1-1.3 on (measured: docs/robot.md): a
            leg shortened to 30 % (omega ~1,030 rad/s) does at 2 ms, in a fifth of the episodes. A robot
            above the limit is integrated in k equal sub-steps of ``timestep`` (the smallest
            k that brings it under; its contacts' time constant shrinks with the step, exactly as a model
            built at ``timestep / k`` has them), so its episodes are those of a backend built at that step;
            a robot under it (the intact hexapod: 0.41 at 2 ms, 1.03 at 5 ms) is untouched. 0: never divide.
    """

    timestep: float = 0.002
    solver_iterations: int = 50
    threads: int = 0
    chunk: int = 2
    stop_interval: float = 1.0
    cone: str = "elliptic"
    impratio: float = 10.0
    contact_steps: float = 2.0
    servo_step_limit: float = 1.1

    def __post_init__(self):
        if not 0 < self.timestep <= 0.05:
            raise ValueError(f"timestep must be in (0, 0.05] s, got {self.timestep}")
        if self.solver_iterations < 1 or self.threads < 0 or self.chunk < 1:
            raise ValueError("solver_iterations and chunk must be >= 1, threads >= 0")
        if not self.stop_interval > 0:
            raise ValueError(f"stop_interval must be > 0 s, got {self.stop_interval}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if not self.impratio >= 1 or not self.contact_steps >= 2:
            raise ValueError("impratio must be >= 1 and contact_steps >= 2 (MuJoCo clamps solref below 2 steps)")
        if not 0 <= self.servo_step_limit < 2:
            raise ValueError(f"servo_step_limit must be in [0, 2) (0: off), got {self.servo_step_limit}")

    def mjcf_options(self, divide: int = 1) -> dict:
        """The keyword arguments of :func:`gaitlab.robots.mjcf.build_mjcf` these options fix, for a model
        integrated in ``divide`` sub-steps of ``timestep``."""
        return {"timestep": self.timestep / divide, "solver_iterations": self.solver_iterations, "cone": self.cone,
                "impratio": self.impratio, "contact_steps": self.contact_steps}


@dataclass
class MujocoModel:
    """A compiled robot: the dm-control Physics, its raw MjModel and the initial state.

    ``divide``: MuJoCo steps per physics step of the backend (``model.opt.timestep`` is ``timestep / divide``);
    ``servo_omega`` [rad/s] and ``servo_joint``: the robot's stiffest servo mode that set it
    (:func:`gaitlab.backends.substeps.servo_frequency`)."""

    robot: RobotSpec
    physics: object  # dm_control.mjcf.Physics
    model: object  # mujoco.MjModel
    initial_state: np.ndarray  # (nstate,)
    layout: dict
    divide: int = 1
    servo_omega: float = 0.0
    servo_joint: str = ""


class MujocoBackend(Backend):
    """MuJoCo through dm-control (model building) and ``mujoco.rollout`` (batched episodes)."""

    name = "mujoco"
    Config = MujocoConfig
    capabilities = BackendCapabilities(batch=True, threads=True, timestep=True, step_session=True,
                                       render=True, model_edits=True, pushes=True, early_stop=True)
    #: Named fidelity profiles (``--fidelity``): backend options under the user's own, measured against
    #: ``reference`` by benchmarks/fidelity.py (docs/performance.md). ``fast``: the fastest setting that keeps
    #: Spearman >= 0.95 and top-10 overlap >= 8/10 on the intact and study-heavy robots (about 1.1x);
    #: ``draft``: twice the speed, below that bar (Spearman 0.89 intact, 0.74 study-heavy), for a search whose
    #: top gaits are re-scored at reference; ``fine``: a 1 ms step (half the reference's), slower, for checking
    #: that a score does not depend on the step (``--backend mujoco,mujoco@fine,mujoco@draft``: the honest map).
    fidelity_profiles = {"reference": {}, "fast": {"solver_iterations": 10}, "draft": {"timestep": 0.005},
                         "fine": {"timestep": 0.001}}

    #: Physics steps per second on one core for the hexapod (docs/performance.md: ~10k since round two).
    nominal_steps_per_second = 10_000.0

    @classmethod
    def rollout_cost(cls, config, robot, control_steps: int, substeps: int) -> RolloutCost:
        """``mujoco.rollout`` returns the state and the sensor data of every physics step, and takes the
        controls of every step: an episode of N physics steps holds N x (state + 2 sensors + 2 controls)
        float64 while it runs (the sensors twice when a fault splits it); ``threads`` threads run ``chunk``
        episodes each at once."""
        from gaitlab.api.config import build_config
        from gaitlab.engine.executors import available_cores

        cfg = build_config(cls.Config, config, f"backend {cls.name!r}")
        n = int(control_steps) * int(substeps) + 1
        nj, nl = int(robot.joint_present.sum()), int(robot.present.sum())
        nstate = 1 + (7 + nj) + (6 + nj)  # time, qpos, qvel (mjSTATE_FULLPHYSICS of position servos)
        nsens = 7 + 3 * nj + 7 * nl  # the layout of gaitlab.robots.mjcf.sensor_layout
        threads = cfg.threads or available_cores()
        return RolloutCost(physics_steps=n - 1, working_bytes=n * (nstate + 2 * nsens + 2 * nj) * 8,
                           in_flight=threads * cfg.chunk, parallel=threads,
                           steps_per_second=cls.nominal_steps_per_second)

    def __init__(self, config=None):
        super().__init__(config)
        import mujoco
        from mujoco import rollout as mj_rollout

        self._mujoco = mujoco
        self._rollout_mod = mj_rollout
        from gaitlab.engine.executors import available_cores

        self.threads = self.config.threads or available_cores()
        self._pool = None  # concurrent.futures.ThreadPoolExecutor of `threads` threads, made on first use
        self._local = threading.local()  # per thread: one MjData per model

    @property
    def timestep(self) -> float:
        return self.config.timestep

    # ---------------------------------------------------------------------------- build
    def build(self, robot: RobotSpec, divide: int | None = None) -> MujocoModel:
        """Compile ``robot``, integrated in ``divide`` MuJoCo steps per physics step (None: as many as
        ``servo_step_limit`` asks for, :func:`gaitlab.backends.substeps.step_divisions`)."""
        from gaitlab.robots.imported import ImportedRobot

        compile_ = self._compile_imported if isinstance(robot, ImportedRobot) else self._compile
        built = compile_(robot, divide or 1)
        if divide is None:
            divide = step_divisions(built.servo_omega, self.config.timestep, self.config.servo_step_limit)
            if divide > 1:
                built = compile_(robot, divide)
        return built

    def _finish(self, robot, model, physics, divide: int, set_pose) -> MujocoModel:
        """The model's initial state (``set_pose(model, data)`` puts the robot in its initial pose) and its
        stiffest servo mode."""
        mujoco = self._mujoco
        # A diverging step must stay visible: MuJoCo's default auto-reset would put the robot back to its
        # initial pose mid-episode (an unstable episode would then score like a robot that stood still);
        # with it off the state keeps the NaN / huge values and the Rollout flags the episode (_diverged).
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        data = mujoco.MjData(model)
        mujoco.mj_resetData(model, data)
        set_pose(model, data)
        mujoco.mj_forward(model, data)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        omega, joint = servo_frequency(model, data)
        return MujocoModel(robot=robot, physics=physics, model=model, initial_state=state,
                           layout=sensor_layout(robot), divide=int(divide), servo_omega=omega, servo_joint=joint)

    def _compile(self, robot: RobotSpec, divide: int):
        from gaitlab.robots.mjcf import import_dm_control

        import_dm_control()
        from dm_control import mjcf

        root = build_mjcf(robot, **self.config.mjcf_options(divide))
        physics = mjcf.Physics.from_mjcf_model(root)
        q0 = robot.initial_joint_angles()[robot.joint_present]
        names = np.array(robot.joint_names)[robot.joint_present]

        def pose(model, data):
            for name, value in zip(names, q0):
                data.qpos[model.joint(name).qposadr[0]] = value

        return self._finish(robot, physics.model.ptr, physics, divide, pose)

    def _compile_imported(self, robot, divide: int):
        """Compile a robot imported from a model file (:func:`gaitlab.robots.imported_mujoco.mujoco_spec`)."""
        from gaitlab.robots.mjcf import import_dm_control

        import_dm_control()
        from dm_control.mujoco import Physics, wrapper

        from gaitlab.api.errors import ConfigError
        from gaitlab.robots.imported_mujoco import mujoco_spec

        spec = mujoco_spec(robot, timestep=self.config.timestep / divide,
                           solver_iterations=self.config.solver_iterations)
        try:
            model = spec.compile()
        except Exception as exc:
            raise ConfigError(f"mujoco cannot compile {robot.path}: {' '.join(str(exc).split())}") from exc

        def pose(model, data):
            for name, value in zip(robot.file_joint_names, robot.initial_joint_angles()):
                data.qpos[model.joint(name).qposadr[0]] = value

        built = self._finish(robot, model, None, divide, pose)
        built.physics = Physics.from_model(wrapper.MjModel(model))
        return built

    def model_approximations(self, model: MujocoModel) -> tuple[str, ...]:
        """A model integrated in sub-steps says so (its episodes are those of a backend at the smaller step)."""
        if model.divide == 1:
            return ()
        h = self.config.timestep
        return (f"integrated at {h / model.divide * 1e3:.3g} ms ({model.divide} sub-steps of the {h * 1e3:.3g} ms "
                f"step): the stiffest servo mode ({model.servo_joint}, {model.servo_omega:.0f} rad/s) would make "
                f"omega h = {model.servo_omega * h:.2f}, over servo_step_limit {self.config.servo_step_limit}",)

    def model_mass(self, model: MujocoModel) -> float:
        """Total mass of the compiled robot [kg] (what MuJoCo simulates; the floor has none)."""
        return float(np.sum(model.model.body_mass))

    def xml(self, robot: RobotSpec) -> str:
        """The MJCF text this backend compiles for ``robot`` (at the step it integrates it with)."""
        return build_mjcf(robot, **self.config.mjcf_options(self.build(robot).divide)).to_xml_string()

    # -------------------------------------------------------------------------- rollout
    def _thread_data(self, model: MujocoModel):
        """The calling thread's MjData for ``model`` (kept for the last few models; the entry holds the model
        so its id cannot be reused)."""
        datas = getattr(self._local, "datas", None)
        if datas is None:
            datas = self._local.datas = {}
        key = id(model.model)
        if key not in datas:
            if len(datas) >= 4:
                datas.pop(next(iter(datas)))
            datas[key] = (model.model, self._mujoco.MjData(model.model))
        return datas[key][1]

    def rollout(self, model: MujocoModel, targets: np.ndarray, control_dt: float, fault=None, pushes=(),
                early_stop: bool = False) -> Rollout:
        targets = np.asarray(targets, dtype=float)
        robot = model.robot
        if targets.ndim != 3 or targets.shape[2] != robot.n_joints:
            raise ValueError(f"targets must be (B, T, {robot.n_joints}), got {targets.shape}")
        k_fault = self.fault_step(fault, control_dt, targets.shape[1])
        after = self._fault_model(model, fault.robot) if k_fault is not None else None
        if after is not None and after.divide != model.divide:  # both phases at the finer of their steps
            model = self._divided(model, after.divide)
        n_sub = self.substeps(control_dt) * model.divide  # MuJoCo steps per control step
        chunk = self.config.chunk
        starts = range(0, targets.shape[0], chunk)

        def run(i: int) -> Rollout:
            return self._rollout_chunk(model, targets[i:i + chunk], n_sub, control_dt, k_fault, after, pushes,
                                       early_stop)

        if self.threads > 1 and len(starts) > 1:
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="gaitlab-mujoco")
            parts = self._pool.map(run, starts)  # in order; threads take the next chunk when free
        else:
            parts = map(run, starts)
        return _join(parts, targets.shape[0])

    def _fault_model(self, model: MujocoModel, robot: RobotSpec) -> MujocoModel:
        """The model of the robot after a mid-episode fault (cached on the model it follows), integrated in
        at least as many sub-steps as ``model``."""
        cache = model.__dict__.setdefault("_fault_cache", {})
        if robot not in cache:
            after = self.build(robot)
            if after.divide < model.divide:
                after = self.build(robot, model.divide)
            if after.model.nq != model.model.nq or after.model.nu != model.model.nu:
                raise ValueError("a fault must keep the robot's structure")
            cache.clear()
            cache[robot] = after
        return cache[robot]

    def _divided(self, model: MujocoModel, divide: int) -> MujocoModel:
        """``model``'s robot integrated in ``divide`` sub-steps (cached on ``model``, with its fault models)."""
        cache = model.__dict__.setdefault("_divided_cache", {})
        if divide not in cache:
            finer = self.build(model.robot, divide)
            finer.__dict__["_fault_cache"] = {r: m for r, m in model.__dict__.get("_fault_cache", {}).items()
                                              if m.divide == divide}
            cache[divide] = finer
        return cache[divide]

    def _play(self, model: MujocoModel, initial: np.ndarray, control: np.ndarray,
              spec: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """mujoco.rollout of (B, N, nu) controls (or of the ``spec`` control vectors) from (B, nstate) states ->
        states, sensors (B, N, .), on the calling thread (it releases the GIL, so the threads of
        :meth:`rollout` run in parallel)."""
        if spec is None:
            return self._rollout_mod.rollout(model.model, self._thread_data(model), initial, control)
        return self._rollout_mod.rollout(model.model, self._thread_data(model), initial, control, control_spec=spec)

    def _with_pushes(self, model: MujocoModel, control: np.ndarray, pushes) -> tuple[np.ndarray, int]:
        """(B, N, nu) controls -> (B, N, nu + 6 nbody) controls with the pushes as applied body wrenches
        (``xfrc_applied`` of the torso) and their mjtState spec."""
        mj = self._mujoco
        m = model.model
        b, n, nu = control.shape
        xfrc = np.zeros((n, m.nbody, 6))
        torso = m.body("torso").id
        for push in pushes:
            first, last = push.steps(float(m.opt.timestep))
            xfrc[max(first, 0):max(min(last, n), 0), torso, :3] += np.asarray(push.force, dtype=float)
        wrench = np.broadcast_to(xfrc.reshape(1, n, -1), (b, n, m.nbody * 6))
        spec = int(mj.mjtState.mjSTATE_CTRL) | int(mj.mjtState.mjSTATE_XFRC_APPLIED)
        return np.ascontiguousarray(np.concatenate([control, wrench], axis=2)), spec

    def _rollout_chunk(self, model: MujocoModel, targets: np.ndarray, n_sub: int, control_dt: float,
                       k_fault: int | None = None, after: MujocoModel | None = None, pushes=(),
                       early_stop: bool = False) -> Rollout:
        robot = model.robot
        b, t_ctrl, n_j = targets.shape
        jp = robot.joint_present
        # zero-order hold: each control target repeated for n_sub physics steps, plus one extra step at the end:
        # MuJoCo computes the sensors of step i from the state before it, so the state reached after k steps
        # is read at sensor index k -> (B, T n_sub + 1, nu)
        control = np.repeat(np.ascontiguousarray(targets[:, :, jp]), n_sub, axis=1)
        control = np.concatenate([control, control[:, -1:]], axis=1)
        initial = np.broadcast_to(model.initial_state, (b, model.initial_state.size))
        spec = None
        h = float(model.model.opt.timestep)
        if pushes:
            control, spec = self._with_pushes(model, control, pushes)
        if early_stop:
            cut = None if k_fault is None else k_fault * n_sub
            sens, diverged = self._play_stopping(model, after, cut, initial, control, spec, n_sub)
        elif k_fault is None:
            state, sens = self._play(model, initial, control, spec)
            diverged = self._diverged(initial, state, h)
        else:  # the damaged model continues from the state the intact one reached
            cut = k_fault * n_sub
            state, sens_a = self._play(model, initial, np.ascontiguousarray(control[:, :cut]), spec)
            diverged = self._diverged(initial, state, h)
            initial = np.ascontiguousarray(state[:, -1])
            state, sens_b = self._play(after, initial, np.ascontiguousarray(control[:, cut:]), spec)
            diverged |= self._diverged(initial, state, h)
            sens = np.concatenate([sens_a, sens_b], axis=1)
        sens = sens[:, n_sub::n_sub]  # the state at the end of each control step: (B, T, S)
        return self._to_rollout(model, sens, b, t_ctrl, n_j, control_dt, diverged)

    def _play_stopping(self, model: MujocoModel, after: MujocoModel | None, cut: int | None, initial: np.ndarray,
                       control: np.ndarray, spec: int | None, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
        """Episodes played in segments of ``stop_interval``, each stopping once its body is upside down.

        Args:
            model: the robot; after: the robot after a fault from physics step ``cut`` on (None: no fault).
            initial: (B, nstate) initial states; control: (B, N, nc) controls of the N physics steps, ``spec``
                their mjtState spec (None: ctrl); n_sub: physics steps per control step.

        Returns:
            (B, N, S) sensor data and (B,) diverged flags, both bit-identical to :meth:`_rollout_chunk`'s
            uninterrupted calls for the episodes that do not stop: each segment starts from the previous
            one's full physics state and ``qacc_warmstart`` (the solver's warm start; a fresh call zeroes it,
            as the uninterrupted play does at the fault), and an episode that raised a MuJoCo warning has the
            rest of its call filled with its last state and sensors, as ``mujoco.rollout`` does. A stopped
            episode's later rows repeat its last played row (it stays flipped).
        """
        b, n, _ = control.shape
        seg = max(1, round(self.config.stop_interval / (n_sub * float(model.model.opt.timestep)))) * n_sub
        bounds = sorted(set(range(0, n, seg)) | {n} | ({cut} if cut else set()))
        quat = model.layout["base_quat"]
        sens = np.empty((b, n, model.model.nsensordata))
        states = np.empty((1, max(z - a for a, z in zip(bounds[:-1], bounds[1:])), model.initial_state.size))
        diverged = np.zeros(b, dtype=bool)
        spec = int(self._mujoco.mjtState.mjSTATE_CTRL) if spec is None else spec
        player = getattr(self._local, "player", None)
        if player is None:  # a mujoco.rollout.Rollout on the calling thread (no pool of its own)
            player = self._local.player = self._rollout_mod.Rollout(nthread=0)
        for e in range(b):
            state, warm = np.ascontiguousarray(initial[e:e + 1]), None
            phase_end, frozen = (cut if cut else n), False  # frozen: a warning ended the current call
            for a, z in zip(bounds[:-1], bounds[1:]):
                if cut and a == cut:  # the damaged robot continues in a fresh call, as without early stop
                    m, warm, phase_end, frozen = after, None, n, False
                else:
                    m = after if cut and a > cut else model
                if frozen:
                    continue
                data, st = self._thread_data(m), states[:, :z - a]
                # the checked call's work without its per-call checks and copies: shapes are right by construction
                player.rollout([m.model], [data], state, control[e:e + 1, a:z], control_spec=spec, skip_checks=True,
                               nstep=z - a, initial_warmstart=warm, state=st, sensordata=sens[e:e + 1, a:z])
                diverged[e] |= self._diverged(state, st, float(m.model.opt.timestep))[0]
                state, warm = st[:, -1].copy(), data.qacc_warmstart[None].copy()
                if z < phase_end and data.warning.number.any():
                    # mujoco.rollout would repeat this state to the end of the call: the clock falls behind
                    frozen, diverged[e] = True, True
                    sens[e, z:phase_end] = sens[e, z - 1]
                    continue
                # control samples in [a, z): sensor rows k n_sub, k >= 1 (the state after k control steps)
                first = max(a, n_sub)
                q = sens[e, first + (-first) % n_sub:z:n_sub, quat.start + 1:quat.start + 3]
                if z < n and np.any(1.0 - 2.0 * (q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1]) < 0.0):  # Rollout.up_z < 0
                    sens[e, z:] = sens[e, z - 1]
                    break
        return sens, diverged

    def _diverged(self, initial: np.ndarray, state: np.ndarray, timestep: float) -> np.ndarray:
        """(B,) episodes that MuJoCo gave up on: ``mujoco.rollout`` stops an episode at its first warning
        (NaN / huge acceleration, full contact buffer, ...) and repeats the last state, so its clock
        (``state[..., 0]``, advancing ``timestep`` [s] a step) ends early; or its state is not finite."""
        n = state.shape[1]
        with np.errstate(invalid="ignore"):
            short = state[:, -1, 0] - initial[:, 0] < (n - 0.5) * timestep
        return short | ~np.all(np.isfinite(state), axis=(1, 2))

    def _to_rollout(self, model: MujocoModel, sens: np.ndarray, b: int, t_ctrl: int, n_j: int,
                    control_dt: float, diverged: np.ndarray | None = None) -> Rollout:
        robot = model.robot
        lay = model.layout
        n_l = robot.n_legs
        jp, lp = robot.joint_present, robot.present

        def joints(name):
            out = np.zeros((b, t_ctrl, n_j))
            out[:, :, jp] = sens[:, :, lay[name]]
            return out

        foot_pos = np.zeros((b, t_ctrl, n_l, 3))
        foot_vel = np.zeros((b, t_ctrl, n_l, 3))
        contact = np.zeros((b, t_ctrl, n_l), dtype=bool)
        foot_pos[:, :, lp] = sens[:, :, lay["foot_pos"]].reshape(b, t_ctrl, -1, 3)
        foot_vel[:, :, lp] = sens[:, :, lay["foot_vel"]].reshape(b, t_ctrl, -1, 3)
        contact[:, :, lp] = sens[:, :, lay["touch"]] > 1e-6
        base_pos = np.ascontiguousarray(sens[:, :, lay["base_pos"]])
        finite = np.all(np.isfinite(sens), axis=(1, 2))
        with np.errstate(invalid="ignore"):
            exploded = np.any(np.abs(base_pos[..., :2]) > EXPLODED_DISTANCE, axis=(1, 2)) | np.any(
                base_pos[..., 2] > EXPLODED_HEIGHT, axis=1)
        start = np.broadcast_to(model.initial_state[1:4], (b, 3)).copy()  # state = [time, qpos, ...]
        return Rollout(
            t=control_dt * np.arange(1, t_ctrl + 1),
            base_pos=base_pos,
            base_quat=np.ascontiguousarray(sens[:, :, lay["base_quat"]]),
            base_start=start,
            joint_pos=joints("joint_pos"),
            joint_vel=joints("joint_vel"),
            joint_torque=joints("joint_torque"),
            foot_pos=foot_pos,
            foot_vel=foot_vel,
            foot_contact=contact,
            unstable=~finite | exploded | (False if diverged is None else diverged),
            engine=self.name,
        )

    def session(self, model: MujocoModel):
        """A :class:`gaitlab.backends.mujoco_session.MujocoSession` on ``model``."""
        from gaitlab.backends.mujoco_session import MujocoSession

        return MujocoSession(self._mujoco, model, self)

    def render(self, model: MujocoModel, states, camera, options) -> np.ndarray:
        """(F, H, W, 3) uint8 frames of poses of ``model``'s robot (:mod:`gaitlab.backends.render_mujoco`)."""
        from gaitlab.backends.render_mujoco import render_frames

        return render_frames(self._mujoco, model, states, camera, options)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._local = threading.local()
