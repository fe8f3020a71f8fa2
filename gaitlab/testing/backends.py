"""Contract checks for Backend plugins.

Call :func:`check_backend` from a plugin's test suite with a backend instance::

    from gaitlab.testing import check_backend
    check_backend(MyBackend())

It builds the default hexapod (and a damaged copy), plays short open-loop episodes and checks the
Rollout record every backend must return: shapes, units and time base, determinism, the servo torque
limit, removed legs, (when the backend has them) the step interface against ``rollout`` and early stop
against a rollout without it, and (when it declares ``capabilities.render``) the frames of ``render``. Each
rule that fails raises ``AssertionError`` naming the backend and the rule.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gaitlab.api.interfaces import Backend, BackendCapabilities
from gaitlab.api.types import Rollout


def _check(ok, be: Backend, rule: str) -> None:
    if not ok:
        raise AssertionError(f"backend {be.name!r}: {rule}")


def _targets(robot, n_steps: int, rng: np.random.Generator, batch: int = 2) -> np.ndarray:
    """(B, T, J) smooth random targets inside the joint limits (a gentle in-place stepping motion)."""
    lim = robot.joint_limits
    t = 0.01 * np.arange(n_steps)
    amp = 0.25 * rng.uniform(0.2, 1.0, size=(batch, 1, robot.n_joints))
    phase = rng.uniform(0, 2 * np.pi, size=(batch, 1, robot.n_joints))
    q = amp * np.sin(6.0 * t[None, :, None] + phase)
    return np.clip(q, lim[:, 0], lim[:, 1])


def check_rollout_record(be: Backend, ro: Rollout, robot, b: int, t: int, control_dt: float) -> None:
    """The Rollout fields have the documented shapes, types and time base."""
    j, n_l = robot.n_joints, robot.n_legs
    _check(isinstance(ro, Rollout), be, f"rollout() must return a Rollout, got {type(ro).__name__}")
    _check(ro.t.shape == (t,) and np.allclose(ro.t, control_dt * np.arange(1, t + 1)), be,
           "Rollout.t must be (T,) with sample k at (k + 1) control_dt")
    shapes = {"base_pos": (b, t, 3), "base_quat": (b, t, 4), "base_start": (b, 3), "joint_pos": (b, t, j),
              "joint_vel": (b, t, j), "joint_torque": (b, t, j), "foot_pos": (b, t, n_l, 3),
              "foot_vel": (b, t, n_l, 3), "foot_contact": (b, t, n_l), "unstable": (b,)}
    for name, shape in shapes.items():
        got = np.shape(getattr(ro, name))
        _check(got == shape, be, f"Rollout.{name} must have shape {shape}, got {got}")
    _check(ro.foot_contact.dtype == bool and ro.unstable.dtype == bool, be, "contact and unstable must be bool")
    _check(not ro.unstable.any(), be, "a gentle stepping motion must not be flagged unstable")
    for name in ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel"):
        _check(np.all(np.isfinite(getattr(ro, name))), be, f"Rollout.{name} has non-finite values")
    _check(np.allclose(np.linalg.norm(ro.base_quat, axis=-1), 1.0, atol=1e-6), be, "base_quat must be unit (w, x, y, z)")
    _check(np.all(ro.up_z > 0.5), be, "the robot must stay upright while stepping in place")
    _check(ro.engine == be.name, be, f"Rollout.engine must be {be.name!r}, got {ro.engine!r}")


def check_backend(be: Backend, robot=None, control_dt: float = 0.01, duration: float = 1.0) -> None:
    """Run every backend rule (see the module docstring) on ``be``."""
    from gaitlab.robots import hexapod

    robot = robot or hexapod()
    _check(isinstance(be, Backend), be, "must be a subclass of gaitlab.api.interfaces.Backend")
    caps = type(be).capabilities
    _check(isinstance(caps, BackendCapabilities), be, "`capabilities` must be a BackendCapabilities")
    options = {f.name for f in dataclasses.fields(be.Config)} if dataclasses.is_dataclass(be.Config) else set()
    for flag, option in (("threads", "threads"), ("timestep", "timestep")):
        _check(getattr(caps, flag) == (option in options), be,
               f"capabilities.{flag} must be True exactly when its Config has a {option!r} option")
    _check(be.timestep > 0, be, "timestep must be > 0")
    n = be.substeps(control_dt)
    _check(n >= 1, be, "substeps(control_dt) must be >= 1")
    model = be.build(robot)
    t = int(round(duration / control_dt))
    targets = _targets(robot, t, np.random.default_rng(0))
    ro = be.rollout(model, targets, control_dt)
    check_rollout_record(be, ro, robot, targets.shape[0], t, control_dt)
    # standing start at the robot's spawn height, feet on the floor by the end of a gentle episode
    _check(np.allclose(ro.base_start[:, :2], 0.0, atol=1e-9) and
           np.allclose(ro.base_start[:, 2], robot.spawn_height(), atol=1e-6), be,
           "episodes must start with the base at (0, 0, robot.spawn_height())")
    _check(ro.foot_contact[:, -20:].any(axis=(1, 2)).all(), be, "no foot touches the floor")
    # servo torque limit
    tau_max = np.array([s.torque_limit for leg in robot.legs for s in leg.servos])
    _check(np.all(np.abs(ro.joint_torque) <= tau_max + 1e-6), be, "servo torques exceed their torque limits")
    # the joints track their targets (position servos)
    err = np.abs(ro.joint_pos[:, 10:] - targets[:, 9:-1]).mean()
    _check(err < 0.1, be, f"joints do not track their targets (mean error {err:.3f} rad)")
    # determinism, and episodes independent of their batch neighbours
    again = be.rollout(model, targets[::-1], control_dt)
    _check(np.array_equal(again.base_pos[::-1], ro.base_pos), be,
           "the same targets must give the same rollout, whatever their order in the batch")
    # early stop changes nothing for episodes that do not flip (this gentle motion stays upright)
    if caps.early_stop:
        stopped = be.rollout(model, targets, control_dt, early_stop=True)
        _check(all(np.array_equal(getattr(stopped, f), getattr(ro, f)) for f in ("base_pos", "base_quat", "joint_pos")),
               be, "rollout(early_stop=True) must give the same Rollout for episodes that do not flip")
    # the step interface, if any, is the same physics as rollout
    try:
        session = be.session(model)
    except NotImplementedError:
        session = None
    _check((session is not None) == caps.step_session, be,
           "capabilities.step_session must be True exactly when session() gives a step interface")
    if session is not None:
        session.reset()
        obs = None
        for k in range(t):
            obs = session.step(targets[0, k], n)
        _check(np.allclose(obs["base_pos"], ro.base_pos[0, -1], atol=1e-6), be,
               "session.step must reproduce rollout (same model, same targets)")
        _check(np.allclose(session.reset()["base_pos"], ro.base_start[0], atol=1e-6), be,
               "session.reset must return to the initial state")
    if caps.render:
        check_render(be, model, ro, robot, targets, control_dt)
    # a removed leg keeps its slot: zeros and no contact
    damaged = robot.with_leg(1, present=False)
    ro_d = be.rollout(be.build(damaged), targets[:1], control_dt)
    check_rollout_record(be, ro_d, damaged, 1, t, control_dt)
    _check(not ro_d.foot_contact[0, :, 1].any() and np.all(ro_d.joint_torque[0, :, 3:6] == 0), be,
           "a removed leg must report no contact and zero torque")


def check_render(be: Backend, model, ro: Rollout, robot, targets: np.ndarray, control_dt: float) -> None:
    """``render`` (declared by ``capabilities.render``) draws a few poses of ``ro`` into (F, H, W, 3) uint8
    frames that are not blank and differ as the robot moves, and leaves the physics as it was (the same
    targets give the same rollout afterwards). Skipped with a warning where the engine cannot render here
    (:class:`gaitlab.engine.render.RenderUnavailable`: no headless GL library)."""
    import warnings

    from gaitlab.engine.render import RenderOptions, RenderUnavailable, follow_camera, frame_states

    options = RenderOptions(width=48, height=32, fps=5.0, follow=False)
    states = frame_states(ro, 0, robot, options.fps, control_dt)
    camera = follow_camera([states.base_pos], options, start=ro.base_start[0])
    try:
        frames = be.render(model, states, camera, options)
    except RenderUnavailable as exc:
        warnings.warn(f"backend {be.name!r}: render not checked: {exc}", stacklevel=2)
        return
    _check(isinstance(frames, np.ndarray) and frames.dtype == np.uint8
           and frames.shape == (len(states), options.height, options.width, 3), be,
           f"render must return uint8 frames of shape {(len(states), options.height, options.width, 3)}")
    _check(all(frames[f].std() > 2 for f in range(len(frames))), be, "rendered frames must not be blank")
    _check(not np.array_equal(frames[0], frames[-1]), be, "rendered frames must change as the robot moves")
    again = be.rollout(model, targets, control_dt)
    _check(np.array_equal(again.base_pos, ro.base_pos), be, "render must not change the physics of later rollouts")
