"""Contract checks for Controller plugins.

Call :func:`check_controller` from a plugin's test suite with an instance built for some robot::

    from gaitlab.testing import check_controller
    check_controller(MyController(gaitlab.robots.hexapod()))

Each rule that fails raises ``AssertionError`` with a message naming the controller and the rule.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gaitlab.api.errors import PluginError
from gaitlab.api.interfaces import Controller
from gaitlab.api.types import ParamSpace


def _fail(ctrl: Controller, rule: str) -> AssertionError:
    return AssertionError(f"controller {ctrl.name!r}: {rule}")


def _check(ok, ctrl: Controller, rule: str) -> None:
    if not ok:
        raise _fail(ctrl, rule)


def check_space(ctrl: Controller, rng: np.random.Generator, n: int = 8) -> None:
    """The ParamSpace: consistent sizes, unique names, and ``sample`` inside the hard bounds."""
    space = vars(ctrl).get("space")
    _check(isinstance(space, ParamSpace), ctrl, f"self.space must be a ParamSpace, got {type(space).__name__}")
    p = space.size
    _check(p >= 1, ctrl, "the parameter space is empty")
    _check(len(set(space.names)) == p, ctrl, "parameter names in space.names must be unique")
    _check(p % space.chromosome == 0, ctrl, f"space.chromosome {space.chromosome} must divide P = {p}")
    for i, values in space.choices.items():
        _check(0 <= int(i) < p, ctrl, f"space.choices has an index {i} outside [0, {p})")
        v = np.asarray(values, dtype=float)
        _check(v.size > 0 and np.all((v >= space.low[i]) & (v <= space.high[i])), ctrl,
               f"the choices of {space.names[i]} lie outside its bounds [{space.low[i]}, {space.high[i]}]")
    sample = space.sample(rng, n)
    _check(sample.shape == (n, p), ctrl, f"space.sample(rng, {n}) must have shape ({n}, {p}), got {sample.shape}")
    _check(np.all(np.isfinite(sample)), ctrl, "space.sample returned non-finite parameters")
    bad = np.flatnonzero(np.any((sample < space.low) | (sample > space.high), axis=0))
    _check(bad.size == 0, ctrl,
           f"space.sample drew {space.names[bad[0]] if bad.size else ''} outside its bounds")


def check_presets(ctrl: Controller) -> dict[str, np.ndarray]:
    """Every preset is a finite (P,) vector inside the hard bounds; returns them as arrays."""
    space = ctrl.space
    presets = ctrl.presets()
    _check(isinstance(presets, dict), ctrl, f"presets() must return a dict, got {type(presets).__name__}")
    out = {}
    for name, vec in presets.items():
        _check(isinstance(name, str) and name, ctrl, f"preset names must be non-empty strings, got {name!r}")
        v = np.asarray(vec, dtype=float)
        _check(v.shape == (space.size,), ctrl,
               f"preset {name!r} has shape {v.shape}, the space has P = {space.size} parameters")
        _check(np.all(np.isfinite(v)), ctrl, f"preset {name!r} has non-finite parameters")
        tol = 1e-9
        bad = np.flatnonzero((v < space.low - tol) | (v > space.high + tol))
        if bad.size:
            i = bad[0]
            raise _fail(ctrl, f"preset {name!r}: {space.names[i]} = {v[i]:.6g} outside its bounds "
                              f"[{space.low[i]:.6g}, {space.high[i]:.6g}]")
        np.testing.assert_array_equal(np.asarray(ctrl.preset(name), dtype=float), v,
                                      err_msg=f"controller {ctrl.name!r}: preset({name!r}) differs from presets()")
        out[name] = v
    return out


def check_controller(controller: Controller, rng: np.random.Generator | int | None = 0, n: int = 4,
                     duration: float = 2.0, control_dt: float = 0.01) -> None:
    """Check a Controller instance against the interface contract.

    Rules: a ``name`` and a frozen-dataclass ``Config``; a consistent ParamSpace whose ``sample`` lies
    in its bounds; presets of length P inside the bounds; ``trajectory`` returns (B, T, J) for (B, P)
    params and (T, J) for (P,) params, finite and inside ``robot.joint_limits``, deterministic, and
    row i of a batch equals the trajectory of row i alone; params of the wrong length raise
    ``ValueError``. A closed-loop controller (:class:`~gaitlab.api.interfaces.ClosedLoopController`) is
    checked through ``reset`` / ``act`` on synthetic observations instead: finite (B, J) targets,
    deterministic, rows independent.

    Args:
        controller: the instance to check (built for some robot).
        rng: a Generator or seed for the sampled parameters.
        n: parameter vectors sampled from the space (the presets and the bounds' corners are added).
        duration: trajectory length [s]; control_dt: sample spacing [s].

    Raises:
        AssertionError: naming the controller and the broken rule.
    """
    ctrl = controller
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    _check(isinstance(ctrl, Controller), ctrl, f"must subclass gaitlab.api.interfaces.Controller, got {type(ctrl)}")
    _check(isinstance(ctrl.name, str) and ctrl.name, ctrl, "the class needs a non-empty `name`")
    cfg_cls = type(ctrl).Config
    _check(dataclasses.is_dataclass(cfg_cls) and cfg_cls.__dataclass_params__.frozen, ctrl,
           "`Config` must be a frozen dataclass")
    _check(isinstance(ctrl.config, cfg_cls), ctrl, "self.config must be an instance of `Config`")

    check_space(ctrl, rng, n)
    presets = check_presets(ctrl)
    space = ctrl.space
    robot = ctrl.robot
    n_t = max(2, int(round(duration / control_dt)))
    t = control_dt * np.arange(n_t)
    j = robot.n_joints
    limits = np.asarray(robot.joint_limits, dtype=float)

    params = np.concatenate([space.sample(rng, n), np.stack([space.low, space.high])]
                            + ([np.stack(list(presets.values()))] if presets else []))
    b = params.shape[0]
    if ctrl.closed_loop:
        _check_closed_loop(ctrl, params, t, rng)
        return
    try:
        out = np.asarray(ctrl.trajectory(params, t))
    except PluginError as exc:  # Controller.trajectory itself refuses a _trajectory of the wrong shape
        raise _fail(ctrl, f"trajectory of ({b}, {space.size}) params over {n_t} times: {exc}") from None
    _check(out.shape == (b, n_t, j), ctrl, f"trajectory of ({b}, {space.size}) params over {n_t} times "
                                           f"must have shape ({b}, {n_t}, {j}), got {out.shape}")
    _check(np.all(np.isfinite(out)), ctrl, "trajectory returned non-finite joint targets")
    tol = 1e-9
    outside = (out < limits[:, 0] - tol) | (out > limits[:, 1] + tol)
    if outside.any():
        joint = int(np.flatnonzero(outside.any(axis=(0, 1)))[0])
        raise _fail(ctrl, f"trajectory leaves the joint limits of {robot.joint_names[joint]} {tuple(limits[joint])}")

    again = np.asarray(ctrl.trajectory(params.copy(), t.copy()))
    _check(np.array_equal(out, again), ctrl, "trajectory is not deterministic (same params, different targets)")

    single = np.asarray(ctrl.trajectory(params[0], t))
    _check(single.shape == (n_t, j), ctrl, f"trajectory of (P,) params must have shape ({n_t}, {j}), "
                                           f"got {single.shape}")
    _check(np.allclose(single, out[0], rtol=0, atol=1e-9), ctrl,
           "trajectory of params[0] alone differs from row 0 of the batch (rows must be independent)")
    last = np.asarray(ctrl.trajectory(params[-1:], t))
    _check(np.allclose(last[0], out[-1], rtol=0, atol=1e-9), ctrl,
           "trajectory of the last row alone differs from the last row of the batch")

    for bad_shape in ((space.size + 1,), (2, space.size - 1), (2, space.size + 1)):
        try:
            ctrl.trajectory(np.zeros(bad_shape), t)
        except ValueError:
            continue
        raise _fail(ctrl, f"params of shape {bad_shape} (P = {space.size}) must raise ValueError")


def _observations(robot, b: int, n_t: int, rng: np.random.Generator) -> list[dict]:
    """n_t synthetic (B, ...) observations of the StepSession layout: joints inside their limits, random contacts."""
    lim = np.asarray(robot.joint_limits, dtype=float)
    j, n_l = robot.n_joints, robot.n_legs
    out = []
    for k in range(n_t):
        out.append({"time": np.full(b, 0.01 * k), "base_pos": np.zeros((b, 3)), "base_quat": np.tile([1.0, 0, 0, 0], (b, 1)),
                    "joint_pos": rng.uniform(lim[:, 0], lim[:, 1], size=(b, j)), "joint_vel": np.zeros((b, j)),
                    "joint_torque": np.zeros((b, j)), "foot_pos": np.zeros((b, n_l, 3)),
                    "foot_vel": np.zeros((b, n_l, 3)), "foot_contact": rng.random((b, n_l)) < 0.5})
    return out


def _check_closed_loop(ctrl, params: np.ndarray, t: np.ndarray, rng: np.random.Generator) -> None:
    """A ClosedLoopController: ``act`` gives finite (B, J) targets, deterministically, row by row independent."""
    b, j = params.shape[0], ctrl.robot.n_joints
    obs = _observations(ctrl.robot, b, t.size, rng)

    def play(rows: np.ndarray) -> np.ndarray:
        state = ctrl.reset(params[rows], t)
        out = []
        for k, o in enumerate(obs):
            targets, state = ctrl.act({key: v[rows] for key, v in o.items()}, k, state)
            targets = np.asarray(targets, dtype=float)
            _check(targets.shape == (len(rows), j), ctrl, f"act must return ({len(rows)}, {j}) targets, got {targets.shape}")
            _check(np.all(np.isfinite(targets)), ctrl, "act returned non-finite joint targets")
            out.append(targets)
        return np.stack(out, axis=1)

    everything = play(np.arange(b))
    _check(np.array_equal(everything, play(np.arange(b))), ctrl, "act is not deterministic (same inputs, other targets)")
    _check(np.allclose(play(np.array([b - 1]))[0], everything[-1], rtol=0, atol=1e-9), ctrl,
           "act of the last row alone differs from the last row of the batch (rows must be independent)")


__all__ = ["check_controller", "check_presets", "check_space"]
