"""Deprecated path: moved to gaitlab.engine.multi."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.multi',))
