"""Fidelity profiles: named sets of backend options that trade simulation accuracy for speed.

A backend declares its profiles as the class attribute ``fidelity_profiles`` (profile name -> backend
options). ``reference`` is the backend's defaults, the settings every score in the documentation and the
golden tests are measured with; ``fast`` is the fastest setting whose scores still rank gaits as
``reference`` does (benchmarks/fidelity.py measures it; docs/performance.md). A search at ``fast``
re-scores its best gaits at ``reference`` at the end (:func:`gaitlab.runs.lifecycle.start_run`), and
``gaitlab eval`` / ``validate`` score at ``reference`` unless asked otherwise. Engine-free.
"""

from __future__ import annotations

from gaitlab.api.errors import ConfigError

#: The profile every backend has: its own defaults.
REFERENCE = "reference"


def fidelity_profiles(backend_cls) -> dict[str, dict]:
    """Profile name -> backend options of ``backend_cls`` (``reference`` always present)."""
    profiles = dict(backend_cls.fidelity_profiles)
    profiles.setdefault(REFERENCE, {})
    return profiles


def resolve_fidelity(backend_cls, fidelity: str, backend_config: dict | None = None) -> dict:
    """The backend options of a run at ``fidelity``: the profile's, with the user's ``backend_config`` on top
    (an option the user set explicitly, e.g. ``--timestep``, wins over the profile).

    Raises:
        ConfigError: the backend has no profile of that name.
    """
    profiles = fidelity_profiles(backend_cls)
    if fidelity not in profiles:
        raise ConfigError(f"backend {backend_cls.name!r} has no fidelity profile "
                          f"{fidelity!r}; profiles: {', '.join(sorted(profiles))}")
    return {**profiles[fidelity], **dict(backend_config or {})}


def score_key(backend: str, fidelity: str) -> str:
    """The key of a score in a gait file's ``scores``: the backend's name for ``reference``,
    ``"<backend>@<fidelity>"`` for a score measured at another fidelity."""
    return backend if fidelity == REFERENCE else f"{backend}@{fidelity}"
