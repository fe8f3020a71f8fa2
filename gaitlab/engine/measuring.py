"""Behaviour measures: functions of a Rollout that describe *how* a gait walks, not how well.

A measure is a plugin kind (``gaitlab_register_measures``) like a fitness. Each measure declares its
size M (which may depend on the robot, e.g. one value per leg) and the range of every value, so that a
quality-diversity archive can be laid over it. The Evaluator computes the measures it was asked for
from each batch's Rollout and concatenates them into a (B, M_total) array, in the order requested.

Built-ins:

* ``duty-factor``: per leg, the share of samples with the foot on the floor, in [0, 1]; (B, L). The
  behaviour descriptor of Intelligent Trial and Error (Cully et al. 2015). A removed leg never touches.
* ``final-position``: (x, y) of the base at the end, relative to its start [m]; (B, 2).
* ``heading``: yaw of the body at the end of the episode [rad], in [-pi, pi]; (B, 1).
* ``body-height``: mean height of the base over the episode [m]; (B, 1).
* ``body-clearance``: the lowest any corner of the torso box came to the floor and the highest the base rose
  over the episode [m]; (B, 2). ``map-elites`` with ``safe=true`` keeps gaits that drag the torso or jump
  out of its map by it, as Cully et al.'s reference simulator does.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.core.interfaces import Component
from gaitlab.core.types import Rollout


class Measure(Component, abc.ABC):
    """A behaviour measure of a robot's episodes.

    Args:
        robot: the robot description (``n_legs``, ``leg_names`` ... as the built robot has them).
        config: mapping or ``Config`` instance.
    """

    kind = "measure"

    def __init__(self, robot, config: Any = None):
        self._init_config(config)
        self.robot = robot

    @property
    @abc.abstractmethod
    def labels(self) -> tuple[str, ...]:
        """(M,) names of the values, e.g. ``("duty.FR", ...)``."""

    @property
    def size(self) -> int:
        """M, the number of values per episode."""
        return len(self.labels)

    @property
    @abc.abstractmethod
    def bounds(self) -> np.ndarray:
        """(M, 2) lower and upper bound of each value (an archive's ranges)."""

    @abc.abstractmethod
    def __call__(self, rollout: Rollout) -> np.ndarray:
        """(B, M) values of the B episodes of ``rollout``."""


def _leg_labels(robot, prefix: str) -> tuple[str, ...]:
    names = getattr(robot, "leg_names", None) or tuple(f"leg{i}" for i in range(robot.n_legs))
    return tuple(f"{prefix}.{n}" for n in names)


@dataclass(frozen=True)
class DutyFactorConfig:
    """Options of ``duty-factor``.

    Attributes:
        skip: seconds at the start of the episode left out (the robot settling on its feet) [s].
    """

    skip: float = 0.0

    def __post_init__(self):
        if not self.skip >= 0:
            raise ValueError(f"skip must be >= 0 s, got {self.skip}")


class DutyFactor(Measure):
    """Per leg, the share of the episode the foot touches the floor [-]: (B, L) in [0, 1]."""

    name = "duty-factor"
    Config = DutyFactorConfig

    @property
    def labels(self) -> tuple[str, ...]:
        return _leg_labels(self.robot, "duty")

    @property
    def bounds(self) -> np.ndarray:
        return np.tile([0.0, 1.0], (self.robot.n_legs, 1))

    def __call__(self, rollout: Rollout) -> np.ndarray:
        keep = rollout.t >= self.config.skip
        if not keep.any():
            keep[:] = True
        return rollout.foot_contact[:, keep, :].astype(float).mean(axis=1)


class FinalPosition(Measure):
    """(x, y) of the base at the end of the episode relative to its start [m]: (B, 2)."""

    name = "final-position"

    @property
    def labels(self) -> tuple[str, ...]:
        return ("final.x", "final.y")

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-5.0, 5.0], [-5.0, 5.0]])

    def __call__(self, rollout: Rollout) -> np.ndarray:
        return rollout.base_pos[:, -1, :2] - rollout.base_start[:, :2]


class Heading(Measure):
    """Yaw of the body at the end of the episode [rad]: (B, 1) in [-pi, pi]."""

    name = "heading"

    @property
    def labels(self) -> tuple[str, ...]:
        return ("heading",)

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-np.pi, np.pi]])

    def __call__(self, rollout: Rollout) -> np.ndarray:
        w, x, y, z = np.moveaxis(rollout.base_quat[:, -1, :], -1, 0)
        return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))[:, None]


