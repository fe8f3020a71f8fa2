"""Deprecated path: moved to gaitlab.fitnesses.distance, gaitlab.engine.metrics."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.fitnesses.distance', 'gaitlab.engine.metrics'))
