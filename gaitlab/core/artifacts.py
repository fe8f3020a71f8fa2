"""Deprecated path: moved to gaitlab.formats.artifacts."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.formats.artifacts',))
