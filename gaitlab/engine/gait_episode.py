"""A gait file (or a controller preset) and options -> the episode it is played on.

The one place where a saved gait becomes an episode: ``gaitlab eval``, ``render``, ``plot gait`` and the
studies call these, so a gait is replayed the same way everywhere: on the robot it was found for (or
``robot``), with the damage it was found under (or ``scenario``'s) plus any extra ``defects``, for its own
duration and control period unless told otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.engine.damage import damage_specs
from gaitlab.engine.episode import Episode, EpisodeSpec, build_episode
from gaitlab.formats.gait import Gait, check_params, load_gait


@dataclass(frozen=True)
class GaitSource:
    """A gait to play: the record, how its (P,) parameters come from the built controller, and a label."""

    gait: Gait
    params_of: Callable[[object], np.ndarray]
    label: str


def gait_source(gait_file: str | None, preset: str | None = None, controller: str | None = None,
                robot: str | None = None) -> GaitSource:
    """A gait file, or the preset ``preset`` of ``controller`` (exactly one of them); without ``controller``,
    the default one of ``robot`` (:func:`gaitlab.engine.robots.default_controller`)."""
    if (gait_file is None) == (preset is None):
        raise ConfigError("give either a GAIT_FILE or --preset NAME")
    if gait_file is not None:
        gait = load_gait(gait_file)
        return GaitSource(gait, lambda ctrl: check_params(gait, ctrl, where=f"gait file {gait_file!r}"),
                          f"gait file {gait_file}")
    if controller is None:
        from gaitlab.engine.robots import default_controller

        controller = default_controller(robot)
    return GaitSource(Gait(controller=controller, params=None), lambda ctrl: ctrl.preset(preset),
                      f"preset {preset!r} of {controller!r}")


def gait_spec(gait: Gait, backend: str, robot: str | None = None, scenario: str | None = None, defects=(),
              duration: float | None = None, backend_config: dict | None = None) -> EpisodeSpec:
    """The EpisodeSpec of ``gait`` on ``backend``: its robot (or ``robot``), its damage (or ``scenario``'s)
    plus ``defects``, its duration [s] (or ``duration``) and control period."""
    return EpisodeSpec(robot=robot or gait.robot, defects=tuple(damage_specs(gait.defects, scenario, defects)),
                       controller=gait.controller, controller_config=dict(gait.controller_config), backend=backend,
                       backend_config=dict(backend_config or {}), duration=duration or gait.duration,
                       control_dt=gait.control_dt)


def gait_episode(gait: Gait, backend: str, registry=None, **options) -> Episode:
    """The built episode of :func:`gait_spec` (close it when done)."""
    return build_episode(gait_spec(gait, backend, **options), registry)
