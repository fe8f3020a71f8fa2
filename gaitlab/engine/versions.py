"""Engine versions: which are installed, and whether they are the ones a map or a table was made with.

Read from the installed distributions' metadata (``importlib.metadata``): no engine is imported. A record
is a plain dict ``{distribution: version}`` (what a map's ``__meta__`` or a bench summary keeps under
``versions``); :func:`version_warning` turns a difference into one line.
"""

from __future__ import annotations

import importlib.metadata

#: The distributions whose version changes a simulated number: the engines and numpy.
ENGINES = ("mujoco", "dm-control", "pybullet", "drake", "numpy")

#: The distributions each built-in backend's scores depend on (numpy besides).
BACKEND_DISTS = {"mujoco": ("mujoco", "dm-control"), "pybullet": ("pybullet",), "drake": ("drake",)}


def scoring_dists(engines) -> tuple[str, ...]:
    """The distributions of :data:`ENGINES` that scores made on ``engines`` (backend names, e.g. a map's
    ``BehaviourMap.engines``) depend on: theirs and numpy's; an engine gaitlab does not know adds every engine."""
    out = []
    for e in engines:
        out.extend(BACKEND_DISTS.get(e.split("@")[0].strip(), ENGINES))
    return tuple(d for d in ENGINES if d in out or d == "numpy")


def _norm(name: str) -> str:
    return name.lower().replace("_", "-")


def engine_versions(dists: tuple[str, ...] = ENGINES) -> dict[str, str]:
    """``{distribution: version}`` of those of ``dists`` that are installed."""
    out = {}
    for dist in dists:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def version_differences(recorded: dict | None, installed: dict | None = None,
                        dists: tuple[str, ...] = ENGINES) -> dict[str, tuple[str, str | None]]:
    """``{distribution: (recorded, installed or None)}`` for each of ``dists`` that ``recorded`` names with
    another version than the installed one (None: not installed). Distributions ``recorded`` does not name
    are not compared; an empty or missing record gives ``{}``."""
    if not recorded:
        return {}
    rec = {_norm(k): str(v) for k, v in recorded.items()}
    have = {_norm(k): str(v) for k, v in (engine_versions(dists) if installed is None else installed).items()}
    return {d: (rec[_norm(d)], have.get(_norm(d))) for d in dists
            if _norm(d) in rec and rec[_norm(d)] != have.get(_norm(d))}


def version_warning(recorded: dict | None, what: str, installed: dict | None = None,
                    dists: tuple[str, ...] = ENGINES) -> str | None:
    """One line saying how the installed engines differ from those ``what`` (e.g. ``"map hexapod-sincos-duty"``)
    was made with, or None where they agree or ``recorded`` holds no versions (nothing to compare)."""
    diff = version_differences(recorded, installed, dists)
    if not diff:
        return None
    parts = ", ".join(f"{d} {r} (installed: {i or 'none'})" for d, (r, i) in diff.items())
    return (f"warning: {what} was made with {parts}; scores may differ from the published ones "
            "(pip install -c constraints.txt to match)")


__all__ = ["BACKEND_DISTS", "ENGINES", "engine_versions", "scoring_dists", "version_differences", "version_warning"]
