"""Plain data on disk: nested containers as JSON, numpy arrays beside them in a ``.npz``; never pickle.

Anything gaitlab reads back from a folder (checkpoints today; maps and archives later) goes through
:func:`save_plain` / :func:`load_plain`, so loading a file someone else wrote can never run code:
the JSON is parsed by :mod:`json` and the arrays by :func:`numpy.load` with ``allow_pickle=False``.

What can be stored (anything else raises :class:`TypeError` naming where it is):

* ``None``, ``bool``, ``int`` (any size: numpy's RNG states hold 128-bit integers), ``str``;
* ``float``: finite ones as JSON numbers (``repr`` round-trips exactly), NaN and +-inf tagged;
* ``list``; ``tuple`` (tagged, so it comes back a tuple); ``dict`` with any keys of these kinds;
* ``numpy.ndarray`` of a non-object dtype, and numpy scalars (stored as 0-d arrays, returned as the
  same numpy scalar type): saved in the ``.npz`` under a key the JSON refers to.

Files of ``save_plain(stem, obj)``::

    <stem>.json             {"format": "gaitlab.plain/1", "arrays": "<stem>.<digest>.npz" | null,
                             "arrays_sha256": ..., "data_sha256": ..., "data": <the encoded object>}
    <stem>.<digest>.npz     the arrays (only when there are some)

Both are written atomically (temp file, fsync, rename, fsync of the folder: :mod:`gaitlab.formats.atomic`), the ``.npz`` first
under a name holding its digest, then the JSON that names it; older ``.npz`` files of the stem are
deleted last. A process killed at any moment therefore leaves the previous complete pair or the new
one, never a JSON naming missing or other arrays. ``data_sha256`` (the SHA-256 of the data's canonical
JSON) makes an edited or damaged document an error rather than a state that loads wrong.

Tagged values are JSON objects with exactly one key: ``{"__array__": KEY}``, ``{"__tuple__": [...]}``,
``{"__float__": "nan" | "inf" | "-inf"}``, ``{"__items__": [[key, value], ...]}`` (a dict whose keys are
not all strings, or that has one of these tags as a key).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.formats import atomic
from gaitlab.formats.artifacts import npz_bytes

FORMAT = "gaitlab.plain/1"
_TAGS = ("__array__", "__tuple__", "__float__", "__items__")
_FLOATS = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
#: The largest JSON document load_plain reads [bytes] (a damaged or hostile file cannot exhaust memory).
MAX_JSON_BYTES = 256 * 2**20


class PlainDataError(ConfigError):
    """A plain-data file that is missing, damaged, or holds something other than plain data."""


# ------------------------------------------------------------------------------------ encoding
def encode(obj: Any) -> tuple[Any, dict[str, np.ndarray]]:
    """``obj`` -> (a JSON-serialisable document, the arrays it refers to by key ``a0``, ``a1``, ...).

    Raises:
        TypeError: for a value that is not plain data, naming its place (``state['own']['_es']``).
    """
    arrays: dict[str, np.ndarray] = {}

    def enc(x: Any, where: str) -> Any:
        if x is None or isinstance(x, (bool, str)):
            return x
        if isinstance(x, int):
            return int(x)  # an int subclass (IntEnum) comes back a plain int
        if isinstance(x, float):
            if math.isfinite(x):
                return float(x)
            return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}
        if isinstance(x, (np.ndarray, np.generic)):
            a = np.asarray(x)
            if a.dtype.hasobject or a.dtype.kind == "V":
                raise TypeError(f"{where}: numpy array of dtype {a.dtype} is not plain data")
            key = f"a{len(arrays)}"
            arrays[key] = a
            return {"__array__": key, "scalar": True} if isinstance(x, np.generic) else {"__array__": key}
        if isinstance(x, tuple):
            return {"__tuple__": [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]}
        if isinstance(x, list):
            return [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]
        if isinstance(x, dict):
            if all(isinstance(k, str) and k not in _TAGS for k in x):
                return {k: enc(v, f"{where}[{k!r}]") for k, v in x.items()}
            return {"__items__": [[enc(k, f"{where} key {k!r}"), enc(v, f"{where}[{k!r}]")] for k, v in x.items()]}
        raise TypeError(f"{where}: {type(x).__module__}.{type(x).__qualname__} is not plain data "
                        f"(use None, bool, int, float, str, list, tuple, dict and numpy arrays)")

    return enc(obj, "state"), arrays


def decode(doc: Any, arrays: Any) -> Any:
    """The inverse of :func:`encode`: ``arrays`` maps keys to arrays (a dict or an open ``NpzFile``).

    Raises:
        PlainDataError: for a malformed document or a reference to a missing array.
    """
    def dec(x: Any) -> Any:
        if x is None or isinstance(x, (bool, int, str)):
            return x
        if isinstance(x, float):
            return x
        if isinstance(x, list):
            return [dec(v) for v in x]
        if isinstance(x, dict):
            tag = next((t for t in _TAGS if t in x), None)
            if tag is None:
                return {k: dec(v) for k, v in x.items()}
            value = x[tag]
            if tag == "__array__":
                if not isinstance(value, str) or value not in arrays:
                    raise PlainDataError(f"refers to an array {value!r} that is not stored")
                a = np.asarray(arrays[value])
                return a[()] if x.get("scalar") is True and a.ndim == 0 else a
            if len(x) != 1:
                raise PlainDataError(f"malformed tagged value {sorted(x)!r}")
            if tag == "__tuple__" and isinstance(value, list):
                return tuple(dec(v) for v in value)
            if tag == "__float__" and value in _FLOATS:
                return _FLOATS[value]
            if tag == "__items__" and isinstance(value, list) and all(isinstance(p, list) and len(p) == 2
                                                                         for p in value):
                out = {}
                for k, v in value:
                    k = dec(k)
                    try:
                        out[k] = dec(v)
                    except TypeError:  # an unhashable key
                        raise PlainDataError(f"unhashable dict key of type {type(k).__name__}") from None
                return out
            raise PlainDataError(f"malformed {tag} value")
        raise PlainDataError(f"unexpected JSON value of type {type(x).__name__}")

    try:
        return dec(doc)
    except RecursionError:
        raise PlainDataError("nested too deeply") from None


def _no_constants(name: str):
    raise ValueError(f"non-standard JSON constant {name}")


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    return npz_bytes(arrays)


def _load_npz(data: bytes) -> dict[str, np.ndarray]:
    """Arrays of ``.npz`` bytes, read with ``allow_pickle=False``; PlainDataError if damaged."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except Exception as exc:  # BadZipFile, ValueError (object arrays, bad headers), EOFError, OSError...
        raise PlainDataError(f"damaged arrays ({type(exc).__name__}: {exc})") from None


