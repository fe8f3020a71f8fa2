"""Arrays on disk without pickle: ``.npz`` files of plain numpy arrays plus a JSON ``__meta__`` entry.

Maps, archives and other artifacts that gaitlab reads back are written with :func:`dump_npz` and read
with :func:`load_npz`, which opens the file with ``allow_pickle=False``: a file holding object arrays
(the only way an ``.npz`` can carry code) is refused, never unpickled.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError

META = "__meta__"


#: The date of every member of the .npz files gaitlab writes: the same arrays give the same bytes, whenever written.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def npz_bytes(arrays: dict[str, np.ndarray], compress: bool = False) -> bytes:
    """The bytes of an ``.npz`` of ``arrays`` (what :func:`numpy.savez` writes, without pickles), reproducible:
    every member is dated :data:`_ZIP_DATE`, so equal arrays give equal files (a map resumed after a kill is
    byte for byte the map of an uninterrupted build)."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=method, allowZip64=True) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
            info.compress_type = method
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    return buf.getvalue()


def dump_npz(arrays: dict[str, Any], compress: bool = False) -> bytes:
    """The bytes of an ``.npz`` holding the numpy arrays of ``arrays``; other values (numbers, strings,
    lists, dicts) go, JSON-encoded, into the ``__meta__`` entry."""
    data, meta = {}, {}
    for key, value in arrays.items():
        if isinstance(value, np.ndarray):
            if value.dtype == object:
                raise TypeError(f"artifact entry {key!r} is an object array; only plain numeric arrays are stored")
            data[key] = value
        else:
            meta[key] = value
    data[META] = np.frombuffer(json.dumps(meta, allow_nan=True).encode(), dtype=np.uint8)
    return npz_bytes(data, compress)


def load_npz(path: str | Path) -> dict[str, Any]:
    """The entries of an ``.npz`` written by :func:`dump_npz`: arrays, and the ``__meta__`` values merged in.

    Raises ConfigError (one line) for a file that is not such an archive, or that holds object arrays.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except OSError as exc:
        raise ConfigError(f"{str(path)!r} cannot be read: {exc.strerror or exc}") from None
    if magic != b"PK\x03\x04":  # an .npz is a zip archive
        raise ConfigError(f"{str(path)!r} is not a numpy .npz archive")
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "Object arrays" in str(exc):
            raise ConfigError(f"{str(path)!r} holds pickled objects; gaitlab never unpickles files (refused)") from None
        raise ConfigError(f"{str(path)!r} is not a numpy .npz archive: {exc}") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ConfigError(f"{str(path)!r} is not a readable .npz archive: {exc}") from None
    meta = out.pop(META, None)
    if meta is not None:
        try:
            out.update(json.loads(bytes(meta.astype(np.uint8)).decode()))
        except (ValueError, UnicodeDecodeError):
            raise ConfigError(f"{str(path)!r} is damaged (its {META} entry is not JSON)") from None
    return out
