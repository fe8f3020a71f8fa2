"""Statistics of a validation: tolerances, per-engine aggregation over seeds, the comparison table and
rank correlation (``scipy.stats``); with three engines or more, the pairwise agreement and the outlier of each
metric. Engine-free."""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """How far two engines may differ on a metric and still agree.

    Agreement: ``|b - a| <= max(abs, rel * max(|a|, |b|))``; for boolean metrics: ``a == b``.

    Attributes:
        label, unit: for the report; abs: absolute tolerance [unit]; rel: relative tolerance [-];
        boolean: a yes / no metric (compared for equality).
    """

    label: str
    unit: str = ""
    abs: float = 0.0
    rel: float = 0.0
    boolean: bool = False

    def limit(self, a: float, b: float) -> float:
        return max(self.abs, self.rel * max(abs(a), abs(b)))

    def describe(self) -> str:
        if self.boolean:
            return "equal"
        parts = []
        if self.abs:
            parts.append(f"{self.abs:g}{(' ' + self.unit) if self.unit else ''}")
        if self.rel:
            parts.append(f"{self.rel * 100:g} %")
        return " or ".join(parts)


#: Documented tolerances of the compared metrics (docs/validation.md explains each one).
TOLERANCES: dict[str, Tolerance] = {
    "distance_m": Tolerance("forward distance", "m", abs=0.10, rel=0.15),
    "speed_mps": Tolerance("forward speed", "m/s", abs=0.01, rel=0.15),
    "lateral_m": Tolerance("lateral drift", "m", abs=0.10),
    "heading_error_deg": Tolerance("final heading error", "deg", abs=10.0),
    "straightness": Tolerance("path straightness", "", abs=0.05),
    "roll_rms_deg": Tolerance("roll RMS", "deg", abs=1.0, rel=0.3),
    "roll_max_deg": Tolerance("roll max", "deg", abs=2.0, rel=0.3),
    "pitch_rms_deg": Tolerance("pitch RMS", "deg", abs=1.0, rel=0.3),
    "pitch_max_deg": Tolerance("pitch max", "deg", abs=2.0, rel=0.3),
    "height_mean_m": Tolerance("mean body height", "m", abs=0.01),
    "height_std_m": Tolerance("body height std", "m", abs=0.003, rel=0.3),
    "duty_factor_mean": Tolerance("duty factor (mean of legs)", "", abs=0.10),
    "slip_speed_mean_mps": Tolerance("foot slip speed in contact", "m/s", abs=0.02, rel=0.3),
    "slip_share_mean": Tolerance("share of stance slipping", "", abs=0.15),
    "slip_distance_ratio": Tolerance("foot slip / distance", "", abs=0.10),
    "energy_j": Tolerance("mechanical energy", "J", rel=0.2),
    "cot": Tolerance("cost of transport", "", abs=0.1, rel=0.2),
    "flipped": Tolerance("flipped", boolean=True),
    "fell": Tolerance("fell", boolean=True),
}

#: Metrics shown for information only (no flag): key -> (label, unit).
INFO_METRICS: dict[str, tuple[str, str]] = {
    "displacement_m": ("horizontal displacement", "m"),
    "path_length_m": ("base path length (1 s samples)", "m"),
    "drift_deg": ("direction of travel", "deg"),
    "height_var_m2": ("body height variance", "m^2"),
    "min_height_m": ("lowest body height", "m"),
    "min_up_z": ("lowest up-axis z", ""),
    "power_mean_w": ("mean mechanical power", "W"),
}

#: Metrics with one value per leg (L,).
PER_LEG = ("duty_factor", "slip_speed_mps", "slip_share", "slip_distance_m")


