"""The run folder: config, per-generation metrics, atomic checkpoints and the best gait.

Layout::

    <run>/config.json      resolved RunConfig, versions, command line
    <run>/metrics.jsonl    one JSON line per generation, flushed and fsynced as written
    <run>/checkpoint.json  optimizer state (RNG included) after the last finished generation, as plain
                           data (:mod:`gaitlab.core.plaindata`), with its arrays in
                           ``checkpoint.<digest>.npz``; never a pickle
    <run>/best_gait.json   the best gait so far, in the gait-file format
    <run>/top_gaits.json   the k best distinct gaits so far (``gaitlab validate RUN_DIR`` reads them)
    <run>/evaluations.jsonl every evaluation, one JSON line each: generation, index, score, failure,
                           duration, params, measures (``pandas.read_json(path, lines=True)`` reads it)
    <run>/<name>.npz       artifacts an optimizer owns (a MAP-Elites map): numpy arrays, no pickle
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import json
import os
import platform
import re
import signal
import sys
from pathlib import Path
from typing import Any

from gaitlab.core import plaindata
from gaitlab.core.errors import ConfigError
from gaitlab.core.gait import write_json_atomic
from gaitlab.core.testhooks import hook_spec

CONFIG = "config.json"
METRICS = "metrics.jsonl"
CHECKPOINT = "checkpoint"  # stem: checkpoint.json + checkpoint.<digest>.npz
#: The pickle checkpoint of gaitlab before plain-data checkpoints; refused, never unpickled.
LEGACY_CHECKPOINT = "checkpoint.pkl"
BEST_GAIT = "best_gait.json"
TOP_GAITS = "top_gaits.json"
EVALUATIONS = "evaluations.jsonl"
TOP_K = 10


def versions() -> dict[str, str]:
    """Versions of gaitlab, Python and the engines that are installed (read without importing them)."""
    out = {"python": platform.python_version()}
    for dist in ("gaitlab", "numpy", "mujoco", "dm-control", "pybullet", "pluggy"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def default_run_dir(parent: str | os.PathLike, name: str) -> Path:
    """``<parent>/<UTC timestamp>_<name>``; a numeric suffix keeps it unique."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "run"
    base = Path(parent) / f"{stamp}_{safe}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


_CRASH_PASSES: dict[str, int] = {}


def _crash_test_hook(point: str) -> None:
    """For crash tests only: ``GAITLAB_TEST_CRASH=POINT[@N]`` SIGKILLs this process the N-th time
    (default 1) it passes ``POINT``: ``checkpoint`` (temp file written and synced, not yet renamed) or
    ``metrics`` (half a metrics line written and synced). Needs ``GAITLAB_TESTING=1`` too
    (:mod:`gaitlab.core.testhooks`); unset, it costs one environment lookup."""
    spec = hook_spec("GAITLAB_TEST_CRASH")
    if not spec or spec.partition("@")[0] != point:
        return
    _CRASH_PASSES[point] = _CRASH_PASSES.get(point, 0) + 1
    if _CRASH_PASSES[point] == int(spec.partition("@")[2] or 1):
        os.kill(os.getpid(), signal.SIGKILL)


def write_bytes_atomic(path: Path, data: bytes, crash_point: str = "") -> None:
    """Temp file in the same folder, fsync, rename: a reader sees the old or the new file, never half."""
    plaindata.write_bytes_atomic(path, data, (lambda _p: _crash_test_hook(crash_point)) if crash_point else None)


