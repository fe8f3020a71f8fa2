"""The paths of gaitlab 0.1's ``gaitlab.core``, kept importable: each name is looked up in its new home and
a DeprecationWarning names that home. New code imports from :mod:`gaitlab.api` (contracts) or the
module the warning names."""

from __future__ import annotations

import importlib
import warnings


def forward(old: str, homes: tuple[str, ...]):
    """A module ``__getattr__`` for the old module ``old`` whose names now live in ``homes`` (first match)."""

    def __getattr__(name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        for home in homes:
            module = importlib.import_module(home)
            if name in vars(module):
                warnings.warn(f"{old}.{name} has moved to {home}.{name}; import it from there", DeprecationWarning,
                              stacklevel=2)
                return vars(module)[name]
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return __getattr__
