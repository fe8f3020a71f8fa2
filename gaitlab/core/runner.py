"""Deprecated path: split into gaitlab.runs.config, .build, .loop, .lifecycle and .guarded."""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ("gaitlab.runs.config", "gaitlab.runs.build", "gaitlab.runs.lifecycle",
                                 "gaitlab.runs.loop", "gaitlab.runs.guarded", "gaitlab.engine.robots",
                                 "gaitlab.engine.episode"))
