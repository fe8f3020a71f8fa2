"""Deprecated path: moved to gaitlab.runs.store."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.runs.store',))
