"""Gait files: a controller, its parameters, and the robot and score they were found for.

Format (JSON, ``schema`` = ``"gaitlab.gait/1"``)::

    {
      "schema": "gaitlab.gait/1",
      "controller": {"name": "sincos", "config": {}},
      "params": [ ... P numbers ... ],
      "robot": "hexapod",
      "defects": [],
      "duration": 10.0,
      "control_dt": 0.01,
      "scores": {"mujoco": 1.23},
      "source": {"run": "...", "generation": 12}
    }
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError, short_repr

SCHEMA = "gaitlab.gait/1"


@dataclass
class Gait:
    """A gait: ``params`` (P,) for the controller ``controller`` with ``controller_config``."""

    controller: str
    params: np.ndarray
    controller_config: dict = field(default_factory=dict)
    robot: str = "hexapod"
    defects: list = field(default_factory=list)
    duration: float = 10.0
    control_dt: float = 0.01
    scores: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "controller": {"name": self.controller, "config": self.controller_config},
            "params": [float(x) for x in np.asarray(self.params).reshape(-1)],
            "robot": self.robot,
            "defects": self.defects,
            "duration": self.duration,
            "control_dt": self.control_dt,
            "scores": self.scores,
            "source": self.source,
        }

    def save(self, path: str | os.PathLike) -> None:
        write_json_atomic(path, self.to_json())


def _finite(v) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an int too large for a float
        return False


def _require(obj: dict, key: str, types_, where: str):
    if key not in obj:
        raise ConfigError(f"{where}: missing field {key!r}")
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, types_):
        raise ConfigError(f"{where}: field {key!r} has the wrong type ({type(value).__name__})")
    return value


def gait_from_json(data: Any, where: str = "gait") -> Gait:
    """Validate the structure of a parsed gait file (parameter bounds are checked by :func:`check_params`)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(data).__name__}")
    schema = data.get("schema", SCHEMA)
    if schema != SCHEMA:
        raise ConfigError(f"{where}: unsupported schema {short_repr(schema)} (this gaitlab reads {SCHEMA!r})")
    known = {"schema", "controller", "params", "robot", "defects", "duration", "control_dt", "scores", "source"}
    unknown = sorted(set(data) - known, key=str)
    if unknown:
        raise ConfigError(f"{where}: unknown field{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(map(short_repr, unknown))}")
    ctrl = _require(data, "controller", (dict, str), where)
    if isinstance(ctrl, str):
        ctrl = {"name": ctrl}
    name = _require(ctrl, "name", str, f"{where}: controller")
    extra = sorted(set(ctrl) - {"name", "config"}, key=str)
    if extra:
        raise ConfigError(f"{where}: controller: unknown field {short_repr(extra[0])} (known: name, config)")
    config = ctrl.get("config", {})
    if not isinstance(config, dict):
        raise ConfigError(f"{where}: controller config must be an object")
    params = _require(data, "params", list, where)
    if not params:
        raise ConfigError(f"{where}: params is empty")
    for i, v in enumerate(params):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}: params[{i}] is not a number ({short_repr(v)})")
        if not _finite(v):
            raise ConfigError(f"{where}: params[{i}] is not finite ({short_repr(v)})")
    gait = Gait(controller=name, params=np.array(params, dtype=float), controller_config=config)
    if "robot" in data:
        gait.robot = _require(data, "robot", str, where)
    if "defects" in data:
        gait.defects = _require(data, "defects", list, where)
    for key in ("duration", "control_dt"):
        if key in data:
            v = _require(data, key, (int, float), where)
            if not (_finite(v) and v > 0):
                raise ConfigError(f"{where}: {key} must be a positive number, got {short_repr(v)}")
            setattr(gait, key, float(v))
    if "scores" in data:
        gait.scores = _require(data, "scores", dict, where)
    if "source" in data:
        gait.source = _require(data, "source", dict, where)
    return gait


def load_gait(path: str | os.PathLike) -> Gait:
    """Read and validate a gait file; ConfigError with a one-line reason on any problem."""
    from gaitlab.api.config import load_json_file

    p = Path(path)
    data = load_json_file(p, "gait file")
    return gait_from_json(data, where=f"gait file {str(p)!r}")


def check_params(gait: Gait, controller, where: str = "gait") -> np.ndarray:
    """The gait's params validated against ``controller.space`` (length, finiteness, bounds)."""
    if gait.controller != controller.name:
        raise ConfigError(f"{where}: made for controller {gait.controller!r}, not {controller.name!r}")
    return controller.space.validate(gait.params, where)


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write JSON to a temp file in the same folder, fsync, rename over ``path``, fsync the folder
    (:func:`gaitlab.formats.atomic.write_json_atomic`); StorageError when it cannot be written."""
    from gaitlab.formats.atomic import write_json_atomic as write

    write(path, data)
