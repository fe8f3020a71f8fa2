"""The optimizer's optional answers, each asked inside ``plugin_code`` so that a fault is reported as
the optimizer's (stop reasons, episode length, generation metrics, artifacts, state)."""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from gaitlab.api.errors import short_repr
from gaitlab.api.faults import bad_value, plugin_code

#: Warnings of a run (a lifecycle hook that failed, ...): the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")


# ------------------------------------------------------------------ calls into the optimizer, checked
# Everything the run loop calls on an optimizer runs inside plugin_code (an exception is the plugin's fault,
# named with its package) and what it returns is checked (a wrong kind of value is its fault too).
def _stop_reasons(optimizer) -> dict:
    with plugin_code(optimizer):
        reasons = optimizer.stop()
    if not isinstance(reasons, Mapping) or not all(isinstance(k, str) for k in reasons):
        raise bad_value(optimizer, f"{short_repr(reasons)} from stop, expected a dict of reasons by name")
    return dict(reasons)


def _episode_duration(optimizer, base: float) -> float:
    with plugin_code(optimizer):
        d = optimizer.episode_duration(base)
    if isinstance(d, bool) or not isinstance(d, (int, float, np.integer, np.floating)) or not (np.isfinite(d) and d > 0):
        raise bad_value(optimizer, f"{short_repr(d)} from episode_duration, expected a positive number of seconds")
    return float(d)


def _generation_metrics(optimizer) -> dict:
    import json

    with plugin_code(optimizer):
        extra = optimizer.generation_metrics()
    try:
        ok = isinstance(extra, Mapping) and all(isinstance(k, str) for k in extra)
        json.dumps(dict(extra) if ok else None, allow_nan=True)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise bad_value(optimizer, f"{short_repr(extra)} from generation_metrics, expected a dict of JSON values")
    return dict(extra)


def _artifacts(optimizer) -> dict:
    with plugin_code(optimizer):
        out = optimizer.artifacts()
    if not isinstance(out, Mapping) or not all(isinstance(k, str) and isinstance(v, Mapping) for k, v in out.items()):
        raise bad_value(optimizer, f"{short_repr(out)} from artifacts, expected a dict of name -> dict of arrays")
    return dict(out)


def _state_dict(optimizer) -> dict:
    from gaitlab.formats import plaindata

    with plugin_code(optimizer):
        state = optimizer.state_dict()
    try:
        plaindata.encode(state)
    except TypeError as exc:
        raise bad_value(optimizer, f"a state that is not plain data from state_dict ({exc})") from None
    return state
