"""Damage: defect specs parsed, built through the registry and composed (:class:`DefectSet`).

Defects: damage applied to a robot before its model is built, or to its joint targets at run time.

Like dm-control's composer entities, a defect has two phases:

* ``modify_robot(robot) -> robot``: before the engine model is built (remove or shorten a leg, lock or
  free a joint, weaken a motor, change friction);
* ``modify_targets(targets (B,T,J), t (T,), robot) -> targets``: at run time (latency, noise).

A :class:`DefectSet` composes several defects, checks them against the robot (leg and joint indices,
conflicts) and says which parts switch on mid-episode (``fault-at``). Engine-free.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from gaitlab.api.defects import Defect, Fault, Push
from gaitlab.api.errors import ConfigError, short_repr
from gaitlab.api.faults import bad_value, plugin_code
from gaitlab.api.robot import LeggedRobot as RobotSpec  # defects see the robot through its interface


def same_structure(a: RobotSpec, b: RobotSpec) -> bool:
    """True when ``b`` differs from ``a`` only in servos, locks and friction (switchable mid-episode)."""
    if a.n_legs != b.n_legs or a.body != b.body or tuple(a.model_edits) != tuple(b.model_edits):
        return False
    for la, lb in zip(a.legs, b.legs):
        if (la.present, la.links, la.mount, la.yaw, la.foot_radius, la.foot_mass) != (
                lb.present, lb.links, lb.mount, lb.yaw, lb.foot_radius, lb.foot_mass):
            return False
    return True


class DefectSet:
    """Several defects applied together, in order.

    Args:
        defects: Defect instances (``fault-at`` wrappers included).
        robot: the intact robot they apply to; they are checked against it now.
    """

    def __init__(self, defects: list[Defect], robot: RobotSpec):
        self.defects = list(defects)
        self.intact = robot
        claims: dict[tuple[str, int], tuple[Any, str]] = {}
        current = robot
        for d in self.defects:
            with plugin_code(d):
                d.check(current)
                claimed = d.claims(current)
            if not isinstance(claimed, dict):
                raise bad_value(d, f"{type(claimed).__name__} from claims, expected a dict")
            for key, value in claimed.items():
                if key in claims and claims[key][0] != value:
                    raise ConfigError(
                        f"defect {d.name!r} conflicts with {claims[key][1]!r}: {_claim_label(key, current)} "
                        f"set twice ({claims[key][0]} and {value})")
                claims[key] = (value, d.name)
            current = _modify_robot(d, current) if not d.delayed else current

    def pushes(self) -> tuple[Push, ...]:
        """Every defect's pushes, in time order."""
        robot = self.robot
        out = []
        for d in self.defects:
            with plugin_code(d):
                out.extend(d.pushes(robot))
        return tuple(sorted(out, key=lambda p: p.time))

    @property
    def robot(self) -> RobotSpec:
        """The robot as built at t = 0 (defects that switch on later not yet applied)."""
        robot = self.intact
        for d in self.defects:
            robot = _modify_robot(d, robot)
        return robot

    def fault(self) -> Fault | None:
        """The mid-episode change, if a ``fault-at`` defect asks for one (one fault time per set)."""
        times = sorted({d.config.at for d in self.defects if d.delayed})
        if not times:
            return None
        if len(times) > 1:
            raise ConfigError(f"fault-at: one fault time per run, got {', '.join(map(str, times))} s")
        robot = self.robot
        after = robot
        for d in self.defects:
            if d.delayed:
                after = _modify_robot(d.inner, after)
        if after == robot:
            return None
        if not same_structure(robot, after):
            raise ConfigError("fault-at: a defect that changes the robot's structure cannot switch on mid-episode")
        return Fault(times[0], after)

    def modify_targets(self, targets: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Run-time damage, in the given order except that locks come last (a frozen servo stays frozen
        whatever noise or latency precedes it)."""
        robot = self.robot
        for d in sorted(self.defects, key=lambda d: d.target_order):  # stable
            shape = np.shape(targets)
            with plugin_code(d):
                targets = d.modify_targets(targets, t, robot)
            if not isinstance(targets, np.ndarray) or targets.shape != shape:
                what = (f"shape {targets.shape}" if isinstance(targets, np.ndarray) else type(targets).__name__)
                raise bad_value(d, f"{what} from modify_targets, expected an ndarray of shape {shape}")
        return targets

    def specs(self) -> list[dict[str, Any]]:
        return [d.to_spec() for d in self.defects]

    def __bool__(self) -> bool:
        return bool(self.defects)

    def describe(self) -> str:
        return " + ".join(d.describe() for d in self.defects) or "intact"


def _modify_robot(defect: Defect, robot: RobotSpec) -> RobotSpec:
    """``defect.modify_robot(robot)``, its exceptions and a returned non-RobotSpec reported as its fault."""
    with plugin_code(defect):
        out = defect.modify_robot(robot)
    if not isinstance(out, RobotSpec):
        raise bad_value(defect, f"{type(out).__name__} from modify_robot, expected a RobotSpec")
    return out


def _claim_label(key: tuple[str, int], robot: RobotSpec) -> str:
    """``("weak", 7)`` -> ``"weak of MR.femur"``: what a claim key names, for conflict messages."""
    what, idx = key
    if what == "shorten" and 0 <= idx < robot.n_legs:
        return f"{what} of {robot.leg_names[idx]}"
    if what == "friction":
        return f"friction of {'the floor' if idx < 0 else robot.leg_names[idx] if idx < robot.n_legs else idx}"
    if 0 <= idx < robot.n_joints:  # lock, free, weak and other per-joint claims
        return f"{what} of {robot.joint_names[idx]}"
    return f"{what} {idx}"


def parse_defect(text: str) -> dict[str, Any]:
    """CLI form ``"NAME:key=value,..."`` -> ``{"name": NAME, key: value, ...}``."""
    from gaitlab.api.config import parse_kv

    if not isinstance(text, str):
        raise ConfigError(f"defect {short_repr(text)}: expected a string NAME:key=value,...")
    name, _, rest = text.partition(":")
    name = name.strip()
    if not name:
        raise ConfigError(f"defect {text!r}: expected NAME or NAME:key=value,...")
    options = parse_kv(rest, f"defect {name!r}")
    if "name" in options:
        raise ConfigError(f"defect {name!r}: 'name' is not an option")
    return {"name": name, **options}


def damage_specs(gait_defects: list, scenario: str | None, defects: tuple = ()) -> list:
    """The defect specs to apply: the base damage (a given ``scenario``'s, else the gait's own
    ``gait_defects``) followed by the extra ``defects`` (``"NAME:k=v"`` strings or dicts)."""
    from gaitlab.engine.scenarios import get_scenario

    base = list(gait_defects) if scenario is None else [dict(d) for d in get_scenario(scenario).defects]
    return base + [parse_defect(d) if isinstance(d, str) else dict(d) for d in defects]


def build_defects(specs: list[Any], robot: RobotSpec, registry) -> DefectSet:
    """Instantiate defect specs (``{"name": ..., **options}`` or ``"NAME:k=v"`` strings) for ``robot``."""
    if not isinstance(specs, (list, tuple)):
        raise ConfigError(f"defects: expected a list of defect specs, got {type(specs).__name__}")
    defects = []
    for spec in specs:
        if isinstance(spec, str):
            spec = parse_defect(spec)
        if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
            raise ConfigError(f"defect spec {short_repr(spec)}: expected an object with a 'name'")
        options = {k: v for k, v in spec.items() if k != "name"}
        cls = registry.get("defect", spec["name"])
        with plugin_code(cls, "defect"):
            defects.append(cls(options, registry=registry) if cls.wraps else cls(options))
    return DefectSet(defects, robot)


def canonical_spec(spec: dict) -> str:
    """A defect spec as canonical JSON (keys sorted), for comparing damages."""
    return json.dumps(spec, sort_keys=True, default=str)


def check_not_trained_on(run_defects, training: tuple[tuple[dict, ...], ...], where: str) -> None:
    """Refuse a run whose damage contains a training damage of its prior (a damage informing its own prior).

    Args:
        run_defects: the run's defect specs (the scenario's and the extra ones: dicts or ``NAME:k=v``).
        training: the prior's training damages, each a tuple of specs.
        where: the prior set's name, for the message.

    Raises:
        ConfigError: every spec of some training damage is among the run's.
    """
    have = {canonical_spec(parse_defect(s) if isinstance(s, str) else dict(s)) for s in run_defects}
    for damage in training:
        specs = {canonical_spec(dict(s)) for s in damage}
        if specs and specs <= have:
            raise ConfigError(f"{where}: the run's damage includes {', '.join(sorted(specs))}, a damage its prior was "
                              "trained on: no test damage may inform its own prior (use priors trained on others)")
