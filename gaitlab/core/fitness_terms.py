"""Deprecated path: moved to gaitlab.fitnesses.terms."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.fitnesses.terms',))
