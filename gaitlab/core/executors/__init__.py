"""Deprecated path: moved to gaitlab.engine.executors."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.executors',))
