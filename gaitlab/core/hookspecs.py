"""Deprecated path: moved to gaitlab.api.hookspecs."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.hookspecs',))
