"""Deprecated path: moved to gaitlab.engine.executors.base."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.executors.base',))
