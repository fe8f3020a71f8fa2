"""Engine-free core of gaitlab: types, interfaces, plugins, evaluation, fitness and the run store.

Nothing in ``gaitlab.core`` imports mujoco, dm_control or pybullet.
"""

from gaitlab.core.errors import ConfigError, GaitlabError, PluginError
from gaitlab.core.types import ParamSpace, Rollout

__all__ = ["ConfigError", "GaitlabError", "ParamSpace", "PluginError", "Rollout"]
