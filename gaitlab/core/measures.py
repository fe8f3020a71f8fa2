"""Deprecated path: moved to gaitlab.engine.measuring, gaitlab.api.measures, gaitlab.measures.basic."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.measures', 'gaitlab.engine.measuring', 'gaitlab.measures.basic'))
