"""Deprecated path: moved to gaitlab.engine.robots, gaitlab.api.robot."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.robot', 'gaitlab.engine.robots'))
