"""Deprecated path: moved to gaitlab.formats.plaindata."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.formats.plaindata',))
