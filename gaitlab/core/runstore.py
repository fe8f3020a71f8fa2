"""The run folder: config, per-generation metrics, atomic checkpoints and the best gait.

Layout::

    <run>/config.json      resolved RunConfig, versions, command line
    <run>/metrics.jsonl    one JSON line per generation, flushed and fsynced as written
    <run>/checkpoint.pkl   optimizer state (RNG included) after the last finished generation
    <run>/best_gait.json   the best gait so far, in the gait-file format
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import json
import os
import pickle
import platform
import re
import sys
from pathlib import Path
from typing import Any

from gaitlab.core.errors import ConfigError
from gaitlab.core.gait import write_json_atomic

CONFIG = "config.json"
METRICS = "metrics.jsonl"
CHECKPOINT = "checkpoint.pkl"
BEST_GAIT = "best_gait.json"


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


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Temp file in the same folder, fsync, rename: a reader sees the old or the new file, never half."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:  # make the rename durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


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
        p.mkdir(parents=True, exist_ok=True)
        store = cls(p)
        meta = {"config": config, "versions": versions(), "command": sys.argv,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        write_json_atomic(p / CONFIG, meta)
        (p / METRICS).touch()
        return store

    def read_config(self) -> dict[str, Any]:
        f = self.path / CONFIG
        if not f.is_file():
            raise ConfigError(f"{str(self.path)!r} is not a run folder (no {CONFIG})")
        try:
            return json.loads(f.read_text())["config"]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise ConfigError(f"{str(f)!r} is damaged") from None

    # ------------------------------------------------------------------------------ metrics
    def append_metrics(self, record: dict[str, Any]) -> None:
        with open(self.path / METRICS, "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def read_metrics(self) -> list[dict[str, Any]]:
        """Every complete line of metrics.jsonl (a torn last line from a crash is ignored)."""
        f = self.path / METRICS
        if not f.exists():
            return []
        out = []
        for line in f.read_text(encoding="utf-8").splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                break
        return out

    def truncate_metrics(self, generations: int) -> None:
        """Keep the first ``generations`` records (those covered by the checkpoint)."""
        records = self.read_metrics()[:generations]
        data = "".join(json.dumps(r) + "\n" for r in records).encode()
        write_bytes_atomic(self.path / METRICS, data)

    # ------------------------------------------------------------------------------ checkpoint
    def save_checkpoint(self, state: dict[str, Any]) -> None:
        write_bytes_atomic(self.path / CHECKPOINT, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))

    def load_checkpoint(self) -> dict[str, Any] | None:
        f = self.path / CHECKPOINT
        if not f.exists():
            return None
        try:
            return pickle.loads(f.read_bytes())
        except Exception:
            raise ConfigError(f"checkpoint {str(f)!r} is damaged") from None

    # ------------------------------------------------------------------------------ best gait
    def save_best(self, gait) -> None:
        gait.save(self.path / BEST_GAIT)
