"""The run folder: config, per-generation metrics, atomic checkpoints and the best gait.

Layout::

    <run>/config.json      the RunConfig as given (with its checksum), the options its plugins resolved
                           (``resolved``: :mod:`gaitlab.runs.resolved`), versions, command line
    <run>/metrics.jsonl    one JSON line per generation, flushed and fsynced as written
    <run>/checkpoint.json  optimizer state (RNG included) after the last finished generation, as plain
                           data (:mod:`gaitlab.formats.plaindata`), with its arrays in
                           ``checkpoint.<digest>.npz``; never a pickle
    <run>/best_gait.json   the best gait so far, in the gait-file format
    <run>/top_gaits.json   the k best distinct gaits so far (``gaitlab validate RUN_DIR`` reads them)
    <run>/evaluations.jsonl every evaluation, one JSON line each: generation, index, score, failure,
                           duration, params, measures (``pandas.read_json(path, lines=True)`` reads it)
    <run>/<name>.npz       artifacts an optimizer owns (a MAP-Elites map): numpy arrays, no pickle
    <run>/status.json      written when the run ends: ``{"state": "complete" | "failed", ...}``
    <run>/run.lock         held (``fcntl.flock``) by the process that runs or resumes the folder

A run folder is used by one process at a time: :meth:`RunStore.lock` takes an exclusive, non-blocking
lock on ``run.lock`` (released by the kernel when the process ends, even when killed), and a second
``run`` / ``resume`` of the folder is refused. :func:`list_runs` reads a folder of runs without locking.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
import platform
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gaitlab.api.errors import ConfigError
from gaitlab.formats import plaindata
from gaitlab.formats.atomic import append_durable
from gaitlab.formats.gait import write_json_atomic

CONFIG = "config.json"
METRICS = "metrics.jsonl"
CHECKPOINT = "checkpoint"  # stem: checkpoint.json + checkpoint.<digest>.npz
#: The pickle checkpoint of gaitlab before plain-data checkpoints; refused, never unpickled.
LEGACY_CHECKPOINT = "checkpoint.pkl"
BEST_GAIT = "best_gait.json"
TOP_GAITS = "top_gaits.json"
EVALUATIONS = "evaluations.jsonl"
STATUS = "status.json"
LOCK = "run.lock"
#: Longest label kept in a default run folder name [characters] (file systems allow 255 bytes).
MAX_LABEL = 80
TOP_K = 10
#: The ``schema`` of ``top_gaits.json``.
TOP_GAITS_SCHEMA = "gaitlab.top_gaits/1"


def versions() -> dict[str, str]:
    """Versions of gaitlab, Python and the engines that are installed (read without importing them)."""
    from gaitlab.engine.versions import engine_versions

    return {"python": platform.python_version(),
            **engine_versions(("gaitlab", "numpy", "mujoco", "dm-control", "pybullet", "drake", "pluggy"))}


def config_digest(config: dict[str, Any]) -> str:
    """SHA-256 of a run config's canonical JSON (``config.json`` holds it as ``config_sha256``)."""
    import hashlib

    return hashlib.sha256(json.dumps(config, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _run_dir_base(parent: str | os.PathLike, name: str) -> Path:
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.")[:MAX_LABEL].strip("-.") or "run"
    return Path(parent) / f"{stamp}_{safe}"


def default_run_dir(parent: str | os.PathLike, name: str) -> Path:
    """``<parent>/<UTC timestamp>_<name>`` (name cut to :data:`MAX_LABEL`); a numeric suffix keeps it unique.

    Only a suggestion: two processes may get the same answer. :meth:`RunStore.create_unique` makes the
    folder atomically instead."""
    base = _run_dir_base(parent, name)
    path, k = base, 1
    try:
        while path.exists():
            k += 1
            path = base.with_name(f"{base.name}-{k}")
    except OSError as exc:
        raise ConfigError(f"cannot use runs folder {str(parent)!r}: {exc.strerror or exc}") from None
    return path


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Temp file in the same folder, fsync, rename: a reader sees the old or the new file, never half."""
    plaindata.write_bytes_atomic(path, data)


def _read_jsonl(path: Path) -> list[tuple[str, dict[str, Any]]]:
    """(line, object) of each complete JSON-object line of ``path``, up to the first that is not one (a line torn
    by a kill); [] when the file does not exist."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            break
        if not isinstance(record, dict):
            break
        out.append((line, record))
    return out


class RunStore:
    """Reads and writes one run folder."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._lock_fd: int | None = None
        self._created = False  # this store made the folder (remove() may delete it)
        self._top: dict[tuple, dict] | None = None  # top_gaits.json's gaits by params, once read
        self._top_key: str | None = None

    # ------------------------------------------------------------------------------ creation
    @classmethod
    def create(cls, path: str | os.PathLike, config: dict[str, Any], resolved: dict[str, Any] | None = None) -> RunStore:
        """Make a new run folder at ``path`` and lock it; refuses one that already holds a run (never
        overwrites) or that another process is creating. ``resolved``: the options the run's plugins resolved
        (:func:`gaitlab.runs.resolved.resolved_options`), recorded next to the config, outside its checksum."""
        p = Path(path)
        store = cls(p)
        try:
            if p.exists() and (not p.is_dir() or any(f.name != LOCK for f in p.iterdir())):
                raise ConfigError(f"run folder {str(p)!r} already exists and is not empty; "
                                  f"choose another --out, or continue it with 'gaitlab resume {p}'")
            store._created = not p.exists()
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create run folder {str(p)!r}: {exc.strerror or exc}") from None
        store.lock()
        if any(f.name != LOCK for f in p.iterdir()):  # another process got there between the check and the lock
            store.close()
            raise ConfigError(f"run folder {str(p)!r} already exists and is not empty; choose another --out")
        store._write_new(config, resolved)
        return store

    @classmethod
    def create_unique(cls, parent: str | os.PathLike, name: str, config: dict[str, Any],
                      resolved: dict[str, Any] | None = None) -> RunStore:
        """Make and lock a new folder ``<parent>/<UTC timestamp>_<name>[-k]``; the ``mkdir`` that succeeds
        decides, so runs started in the same second (in any processes) get distinct folders."""
        base = _run_dir_base(parent, name)
        for k in range(1, 10_000):
            p = base if k == 1 else base.with_name(f"{base.name}-{k}")
            try:
                p.parent.mkdir(parents=True, exist_ok=True)
                p.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise ConfigError(f"cannot create run folder {str(p)!r}: {exc.strerror or exc}") from None
            store = cls(p)
            store._created = True
            store.lock()
            store._write_new(config, resolved)
            return store
        raise ConfigError(f"cannot create a run folder {str(base)!r}: too many with that name")

    def _write_new(self, config: dict[str, Any], resolved: dict[str, Any] | None = None) -> None:
        meta = {"config": config, "config_sha256": config_digest(config), "versions": versions(), "command": sys.argv,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        if resolved is not None:
            meta["resolved"] = resolved
        try:
            write_json_atomic(self.path / CONFIG, meta)
            (self.path / METRICS).touch()
        except OSError as exc:
            self.remove()
            raise ConfigError(f"cannot create run folder {str(self.path)!r}: {exc.strerror or exc}") from None

    def rewrite_config(self, config: dict[str, Any]) -> None:
        """Replace the run's config (``resume --generations``), with its checksum; the rest of config.json is
        kept. Call with the lock held."""
        meta = json.loads((self.path / CONFIG).read_text(encoding="utf-8"))
        meta.update(config=config, config_sha256=config_digest(config))
        write_json_atomic(self.path / CONFIG, meta)

    # ------------------------------------------------------------------------------ lock, status
    def lock(self) -> None:
        """Take the folder's lock (exclusive, non-blocking); ConfigError when another process holds it."""
        if self._lock_fd is not None:
            return
        try:
            fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError(f"cannot lock run folder {str(self.path)!r}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:  # only readers (a report) hold it shared?
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                readers = True
            except OSError:
                readers = False
            pid = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            if readers:
                raise ConfigError(f"run folder {str(self.path)!r} is being read by another gaitlab process (a "
                                  f"report); wait for it to end") from None
            raise ConfigError(f"run folder {str(self.path)!r} is in use by another gaitlab process (pid {pid}); "
                              f"wait for it to end") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd
        for stale in self.path.glob(".*.tmp"):  # temp files of a writer that was killed (none can be writing now)
            stale.unlink(missing_ok=True)

    @contextlib.contextmanager
    def reading(self, what: str = "read it"):
        """Hold the folder's lock shared while a command reads it (``gaitlab report``): several readers at once,
        but none while a run or resume holds it (ConfigError naming the holder's pid), and no resume while one
        reads. A folder whose lock file cannot be made (missing, read-only) is read without it."""
        if self._lock_fd is not None:  # this process runs the folder
            yield self
            return
        fd = None
        if (self.path / CONFIG).is_file():
            try:
                fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError:
                pass
        try:
            if fd is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                except OSError:
                    pid = os.read(fd, 32).decode(errors="replace").strip() or "?"
                    raise ConfigError(f"run folder {str(self.path)!r} is in use by a running gaitlab process (pid "
                                      f"{pid}); {what} once it ends") from None
            yield self
        finally:
            if fd is not None:
                os.close(fd)

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def is_locked(self) -> bool:
        """True while another process holds the folder's lock (a run or resume in progress)."""
        if self._lock_fd is not None:
            return False
        try:
            fd = os.open(self.path / LOCK, os.O_RDONLY)
        except OSError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return True
        finally:
            os.close(fd)
        return False

    def remove(self) -> None:
        """Delete what this run wrote (the folder itself if this store made it): for a run that failed
        before its first generation, so that no folder is left that ``resume`` cannot continue."""
        if self._created:
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            for f in self.path.iterdir():
                if f.is_file() or f.is_symlink():
                    f.unlink(missing_ok=True)
        self.close()

    def write_status(self, state: str, **fields: Any) -> None:
        """Record how the run ended: ``complete`` (with the stop reason) or ``failed`` (with the error)."""
        write_json_atomic(self.path / STATUS, {"state": state, **fields,
                                               "time": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")})

    def clear_status(self) -> None:
        (self.path / STATUS).unlink(missing_ok=True)

    def read_status(self) -> dict[str, Any]:
        try:
            status = json.loads((self.path / STATUS).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return status if isinstance(status, dict) else {}

    def read_config(self) -> dict[str, Any]:
        f = self.path / CONFIG
        if not self.path.is_dir():
            raise ConfigError(f"run folder {str(self.path)!r} does not exist")
        if not f.is_file():
            hint = (" (it was stopped before its first generation started; delete it and start the run again)"
                    if any(self.path.glob(f".{CONFIG}.*tmp")) else "")
            raise ConfigError(f"{str(self.path)!r} is not a run folder (no {CONFIG}){hint}")
        try:
            meta = json.loads(f.read_text(encoding="utf-8"))
            config = meta["config"]
        except (ValueError, KeyError, TypeError, RecursionError, OSError):
            raise ConfigError(f"{str(f)!r} is damaged") from None
        if not isinstance(config, dict):
            raise ConfigError(f"{str(f)!r} is damaged (its 'config' is not an object)")
        if "config_sha256" in meta:  # (run folders of gaitlab before checksums have none)
            try:
                same = meta["config_sha256"] == config_digest(config)
            except (TypeError, ValueError, RecursionError):
                same = False
            if not same:
                raise ConfigError(f"{str(f)!r} is damaged or was edited (the checksum of its config differs): a run "
                                  f"continues with the config it started with ('gaitlab resume --generations N' "
                                  f"extends it; 'gaitlab run --config {f}' starts a new one)")
        return config

    def read_record(self) -> dict[str, Any]:
        """The whole of ``config.json`` (the config checked as :meth:`read_config` does, ``versions``,
        ``resolved`` where recorded, ...)."""
        self.read_config()
        return json.loads((self.path / CONFIG).read_text(encoding="utf-8"))

    # ------------------------------------------------------------------------------ metrics
    def append_metrics(self, record: dict[str, Any]) -> None:
        """Append one generation's line, fsynced; StorageError (one line) when the disk is full."""
        append_durable(self.path / METRICS, json.dumps(record) + "\n")

    def read_metrics(self) -> list[dict[str, Any]]:
        """Every complete line of metrics.jsonl (a torn last line from a crash is ignored)."""
        return [record for _, record in _read_jsonl(self.path / METRICS)]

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
                           measure_labels: tuple[str, ...] = (), variant_scores: dict | None = None) -> None:
        """Append one line per evaluation of a generation: (B, P) ``params``, (B,) ``scores``, (B, M)
        ``measures``, (B,) ``failures`` (``"flipped"``, ``"unstable"`` or None), ``duration`` [s];
        ``variant_scores`` (a multi-variant run's (B,) scores per engine / draw) as each line's ``scores``.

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
            if variant_scores:
                row["scores"] = {k: float(v[i]) for k, v in variant_scores.items()}
            lines.append(json.dumps(row, allow_nan=False))
        append_durable(self.path / EVALUATIONS, "\n".join(lines) + "\n")

    def read_evaluations(self) -> list[dict[str, Any]]:
        """Every complete line of evaluations.jsonl, in order."""
        return [row for _, row in _read_jsonl(self.path / EVALUATIONS)]

    def check_records(self, generations: int, backend: str) -> None:
        """ConfigError (one line) unless the records a resume keeps are whole: ``metrics.jsonl`` holds at least
        ``generations`` lines, ``evaluations.jsonl`` (if any) those generations' evaluations, ``top_gaits.json``
        (if any) gaits with params and a score under ``backend`` (the search's score key, e.g. ``mujoco@fast``). Reads only; resume calls it before building
        anything, and truncates the files once the checkpoint has loaded."""
        records = self.read_metrics()
        if len(records) < generations:
            raise ConfigError(f"{str(self.path / METRICS)!r} holds {len(records)} generations but the checkpoint "
                              f"{generations}: the run folder is damaged")
        self._evaluations_to_keep(generations)
        self._top_gaits(backend)

    def _evaluations_to_keep(self, generations: int) -> list[str] | None:
        f = self.path / EVALUATIONS
        if not f.exists():
            return None
        keep, covered = [], set()
        for line, row in _read_jsonl(f):
            g = row.get("generation")
            if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g < generations:
                break
            covered.add(g)
            keep.append(line + "\n")
        if covered != set(range(generations)):
            raise ConfigError(f"{str(f)!r} is damaged: it holds complete evaluations of {len(covered)} of the "
                              f"{generations} generations the checkpoint covers")
        return keep

    def truncate_evaluations(self, generations: int) -> None:
        """Keep the evaluations of the first ``generations`` generations (those the checkpoint covers); drops
        those of a generation that was running when the process died, and a torn last line. ConfigError when
        the lines the checkpoint covers are not all there (the file is damaged)."""
        keep = self._evaluations_to_keep(generations)
        if keep is not None:
            write_bytes_atomic(self.path / EVALUATIONS, "".join(keep).encode())

    # ------------------------------------------------------------------------------ artifacts
    def save_artifact(self, name: str, arrays: dict[str, Any]) -> Path:
        """Write ``<run>/<name>.npz`` atomically from a dict of numpy arrays (and JSON-able values, stored as
        a JSON string under ``__meta__``). The one call through which optimizers save what they own."""
        from gaitlab.formats.artifacts import dump_npz

        target = self.path / f"{name}.npz"
        write_bytes_atomic(target, dump_npz(arrays))
        return target

    def load_artifact(self, name: str) -> dict[str, Any] | None:
        """The arrays of ``<run>/<name>.npz`` (loaded without pickle), or None if absent."""
        from gaitlab.formats.artifacts import load_npz

        f = self.path / f"{name}.npz"
        return load_npz(f) if f.exists() else None

    # ------------------------------------------------------------------------------ checkpoint
    def save_checkpoint(self, state: dict[str, Any]) -> None:
        """Write ``state`` (plain data: see :mod:`gaitlab.formats.plaindata`) as the run's checkpoint, atomically.

        Raises TypeError naming the offending value when the state is not plain data."""
        plaindata.save_plain(self.path / CHECKPOINT, state)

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
        except (ValueError, KeyError, TypeError, RecursionError, OSError):
            raise ConfigError(f"{str(f)!r} is damaged") from None

    def _top_gaits(self, backend: str) -> dict[tuple, dict]:
        """The kept gaits by their parameter vector; ConfigError if ``top_gaits.json`` is damaged."""
        kept = self.read_top_gaits()
        try:
            seen = {tuple(float(x) for x in g["params"]): g for g in kept}
            for g in kept:
                float(g["scores"][backend])
        except (TypeError, KeyError, ValueError, AttributeError, OverflowError):
            raise ConfigError(f"{str(self.path / TOP_GAITS)!r} is damaged") from None
        return seen

    def update_top_gaits(self, params, scores, key: str, gait_of: Callable[[int], dict[str, Any]],
                         k: int = TOP_K) -> None:
        """Merge a generation's (B, P) ``params`` and (B,) ``scores`` into the k best distinct gaits and write
        ``top_gaits.json``.

        ``key`` is the search's score key (``mujoco``, ``mujoco@fast``, ``mujoco+pybullet:min``): the gaits
        are ranked by ``scores[key]``. ``gait_of(i)`` gives the gait-file dict of row ``i`` (its
        ``scores[key]`` is ``scores[i]``); it is called only for the rows that enter the list.
        Non-finite scores are skipped; a parameter vector already kept (a resumed generation, an elite
        carried over) keeps its best score, so the list holds k different gaits. The kept gaits are read
        from the file once (the first call of this store) and kept in memory after that.
        """
        import numpy as np

        if self._top is None or self._top_key != key:
            self._top, self._top_key = self._top_gaits(key), key
        seen = self._top
        for i, (p, s) in enumerate(zip(np.asarray(params, dtype=float), np.asarray(scores, dtype=float))):
            if not np.isfinite(s):
                continue
            row = tuple(float(x) for x in p)
            if row in seen and seen[row]["scores"].get(key, -np.inf) >= s:
                continue
            seen[row] = gait_of(i)
        best = sorted(seen.values(), key=lambda g: -g["scores"][key])[:k]
        self._top = {tuple(float(x) for x in g["params"]): g for g in best}
        self.write_top_gaits(best, k)

    def write_top_gaits(self, gaits: list[dict[str, Any]], k: int = TOP_K) -> None:
        """Write ``top_gaits.json``: ``gaits`` (gait-file dicts, best first) under :data:`TOP_GAITS_SCHEMA`. The one
        writer of the file (the loop's :meth:`update_top_gaits`, the re-scoring at reference fidelity)."""
        write_json_atomic(self.path / TOP_GAITS, {"schema": TOP_GAITS_SCHEMA, "k": k, "gaits": list(gaits)})
        if self._top is not None:  # what is kept in memory follows the file
            self._top = {tuple(float(x) for x in g["params"]): g for g in gaits}


def run_summary(path: str | os.PathLike) -> dict[str, Any]:
    """One run folder at a glance: ``state`` (``running``, ``complete``, ``failed``, ``interrupted`` or
    ``damaged``), ``generations`` done and ``total``, ``best_score`` (best so far, None before the first
    generation), ``optimizer``, ``backend``; read without taking the lock."""
    store = RunStore(path)
    row: dict[str, Any] = {"run": str(store.path), "state": "damaged", "generations": 0, "total": None,
                           "best_score": None, "optimizer": "", "backend": ""}
    try:
        config = store.read_config()
        records = store.read_metrics()
    except (ConfigError, OSError, ValueError):
        return row
    total = config.get("generations")
    row.update(total=total if isinstance(total, int) else None, generations=len(records),
               optimizer=str(config.get("optimizer", "")), backend=str(config.get("backend", "")))
    if records and isinstance(records[-1].get("best_so_far"), (int, float)):
        row["best_score"] = float(records[-1]["best_so_far"])
    status = store.read_status().get("state")
    if store.is_locked():
        row["state"] = "running"
    elif status in ("complete", "failed"):
        row["state"] = status
    elif isinstance(total, int) and len(records) >= total:
        row["state"] = "complete"
    else:
        row["state"] = "interrupted"
    return row


def list_runs(parent: str | os.PathLike) -> list[dict[str, Any]]:
    """:func:`run_summary` of every run folder (a folder holding ``config.json``) in ``parent``, by name."""
    p = Path(parent)
    if not p.is_dir():
        raise ConfigError(f"runs folder {str(p)!r} does not exist")
    try:
        folders = sorted(f for f in p.iterdir() if f.is_dir() and (f / CONFIG).is_file())
    except OSError as exc:
        raise ConfigError(f"cannot read runs folder {str(p)!r}: {exc.strerror or exc}") from None
    return [run_summary(f) for f in folders]
