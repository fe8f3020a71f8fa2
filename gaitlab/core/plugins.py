"""Deprecated path: moved to gaitlab.engine.registry."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.registry',))
