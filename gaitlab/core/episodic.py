"""Deprecated path: moved to gaitlab.api.episodic."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.episodic',))
