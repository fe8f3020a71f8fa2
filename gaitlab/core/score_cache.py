"""Deprecated path: moved to gaitlab.engine.score_cache."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.engine.score_cache',))