class BodyHeight(Measure):
    """Mean height of the base over the episode [m]: (B, 1)."""

    name = "body-height"

    @property
    def labels(self) -> tuple[str, ...]:
        return ("body_height",)

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[0.0, 0.5]])

    def __call__(self, rollout: Rollout) -> np.ndarray:
        return rollout.base_pos[:, :, 2].mean(axis=1)[:, None]


#: (8, 3) corners of a box of unit half-extents, in its own frame.
_BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])


def quat_z_row(quat: np.ndarray) -> np.ndarray:
    """(..., 3) the world z row of the rotation matrices of (..., 4) unit quaternions (w, x, y, z): a body
    point p's height above the body origin is ``quat_z_row(q) @ p``."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
    return np.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], axis=-1)


class BodyClearance(Measure):
    """How close the torso came to the floor and how high the base rose [m]: (B, 2).

    * ``clearance.min``: the minimum over the episode of the height above the floor plane z = 0 of the
      lowest corner of the torso box (the robot's ``body.size``, centred on the base); 0 or below: the
      torso touched the floor. On a flat floor this is the torso-floor contact of either engine, read from
      the base pose alone, so it is the same on every backend.
    * ``height.max``: the maximum height of the base over the episode [m].

    Needs a robot whose torso is a box (the parametric robots: ``hexapod``, ``quadruped``, ``octopod``);
    an imported MJCF/URDF robot has none, and the measure refuses it.
    """

    name = "body-clearance"

    def __init__(self, robot, config: Any = None):
        super().__init__(robot, config)
        body = getattr(robot, "body", None)
        size = getattr(body, "size", None)
        if size is None or len(size) != 3:
            from gaitlab.core.errors import ConfigError

            raise ConfigError(f"measure 'body-clearance' needs a robot with a box torso (a parametric robot); "
                              f"{getattr(robot, 'name', type(robot).__name__)!r} has none")
        self._corners = _BOX_CORNERS * (np.asarray(size, dtype=float) / 2.0)  # (8, 3) [m]

    @property
    def labels(self) -> tuple[str, ...]:
        return ("clearance.min", "height.max")

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-0.5, 2.0], [-0.5, 2.0]])

    def __call__(self, rollout: Rollout) -> np.ndarray:
        zrow = quat_z_row(rollout.base_quat)  # (B, T, 3)
        corner_z = rollout.base_pos[..., 2:3] + zrow @ self._corners.T  # (B, T, 8) [m]
        return np.stack([corner_z.min(axis=(1, 2)), rollout.base_pos[..., 2].max(axis=1)], axis=1)


def parse_measure(spec) -> tuple[str, dict]:
    """A measure spec (``"name"``, ``"name:k=v,..."`` or ``{"name": ..., **options}``) -> (name, options)."""
    from gaitlab.core.defects import parse_defect  # the same NAME:k=v syntax as defects
    from gaitlab.core.errors import ConfigError

    if isinstance(spec, dict):
        if not isinstance(spec.get("name"), str):
            raise ConfigError(f"measure {spec!r}: expected an object with a 'name'")
        opts = dict(spec)
    else:
        opts = parse_defect(spec)
    return opts.pop("name"), opts


def build_measures(registry, specs, robot) -> list[Measure]:
    """The measures of ``specs`` (see :func:`parse_measure`) for ``robot``, in order."""
    out = []
    for spec in specs:
        name, options = parse_measure(spec)
        out.append(registry.get("measure", name)(robot, options))
    return out


def compute_measures(measures: list[Measure], rollout: Rollout) -> np.ndarray:
    """(B, M_total) values of every measure, concatenated in order; (B, 0) for none.

    Raises PluginError naming the measure when one returns the wrong shape or non-finite values for a
    stable episode (diverged episodes get NaN rows, as their Rollouts are unreliable).
    """
    from gaitlab.core.errors import PluginError
    from gaitlab.core.faults import plugin_code

    b = rollout.batch_size
    cols = []
    for m in measures:
        with plugin_code(m):  # an exception in a measure is reported as that plugin's fault
            vals = np.asarray(m(rollout), dtype=float)
        if vals.shape != (b, m.size):
            raise PluginError(f"measure {m.name!r} returned shape {vals.shape}, expected {(b, m.size)}")
        vals = np.where(rollout.unstable[:, None], np.nan, vals)
        if not np.all(np.isfinite(vals[~rollout.unstable])):
            raise PluginError(f"measure {m.name!r} returned non-finite values for a stable episode")
        cols.append(vals)
    return np.concatenate(cols, axis=1) if cols else np.zeros((b, 0))
