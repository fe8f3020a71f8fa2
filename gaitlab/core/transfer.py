"""Deprecated path: moved to gaitlab.studies.transfer."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.studies.transfer',))