class RunStore:
    """Reads and writes one run folder."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    # ------------------------------------------------------------------------------ creation
    @classmethod
    def create(cls, path: str | os.PathLike, config: dict[str, Any]) -> RunStore:
        """Make a new run folder; refuses one that already holds a run (never overwrites)."""
        p = Path(path)
        if p.exists() and (not p.is_dir() or any(p.iterdir())):
            raise ConfigError(f"run folder {str(p)!r} already exists and is not empty; "
                              f"choose another --out, or continue it with 'gaitlab resume {p}'")
        store = cls(p)
        meta = {"config": config, "versions": versions(), "command": sys.argv,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        try:
            p.mkdir(parents=True, exist_ok=True)
            write_json_atomic(p / CONFIG, meta)
            (p / METRICS).touch()
        except OSError as exc:
            raise ConfigError(f"cannot create run folder {str(p)!r}: {exc.strerror or exc}") from None
        return store

    def read_config(self) -> dict[str, Any]:
        f = self.path / CONFIG
        if not self.path.is_dir():
            raise ConfigError(f"run folder {str(self.path)!r} does not exist")
        if not f.is_file():
            hint = (" (it was stopped before its first generation started; delete it and start the run again)"
                    if (self.path / f".{CONFIG}.tmp").exists() else "")
            raise ConfigError(f"{str(self.path)!r} is not a run folder (no {CONFIG}){hint}")
        try:
            config = json.loads(f.read_text(encoding="utf-8"))["config"]
        except (ValueError, KeyError, TypeError, RecursionError, OSError):
            raise ConfigError(f"{str(f)!r} is damaged") from None
        if not isinstance(config, dict):
            raise ConfigError(f"{str(f)!r} is damaged (its 'config' is not an object)")
        return config

    # ------------------------------------------------------------------------------ metrics
    def append_metrics(self, record: dict[str, Any]) -> None:
        line = json.dumps(record) + "\n"
        with open(self.path / METRICS, "a", encoding="utf-8") as f:
            if (hook_spec("GAITLAB_TEST_CRASH") or "").startswith("metrics"):  # crash tests: a torn line
                f.write(line[: len(line) // 2])
                f.flush()
                os.fsync(f.fileno())
                _crash_test_hook("metrics")
                line = line[len(line) // 2:]
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def read_metrics(self) -> list[dict[str, Any]]:
        """Every complete line of metrics.jsonl (a torn last line from a crash is ignored)."""
        f = self.path / METRICS
        if not f.exists():
            return []
        out = []
        for line in f.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                record = json.loads(line)
            except ValueError:
                break
            if not isinstance(record, dict):
                break
            out.append(record)
        return out

    def truncate_metrics(self, generations: int) -> None:
        """Keep the first ``generations`` records (those covered by the checkpoint); drops the lines of a
        generation that was running when the process died, and a torn last line."""
        records = self.read_metrics()
        if len(records) < generations:
            raise ConfigError(f"{str(self.path / METRICS)!r} holds {len(records)} generations but the checkpoint "
                              f"{generations}: the run folder is damaged")
        data = "".join(json.dumps(r) + "\n" for r in records[:generations]).encode()
        write_bytes_atomic(self.path / METRICS, data)

    # ------------------------------------------------------------------------------ evaluations
    def append_evaluations(self, generation: int, params, scores, measures, failures, duration: float,
                           measure_labels: tuple[str, ...] = ()) -> None:
        """Append one line per evaluation of a generation: (B, P) ``params``, (B,) ``scores``, (B, M)
        ``measures``, (B,) ``failures`` (``"flipped"``, ``"unstable"`` or None), ``duration`` [s].

        Written in one append and fsynced; a line torn by a kill is dropped when the run resumes."""
        import numpy as np

        params = np.asarray(params, dtype=float)
        measures = np.asarray(measures, dtype=float)
        lines = []
        for i in range(params.shape[0]):
            row = {"generation": int(generation), "index": i, "score": float(scores[i]), "failure": failures[i],
                   "duration": float(duration), "params": params[i].tolist(),
                   "measures": [None if not np.isfinite(v) else float(v) for v in measures[i]]}
            if measure_labels:
                row["measure_labels"] = list(measure_labels) if i == 0 else None
            lines.append(json.dumps(row, allow_nan=False))
        with open(self.path / EVALUATIONS, "a", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def read_evaluations(self) -> list[dict[str, Any]]:
        """Every complete line of evaluations.jsonl, in order."""
        f = self.path / EVALUATIONS
        if not f.exists():
            return []
        out = []
        for line in f.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                break
            if not isinstance(row, dict):
                break
            out.append(row)
        return out

    def truncate_evaluations(self, generations: int) -> None:
        """Keep the evaluations of the first ``generations`` generations (those the checkpoint covers)."""
        f = self.path / EVALUATIONS
        if not f.exists():
            return
        keep = []
        for line in f.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                break
            if not isinstance(row, dict) or not isinstance(row.get("generation"), int) or row["generation"] >= generations:
                break
            keep.append(line + "\n")
        write_bytes_atomic(f, "".join(keep).encode())

    # ------------------------------------------------------------------------------ artifacts
    def save_artifact(self, name: str, arrays: dict[str, Any]) -> Path:
        """Write ``<run>/<name>.npz`` atomically from a dict of numpy arrays (and JSON-able values, stored as
        a JSON string under ``__meta__``). The one call through which optimizers save what they own."""
        from gaitlab.core.artifacts import dump_npz

        target = self.path / f"{name}.npz"
        write_bytes_atomic(target, dump_npz(arrays))
        return target

    def load_artifact(self, name: str) -> dict[str, Any] | None:
        """The arrays of ``<run>/<name>.npz`` (loaded without pickle), or None if absent."""
        from gaitlab.core.artifacts import load_npz

        f = self.path / f"{name}.npz"
        return load_npz(f) if f.exists() else None

    # ------------------------------------------------------------------------------ checkpoint
    def save_checkpoint(self, state: dict[str, Any]) -> None:
        """Write ``state`` (plain data: see :mod:`gaitlab.core.plaindata`) as the run's checkpoint, atomically.

        Raises TypeError naming the offending value when the state is not plain data."""
        stem = self.path / CHECKPOINT
        if (hook_spec("GAITLAB_TEST_CRASH") or "").startswith("checkpoint"):  # crash tests
            real = plaindata.write_bytes_atomic

            def crashing(path, data, before_rename=None):
                hook = (lambda _p: _crash_test_hook("checkpoint")) if Path(path).suffix == ".json" else before_rename
                real(path, data, hook)

            plaindata.write_bytes_atomic = crashing
            try:
                plaindata.save_plain(stem, state)
            finally:
                plaindata.write_bytes_atomic = real
        else:
            plaindata.save_plain(stem, state)

    def check_no_pickle(self) -> None:
        """Refuse a folder holding a pickle checkpoint (an older gaitlab's, or planted): it is never read."""
        if (self.path / LEGACY_CHECKPOINT).exists():
            raise ConfigError(f"{str(self.path / LEGACY_CHECKPOINT)!r} is a pickle checkpoint (from gaitlab before "
                              f"plain-data checkpoints, or planted); it is not loaded, since unpickling can run code: "
                              f"start the run again")

    def load_checkpoint(self) -> dict[str, Any] | None:
        """The last checkpoint (a dict holding ``"optimizer"``), or None before the first generation ended.

        Reads plain data only (JSON, and arrays with ``allow_pickle=False``); a ``checkpoint.pkl`` is
        refused with ConfigError and never opened."""
        self.check_no_pickle()
        stem = self.path / CHECKPOINT
        if not plaindata.exists_plain(stem):
            return None
        try:
            state = plaindata.load_plain(stem)
        except plaindata.PlainDataError as exc:
            raise ConfigError(f"checkpoint damaged: {exc}") from None
        if not isinstance(state, dict) or not isinstance(state.get("optimizer"), dict):
            raise ConfigError(f"checkpoint {str(stem) + '.json'!r} is damaged (no optimizer state)")
        return state

    # ------------------------------------------------------------------------------ best gait
    def save_best(self, gait) -> None:
        gait.save(self.path / BEST_GAIT)

    # ------------------------------------------------------------------------------ top gaits
    def read_top_gaits(self) -> list[dict[str, Any]]:
        """The gait-file dicts of ``top_gaits.json``, best first ([] if the run has none)."""
        f = self.path / TOP_GAITS
        if not f.is_file():
            return []
        try:
            return list(json.loads(f.read_text(encoding="utf-8"))["gaits"])
        except (json.JSONDecodeError, KeyError, TypeError):
            raise ConfigError(f"{str(f)!r} is damaged") from None

    def update_top_gaits(self, params, scores, cfg, defects: list, generation: int, duration: float | None = None,
                         k: int = TOP_K) -> None:
        """Merge a generation's (B, P) ``params`` and (B,) ``scores`` into the k best distinct gaits.

        ``cfg`` is the run's RunConfig (controller, robot, backend, ...); ``defects`` the defect specs;
        ``duration`` the episode length the scores were measured on (default ``cfg.duration``; it
        varies when the optimizer jitters t_max), kept as each gait's ``duration``.
        Non-finite scores are skipped; a parameter vector already kept (a resumed generation, an elite
        carried over) keeps its best score, so the list holds k different gaits.
        """
        import numpy as np

        from gaitlab.core.gait import Gait

        kept = self.read_top_gaits()
        seen = {tuple(g["params"]): g for g in kept}
        for p, s in zip(np.asarray(params, dtype=float), np.asarray(scores, dtype=float)):
            if not np.isfinite(s):
                continue
            key = tuple(float(x) for x in p)
            if key in seen and seen[key]["scores"].get(cfg.backend, -np.inf) >= s:
                continue
            gait = Gait(controller=cfg.controller, params=p, controller_config=cfg.controller_config,
                        robot=cfg.robot, defects=list(defects),
                        duration=float(cfg.duration if duration is None else duration), control_dt=cfg.control_dt,
                        scores={cfg.backend: float(s)},
                        source={"run": str(self.path), "optimizer": cfg.optimizer, "seed": cfg.seed,
                                "generation": int(generation)}).to_json()
            seen[key] = gait
        best = sorted(seen.values(), key=lambda g: -g["scores"][cfg.backend])[:k]
        write_json_atomic(self.path / TOP_GAITS, {"schema": "gaitlab.top_gaits/1", "k": k, "gaits": best})
