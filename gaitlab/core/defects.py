"""Deprecated path: moved to gaitlab.engine.damage, gaitlab.api.defects."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.defects', 'gaitlab.engine.damage'))
