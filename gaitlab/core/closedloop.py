"""Deprecated path: moved to gaitlab.engine.closedloop."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.closedloop',))
