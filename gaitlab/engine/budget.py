"""Resource budgets: the memory and time of a batch, estimated before anything is allocated.

Before a run builds its simulator, :func:`plan_batch` estimates what one generation's batch needs from
numbers alone (population size B, parameters P, control steps T, joints J, legs L and the backend's
declared :class:`RolloutCost`), and refuses, with one line naming the estimate and the option to
change, a batch that cannot fit the memory budget (``--max-memory``, ``RunConfig.max_memory``) or that
would take longer than the time budget (``--max-batch-time``, ``RunConfig.max_batch_time``).

A batch that fits only in parts is evaluated in chunks of episodes (:class:`BatchPlan`), each chunk's
Rollouts dropped once its scores and measures are computed, so the memory stays bounded whatever the
population. Episodes are independent, so chunked scores are bit-identical to unchunked ones.

The memory model, per batch of B episodes cut into chunks of c (bytes, float64 = 8 bytes)::

    B * population_bytes(P)                    parameters, scores, measures, the evaluation records
    + c * episode_bytes(T, J, L)               targets and Rollouts at the control rate (3 Rollouts
                                               and 4 target arrays at the peak: parts, join, fitness)
    + min(c, in_flight) * working_bytes        the backend's physics-rate buffers of the episodes
                                               in flight (MuJoCo: state and sensors of every step)

and, when the caller keeps the batch's Rollout, B * rollout_bytes on top. Estimates err on the high
side; they are not a measurement (docs/reliability.md). Engine-free.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

from gaitlab.api.errors import ConfigError
from gaitlab.api.types import RolloutCost

#: Default memory budget of a batch [bytes] (``--max-memory 4GB``).
DEFAULT_MAX_MEMORY = 4e9
#: Default time budget of a batch (one generation) [s] (``--max-batch-time 1h``).
DEFAULT_MAX_BATCH_TIME = 3600.0

_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9, "t": 1e12, "tb": 1e12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}
_TIMES = {"": 1, "s": 1, "sec": 1, "min": 60, "m": 60, "h": 3600, "hr": 3600, "d": 86400}


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class BudgetError(ConfigError):
    """A batch that does not fit the memory or time budget (one line, exit status 2)."""


def rollout_bytes(control_steps: int, n_joints: int, n_legs: int) -> int:
    """Bytes of one episode's :class:`~gaitlab.api.types.Rollout`: T samples of base pose (7), joint
    positions, speeds and torques (3 J), foot positions and velocities (6 L) as float64 and foot
    contacts (L) as bool."""
    return control_steps * ((7 + 3 * n_joints + 6 * n_legs) * 8 + n_legs) + 64


def episode_bytes(control_steps: int, n_joints: int, n_legs: int) -> int:
    """Peak bytes one episode holds at the control rate while its chunk is scored: three Rollouts
    (the engine's parts, their join, the fitness' temporaries) and four (T, J) target arrays (the
    controller's output, its clip, the defects' edits)."""
    return 3 * rollout_bytes(control_steps, n_joints, n_legs) + 4 * control_steps * n_joints * 8


def population_bytes(n_params: int) -> int:
    """Bytes per episode that a batch holds whole: parameter vectors (the optimizer's, the asked copy,
    the clip, the pending ask, ~6 float64 copies), scores, measures, and the episode's line of
    ``evaluations.jsonl`` (~40 characters per parameter, built for the whole generation)."""
    return n_params * (6 * 8 + 40) + 256


def _parse_quantity(text: str | float | int, units: dict[str, float], where: str, what: str) -> float:
    """A positive number, optionally followed by one of ``units`` (a multiplier each); ConfigError otherwise."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        m = re.fullmatch(r"\s*([0-9.]+(?:e[+-]?[0-9]+)?)\s*([a-z]*)\s*", str(text).lower())
        try:
            value = float(m.group(1)) * units[m.group(2)] if m else math.nan
        except (ValueError, KeyError):
            value = math.nan
        if math.isnan(value):
            raise ConfigError(f"{where}: expected {what}, got {str(text)!r}")
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{where}: must be positive and finite, got {text!r}")
    return value


def parse_bytes(text: str | float | int, where: str = "--max-memory") -> float:
    """``"4GB"``, ``"512MiB"``, ``"1.5e9"`` or a number -> bytes; ConfigError if not a positive size."""
    return _parse_quantity(text, _UNITS, where, "a size such as 4GB, 512MB or 1.5e9 (bytes)")


def parse_seconds(text: str | float | int, where: str = "--max-batch-time") -> float:
    """``"1h"``, ``"30min"``, ``"90s"`` or a number of seconds -> seconds; ConfigError if not positive."""
    return _parse_quantity(text, _TIMES, where, "a duration such as 1h, 30min or 90s")


