"""Deprecated path: moved to gaitlab.formats.gait."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.formats.gait',))
