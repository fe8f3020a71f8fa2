"""Deprecated path: moved to gaitlab.engine.executors.local."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.executors.local',))
