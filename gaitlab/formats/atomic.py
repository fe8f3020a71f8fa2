"""The one way gaitlab writes a file it may read back: whole (atomic replace) or a durable append, and a full
disk reported in one line.

:func:`write_bytes_atomic` writes a temp file of a name of its own in the same folder, fsyncs it, renames it
over the target and fsyncs the folder: a reader (another process included) sees the old file or the new one,
never half of one, two writers of one file never share a temp file, and the new file survives a power cut
once the call returns. :func:`append_durable` appends and fsyncs (the ``.jsonl`` records of a run).

A write that fails -- the disk full (``ENOSPC``), a file-size limit (``EFBIG``), a quota (``EDQUOT``), a
read-only or vanished folder -- raises :class:`StorageError`: one line naming the file and the cause, exit
status 2, and an :class:`OSError` still (callers that catch ``OSError`` keep working). A failed atomic write
leaves the previous file as it was and removes its temp file, so the space it took is given back.
"""

from __future__ import annotations

import errno
import json
import os
import secrets
from pathlib import Path
from typing import Any

from gaitlab.api.errors import GaitlabError


class StorageError(GaitlabError, OSError):
    """A file could not be written (disk full, file too large, read-only, ...): the one-line message names the
    file and the cause, e.g. ``cannot write 'runs/x/checkpoint.json': No space left on device (ENOSPC)``."""

    exit_code = 2

    def __init__(self, message: str, code: int | None = None, path: str | None = None):
        super().__init__(message)
        self.message, self.code, self.path = message, code, path

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):
        return type(self), (self.message, self.code, self.path)


def storage_error(path: str | os.PathLike, exc: OSError, what: str = "write") -> StorageError:
    """The StorageError for ``exc`` raised while writing ``path``."""
    if isinstance(exc, StorageError):
        return exc
    name = errno.errorcode.get(exc.errno or 0, "")
    cause = exc.strerror or str(exc) or type(exc).__name__
    return StorageError(f"cannot {what} {str(path)!r}: {cause}{f' ({name})' if name else ''}", exc.errno, str(path))


def _fsync_folder(folder: Path) -> None:
    try:  # make a rename durable (not every file system lets a folder be opened)
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | os.PathLike, data: bytes, before_rename=None) -> None:
    """Replace ``path`` by ``data``, atomically and durably (see the module's docstring).

    ``before_rename(path)``, if given, is called after the temp file is synced and before the rename (a seam for
    crash tests). Raises :class:`StorageError` when the file cannot be written; ``path`` is then unchanged."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if before_rename is not None:
            before_rename(path)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise storage_error(path, exc) from exc
        raise
    _fsync_folder(path.parent)


def write_json_atomic(path: str | os.PathLike, data: Any, indent: int | None = 2) -> None:
    """``data`` as JSON in ``path``, through :func:`write_bytes_atomic`."""
    text = json.dumps(data, indent=indent) + "\n"
    write_bytes_atomic(path, text.encode("utf-8"))


def append_durable(path: str | os.PathLike, text: str) -> None:
    """Append ``text`` to ``path`` in one write and fsync it. A write cut short by a full disk leaves a torn last
    line, which readers of gaitlab's ``.jsonl`` files ignore (and ``resume`` drops); raises :class:`StorageError`."""
    try:
        with open(path, "a", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise storage_error(path, exc) from exc