def roundtrip(obj: Any) -> Any:
    """``obj`` through the exact bytes :func:`save_plain` writes and :func:`load_plain` reads, in memory.

    Raises TypeError for what is not plain data (``gaitlab.testing.check_optimizer`` uses this).
    """
    doc, arrays = encode(obj)
    text = json.dumps(doc, allow_nan=False)
    return decode(json.loads(text, parse_constant=_no_constants), _load_npz(_npz_bytes(arrays)))


# ------------------------------------------------------------------------------------ files
def write_bytes_atomic(path: Path, data: bytes, before_rename=None) -> None:
    """Temp file in the same folder, fsync, rename, fsync the folder (:func:`gaitlab.formats.atomic.write_bytes_atomic`,
    the one atomic writer): a reader sees the old or the new file, never half of one. StorageError (one line
    naming the file and the cause) when it cannot be written, the old file then unchanged.

    ``before_rename(path)``, if given, is called after the temp file is synced and before the rename
    (a seam for crash tests)."""
    atomic.write_bytes_atomic(path, data, before_rename)


def _array_file_pattern(stem: Path) -> re.Pattern:
    return re.compile(re.escape(stem.name) + r"\.[0-9a-f]{16}\.npz")


def save_plain(stem: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as ``<stem>.json`` (+ ``<stem>.<digest>.npz`` for its arrays), atomically.

    Returns the JSON file's path. Raises TypeError (before writing anything) for what is not plain data.
    """
    stem = Path(stem)
    doc, arrays = encode(obj)
    header: dict[str, Any] = {"format": FORMAT, "arrays": None, "arrays_sha256": None}
    if arrays:
        data = _npz_bytes(arrays)
        digest = hashlib.sha256(data).hexdigest()
        name = f"{stem.name}.{digest[:16]}.npz"
        write_bytes_atomic(stem.with_name(name), data)
        header.update(arrays=name, arrays_sha256=digest)
    header["data_sha256"] = _data_digest(doc)
    header["data"] = doc
    text = json.dumps(header, allow_nan=False, separators=(",", ":"))
    target = stem.with_name(stem.name + ".json")
    write_bytes_atomic(target, text.encode())
    pattern = _array_file_pattern(stem)
    for old in stem.parent.iterdir():  # arrays no JSON refers to any more
        if old.name != header["arrays"] and pattern.fullmatch(old.name):
            try:
                old.unlink()
            except OSError:
                pass
    return target


def _data_digest(doc: Any) -> str:
    """SHA-256 of the document's canonical JSON text (what :func:`save_plain` writes; parsing and dumping it again
    gives the same text, so an edit, a truncation that still parses or a flipped digit is detected)."""
    return hashlib.sha256(json.dumps(doc, allow_nan=False, separators=(",", ":")).encode()).hexdigest()


def exists_plain(stem: str | os.PathLike) -> bool:
    stem = Path(stem)
    return stem.with_name(stem.name + ".json").is_file()


def load_plain(stem: str | os.PathLike) -> Any:
    """The object :func:`save_plain` wrote at ``stem``.

    Raises:
        PlainDataError: (a ConfigError: one line, exit status 2) when the JSON file is missing or
            damaged, the arrays it names are missing, damaged or not the ones written with it.
    """
    stem = Path(stem)
    f = stem.with_name(stem.name + ".json")
    where = str(f)
    try:
        if f.stat().st_size > MAX_JSON_BYTES:
            raise PlainDataError(f"{where!r} is larger than {MAX_JSON_BYTES} bytes")
        header = json.loads(f.read_bytes().decode("utf-8"), parse_constant=_no_constants)
    except PlainDataError:
        raise
    except FileNotFoundError:
        raise PlainDataError(f"{where!r} does not exist") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise PlainDataError(f"{where!r} is damaged ({type(exc).__name__})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT or "data" not in header:
        raise PlainDataError(f"{where!r} is damaged (not a {FORMAT} document)")
    if "data_sha256" in header:  # (files of the first plain-data gaitlab have none)
        try:
            same = header["data_sha256"] == _data_digest(header["data"])
        except (TypeError, ValueError, RecursionError):
            same = False
        if not same:
            raise PlainDataError(f"{where!r} is damaged (checksum of its data differs)")
    name = header.get("arrays")
    arrays: dict[str, np.ndarray] = {}
    if name is not None:
        if not isinstance(name, str) or not _array_file_pattern(stem).fullmatch(name):
            raise PlainDataError(f"{where!r} is damaged (bad array file name)")
        try:
            data = stem.with_name(name).read_bytes()
        except OSError as exc:
            raise PlainDataError(f"{where!r}: its arrays {name!r} cannot be read ({exc.strerror or exc})") from None
        if hashlib.sha256(data).hexdigest() != header.get("arrays_sha256"):
            raise PlainDataError(f"{where!r}: its arrays {name!r} are damaged (checksum differs)")
        try:
            arrays = _load_npz(data)
        except PlainDataError as exc:
            raise PlainDataError(f"{where!r}: {exc}") from None
    try:
        return decode(header["data"], arrays)
    except PlainDataError as exc:
        raise PlainDataError(f"{where!r} is damaged ({exc})") from None
