"""gaitlab's own backends and defects pass the contract checks that plugin authors run."""

from __future__ import annotations

import pytest

from gaitlab.engine.registry import get_registry
from gaitlab.testing import check_backend, check_defect

REGISTRY = get_registry()

#: A valid configuration of every built-in defect.
DEFECT_CONFIGS = {
    "shorten-leg": {"leg": 0, "fraction": 0.5},
    "remove-leg": {"leg": "MR"},
    "lock-joint": {"leg": 2, "joint": "femur", "angle": 0.2},
    "free-joint": {"leg": 3, "joint": "tibia"},
    "weak-motor": {"leg": 4, "factor": 0.5},
    "friction": {"factor": 0.5},
    "latency": {"delay": 0.05},
    "physics": {"friction": 0.8, "gain": 1.2, "torque": 0.7, "mass": 1.1},
    "noise": {"std": 0.02, "seed": 3},
    "fault-at": {"at": 1.0, "defect": "weak-motor", "leg": 0, "factor": 0.2},
    "payload": {"mass": 0.8, "x": 0.05, "y": -0.03, "z": 0.03},
    "push": {"at": 1.0, "impulse": 0.5, "direction": 45.0},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", REGISTRY.names("backend"))
def test_backend_contract(name):
    usable, why = REGISTRY.spec("backend", name).status()
    if not usable:  # an engine whose extra is not installed (drake: pip install "gaitlab[drake]")
        pytest.skip(f"backend {name!r}: {why}")
    with REGISTRY.get("backend", name)() as be:
        check_backend(be)


def test_every_builtin_defect_has_a_contract_config():
    builtin = [s.name for s in REGISTRY.all() if s.kind == "defect" and s.plugin == "builtin"]
    assert sorted(builtin) == sorted(DEFECT_CONFIGS)


@pytest.mark.parametrize("name", sorted(DEFECT_CONFIGS))
def test_defect_contract(name):
    cls = REGISTRY.get("defect", name)
    defect = cls(DEFECT_CONFIGS[name], registry=REGISTRY) if getattr(cls, "wraps", False) else cls(DEFECT_CONFIGS[name])
    check_defect(defect)


def test_checks_catch_a_broken_defect():
    from dataclasses import dataclass

    from gaitlab.api.defects import Defect

    @dataclass(frozen=True)
    class Cfg:
        pass

    class InPlace(Defect):
        name = "in-place"
        Config = Cfg

        def modify_targets(self, targets, t, robot):
            targets[:] = 0.0
            return targets

    with pytest.raises(AssertionError, match="in place"):
        check_defect(InPlace())