def num(v) -> float | None:
    """A finite float, or None for None, lists, dicts and NaN / inf."""
    if v is None or isinstance(v, (list, dict)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def aggregate(episodes: list[dict]) -> tuple[dict, dict]:
    """Metrics of several episodes -> (mean per metric, std per metric).

    Booleans: any episode, and as "spread" the share of episodes; per-leg lists: element-wise mean and
    std (L,); numbers: mean and std of the finite values (None when there are none).
    """
    mean, std = {}, {}
    for key, first in episodes[0].items():
        values = [e[key] for e in episodes]
        if isinstance(first, bool):  # any episode; the "spread" is the share of episodes
            mean[key] = any(values)
            std[key] = float(np.mean(values))
        elif isinstance(first, list):
            arr = np.array(values, dtype=float)
            mean[key] = [float(x) for x in arr.mean(axis=0)]
            std[key] = [float(x) for x in arr.std(axis=0)]
        else:
            nums = [v for v in (num(x) for x in values) if v is not None]
            mean[key] = float(np.mean(nums)) if nums else None
            std[key] = float(np.std(nums)) if len(nums) > 1 else (0.0 if nums else None)
    return mean, std


def agree(tol: Tolerance, a, b) -> bool | None:
    """Whether two engines' values of one metric agree within ``tol``; None when either is undefined."""
    if tol.boolean:
        return None if a is None or b is None else bool(a) == bool(b)
    a, b = num(a), num(b)
    if a is None or b is None:
        return None
    return abs(b - a) <= tol.limit(a, b) + 1e-12


def pair_key(a: str, b: str) -> str:
    """The JSON key of the engine pair (a, b), in the order the engines were listed: ``"mujoco|drake"``."""
    return f"{a}|{b}"


def engine_pairs(engines) -> list[tuple[str, str]]:
    """Every pair of engines, in the order they were listed."""
    return list(itertools.combinations(list(engines), 2))


def find_outlier(engines, pairs: dict) -> str | None:
    """The engine that disagrees with each of the others while those all agree with one another, or None.

    Needs at least three engines with a value: with two, a disagreement does not say which one is off.
    ``pairs`` maps :func:`pair_key` to the pair's agreement (True, False or None = undefined)."""
    def ok(a, b):
        return pairs.get(pair_key(a, b), pairs.get(pair_key(b, a)))

    engines = list(engines)
    defined = [e for e in engines if any(ok(e, o) is not None for o in engines if o != e)]
    if len(defined) < 3:
        return None
    for e in defined:
        others = [o for o in defined if o != e]
        if all(ok(e, o) is False for o in others) and all(ok(a, b) is True for a, b in engine_pairs(others)):
            return e
    return None


def compare(metrics: dict[str, dict], spread: dict[str, dict] | None = None) -> list[dict]:
    """Rows of the comparison table: every compared metric's values per engine, the difference of each
    engine to the first (reference) one, the agreement of every pair of engines (``pairs``, keyed by
    :func:`pair_key`), the ``outlier`` (:func:`find_outlier`: the one engine that disagrees with all the
    others while they agree; three engines or more), the tolerance and a ``pass`` (every pair agrees) /
    ``warn`` flag (``None`` when undefined on an engine or when only one engine ran); then the
    information rows."""
    engines = list(metrics)
    ref = engines[0]
    rows = []
    for key, tol in TOLERANCES.items():
        values = {e: metrics[e].get(key) for e in engines}
        row = {"metric": key, "label": tol.label, "unit": tol.unit, "tolerance": tol.describe(),
               "values": values, "diff": {}, "pairs": {}, "outlier": None, "flag": None, "spread": None}
        for e in engines[1:]:
            if tol.boolean:
                if values[ref] is not None and values[e] is not None:
                    row["diff"][e] = None
            else:
                a, b = num(values[ref]), num(values[e])
                row["diff"][e] = None if a is None or b is None else b - a
        for a, b in engine_pairs(engines):
            row["pairs"][pair_key(a, b)] = agree(tol, values[a], values[b])
        flags = [x for x in row["pairs"].values() if x is not None]
        if flags:
            row["flag"] = "pass" if all(flags) else "warn"
        row["outlier"] = find_outlier(engines, row["pairs"])
        if spread is not None and not tol.boolean:
            s = [num(spread[e].get(key)) for e in engines]
            s = [x for x in s if x is not None]
            row["spread"] = max(s) if s else None
        rows.append(row)
    for key, (label, unit) in INFO_METRICS.items():
        values = {e: metrics[e].get(key) for e in engines}
        diff = {}
        for e in engines[1:]:
            a, b = num(values[ref]), num(values[e])
            diff[e] = None if a is None or b is None else b - a
        rows.append({"metric": key, "label": label, "unit": unit, "tolerance": "", "values": values, "diff": diff,
                     "pairs": {}, "outlier": None, "flag": None, "spread": None, "info": True})
    return rows


def spearman(a, b) -> float | None:
    """Spearman rank correlation of two equal-length sequences (ties get their mean rank, as in
    ``scipy.stats.spearmanr``); None if undefined (fewer than 2 values, different lengths, or a
    constant sequence)."""
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size != b.size or a.size < 2:
        return None
    if np.all(a == a[0]) or np.all(b == b[0]):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rho = stats.spearmanr(a, b).statistic
    rho = float(rho)
    return rho if math.isfinite(rho) else None
