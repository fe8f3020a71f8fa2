"""Measures by name: specs parsed, built through the registry, computed per batch into (B, M_total)."""

from __future__ import annotations

import numpy as np

from gaitlab.api.measures import Measure
from gaitlab.api.types import Rollout


def parse_measure(spec) -> tuple[str, dict]:
    """A measure spec (``"name"``, ``"name:k=v,..."`` or ``{"name": ..., **options}``) -> (name, options)."""
    from gaitlab.api.errors import ConfigError
    from gaitlab.engine.damage import parse_defect  # the same NAME:k=v syntax as defects

    if isinstance(spec, dict):
        if not isinstance(spec.get("name"), str):
            raise ConfigError(f"measure {spec!r}: expected an object with a 'name'")
        opts = dict(spec)
    else:
        opts = parse_defect(spec)
    return opts.pop("name"), opts


def build_measures(registry, specs, robot) -> list[Measure]:
    """The measures of ``specs`` (see :func:`parse_measure`) for ``robot``, in order."""
    out = []
    for spec in specs:
        name, options = parse_measure(spec)
        out.append(registry.get("measure", name)(robot, options))
    return out


def compute_measures(measures: list[Measure], rollout: Rollout) -> np.ndarray:
    """(B, M_total) values of every measure, concatenated in order; (B, 0) for none.

    Raises PluginError naming the measure when one returns the wrong shape or non-finite values for a
    stable episode (diverged episodes get NaN rows, as their Rollouts are unreliable).
    """
    from gaitlab.api.faults import bad_value, plugin_code

    b = rollout.batch_size
    cols = []
    for m in measures:
        with plugin_code(m):  # an exception in a measure is reported as that plugin's fault
            vals = np.asarray(m(rollout), dtype=float)
        if vals.shape != (b, m.size):
            raise bad_value(m, f"shape {vals.shape}, expected {(b, m.size)}")
        vals = np.where(rollout.unstable[:, None], np.nan, vals)
        if not np.all(np.isfinite(vals[~rollout.unstable])):
            raise bad_value(m, "non-finite values for a stable episode")
        cols.append(vals)
    return np.concatenate(cols, axis=1) if cols else np.zeros((b, 0))
