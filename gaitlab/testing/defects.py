"""Contract checks for Defect plugins.

Call :func:`check_defect` from a plugin's test suite with a defect instance::

    from gaitlab.testing import check_defect
    check_defect(MyDefect({"leg": 0}))

Each rule that fails raises ``AssertionError`` naming the defect and the rule.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from gaitlab.core.defects import Defect
from gaitlab.robots.spec import RobotSpec


def _check(ok, d: Defect, rule: str) -> None:
    if not ok:
        raise AssertionError(f"defect {getattr(d, 'name', '?')!r}: {rule}")


def check_defect(defect: Defect, robot: RobotSpec | None = None, registry=None) -> RobotSpec:
    """Config, both phases, determinism and the spec round trip; returns the damaged robot."""
    from gaitlab.core.defects import build_defects
    from gaitlab.core.plugins import get_registry
    from gaitlab.robots import hexapod

    robot = robot or hexapod()
    registry = registry or get_registry()
    _check(isinstance(defect, Defect), defect, "must be a subclass of gaitlab.core.defects.Defect")
    _check(isinstance(defect.name, str) and defect.name, defect, "needs a non-empty name")
    _check(dataclasses.is_dataclass(defect.config), defect, "config must be a (frozen) dataclass instance")
    defect.check(robot)
    snapshot = copy.deepcopy(robot)
    damaged = defect.modify_robot(robot)
    _check(isinstance(damaged, RobotSpec), defect, "modify_robot must return a RobotSpec")
    _check(damaged.n_legs == robot.n_legs, defect, "modify_robot must keep the leg slots (set present=False instead)")
    _check(robot == snapshot, defect, "modify_robot must not change the robot it is given")
    _check(defect.modify_robot(robot) == damaged, defect, "modify_robot must be deterministic")
    if defect.structural:
        _check(damaged != robot, defect, "a structural defect must change the robot")
    t = 0.01 * np.arange(200)
    targets = 0.3 * np.sin(6 * t)[None, :, None] * np.ones((3, 1, robot.n_joints))
    lim = damaged.joint_limits
    targets = np.clip(targets, lim[:, 0], lim[:, 1])
    before = targets.copy()
    out = defect.modify_targets(targets, t, damaged)
    _check(np.array_equal(targets, before), defect, "modify_targets must not modify its input in place")
    _check(np.shape(out) == targets.shape, defect, f"modify_targets must keep the shape {targets.shape}")
    _check(np.all(np.isfinite(out)), defect, "modify_targets returned non-finite targets")
    _check(np.array_equal(out, defect.modify_targets(targets, t, damaged)), defect, "modify_targets must be deterministic")
    spec = defect.to_spec()
    _check(isinstance(spec, dict) and spec.get("name") == defect.name, defect,
           "to_spec() must return {'name': NAME, **options}")
    rebuilt = build_defects([spec], robot, registry)
    _check(rebuilt.robot == damaged, defect, "build_defects(to_spec()) must rebuild the same damage")
    return damaged
