"""Deprecated path: moved to gaitlab.engine.scenarios, gaitlab.api.scenarios."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.scenarios', 'gaitlab.engine.scenarios'))
