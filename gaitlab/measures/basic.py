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

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.api.measures import Measure
from gaitlab.api.types import Rollout


def _leg_labels(robot, prefix: str) -> tuple[str, ...]:
    names = robot.leg_names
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
        size = robot.body_size
        if size is None or len(size) != 3:
            from gaitlab.api.errors import ConfigError

            raise ConfigError(f"measure 'body-clearance' needs a robot with a box torso (a parametric robot); "
                              f"{robot.name!r} has none")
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