def format_bytes(n: float) -> str:
    """``4e9`` -> ``"4 GB"`` (decimal units, 2 significant digits at least)."""
    for unit, size in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def format_seconds(s: float) -> str:
    """``5400`` -> ``"1.5 h"``."""
    for unit, size in (("years", 365 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if s >= size:
            return f"{s / size:.3g} {unit}"
    return f"{s:.3g} s"


@dataclass(frozen=True)
class BatchPlan:
    """How a batch of ``batch`` episodes is evaluated within the budget.

    Attributes:
        batch: B, episodes in the batch; chunk: episodes evaluated at once (<= B).
        memory: estimated peak memory with chunks of ``chunk`` [bytes].
        seconds: estimated wall time of the whole batch [s].
    """

    batch: int
    chunk: int
    memory: float
    seconds: float

    @property
    def n_chunks(self) -> int:
        return -(-self.batch // self.chunk)

    def slices(self) -> list[slice]:
        """The chunks, as contiguous slices of the batch in order."""
        return [slice(i, min(i + self.chunk, self.batch)) for i in range(0, self.batch, self.chunk)]


def plan_batch(batch: int, n_params: int, control_steps: int, n_joints: int, n_legs: int, cost: RolloutCost, *,
               max_memory: float = DEFAULT_MAX_MEMORY, max_seconds: float | None = None, lanes: int = 1,
               cores: int | None = None, keep_rollout: bool = False, duration: float | None = None,
               timestep: float | None = None) -> BatchPlan:
    """The chunking of a batch that fits ``max_memory``; BudgetError (one line) when none does, or when the
    batch would take longer than ``max_seconds``.

    Args:
        batch: B episodes; n_params: P; control_steps: T; n_joints: J; n_legs: L.
        cost: the backend's :class:`RolloutCost` of one episode.
        max_memory: memory budget [bytes]; max_seconds: time budget of the batch [s] (None: no limit).
        lanes: worker processes that each run their own rollout calls (remote executors), else 1.
        cores: cores available (default: this machine's).
        keep_rollout: the caller keeps the whole batch's Rollout (it is not dropped chunk by chunk).
        duration, timestep: the episode length [s] and physics step [s], only to word the message.
    """
    if cores is None:

        cores = available_cores()
    batch = int(batch)
    whole = batch * population_bytes(n_params)
    if keep_rollout:
        whole += batch * rollout_bytes(control_steps, n_joints, n_legs)
    per = episode_bytes(control_steps, n_joints, n_legs)
    in_flight = max(1, int(cost.in_flight)) * max(1, int(lanes))
    hint = "raise --max-memory (RunConfig.max_memory)"

    def need(c: int) -> float:
        return whole + c * per + min(c, in_flight) * cost.working_bytes

    one = need(1)
    if one > max_memory:
        if whole > max_memory / 2 and batch > 1:
            raise BudgetError(
                f"a batch of {batch} episodes needs about {format_bytes(one)} of memory (its parameters, scores "
                f"and records alone {format_bytes(whole)}), more than the budget of {format_bytes(max_memory)}: "
                f"{hint} or use a smaller population")
        what = f"one episode of {duration:g} s" if duration is not None else "one episode"
        steps = f"{cost.physics_steps} physics steps" + (f" of {timestep:g} s" if timestep else "")
        raise BudgetError(
            f"{what} ({steps}) needs about {format_bytes(one - whole)} of memory, more than the budget of "
            f"{format_bytes(max_memory)}: {hint}, or shorten the episode (--duration) or coarsen the timestep "
            f"(--timestep)")
    room = max_memory - whole
    if per * batch + min(batch, in_flight) * cost.working_bytes <= room:
        chunk = batch
    else:  # largest c with need(c) <= max_memory (need is increasing in c)
        lo, hi = 1, batch
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if need(mid) <= max_memory:
                lo = mid
            else:
                hi = mid - 1
        chunk = lo
    parallel = max(1, min(cores, max(1, int(lanes)) * max(1, int(cost.parallel))))
    steps = float(batch) * cost.physics_steps
    seconds = steps / (cost.steps_per_second * parallel)
    if max_seconds is not None and seconds > max_seconds:
        raise BudgetError(
            f"a batch of {batch} episodes ({steps:.3g} physics steps at about {cost.steps_per_second:.3g} steps/s "
            f"on {parallel} core{'s' if parallel != 1 else ''}) needs about {format_seconds(seconds)}, more than the "
            f"budget of {format_seconds(max_seconds)}: raise --max-batch-time (RunConfig.max_batch_time), or use a "
            f"smaller population or shorter episodes")
    return BatchPlan(batch=batch, chunk=chunk, memory=need(chunk), seconds=seconds)
