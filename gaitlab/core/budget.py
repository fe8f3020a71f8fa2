"""Deprecated path: moved to gaitlab.engine.budget, gaitlab.api.types."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.types', 'gaitlab.engine.budget'))
