"""Deprecated path: moved to gaitlab.studies.compare."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.studies.compare',))
