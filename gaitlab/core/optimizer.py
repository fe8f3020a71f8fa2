"""Deprecated path: moved to gaitlab.api.optimizer."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.optimizer',))
