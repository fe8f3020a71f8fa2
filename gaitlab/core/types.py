"""Deprecated path: moved to gaitlab.api.types."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.types',))
