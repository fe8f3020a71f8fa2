"""Deprecated path: moved to gaitlab.engine.evaluate."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.evaluate',))
