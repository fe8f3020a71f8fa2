"""Deprecated package: gaitlab 0.1's ``gaitlab.core``, split into :mod:`gaitlab.api` (contracts),
:mod:`gaitlab.engine` (evaluation), :mod:`gaitlab.runs`, :mod:`gaitlab.studies` and the built-in plugin
packages. Every documented ``gaitlab.core.*`` path still imports, with a DeprecationWarning naming the new one.
"""

from gaitlab.core._moved import forward

__getattr__ = forward(__name__, ('gaitlab.api.errors', 'gaitlab.api.types'))
