"""Frozen-dataclass configs built from plain mappings, with unknown keys and wrong types rejected.

Every component (backend, controller, optimizer, fitness) declares a ``Config`` frozen dataclass.
:func:`build_config` turns a mapping from a CLI option or a JSON file into that dataclass, and raises
:class:`~gaitlab.api.errors.ConfigError` with a message naming the component and the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from gaitlab.api.errors import ConfigError, short_repr

C = TypeVar("C")


def _type_name(tp: Any) -> str:
    return tp.__name__ if isinstance(tp, type) else str(tp)


def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp``; convert ints to floats and lists to tuples."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: invalid value {short_repr(value)}")
    if origin is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{where}: {short_repr(value)} is not one of {', '.join(map(repr, allowed))}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(args, value)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {short_repr(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {short_repr(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {short_repr(value)}")
        try:
            number = float(value)
        except OverflowError:  # an int too large for a float
            number = math.inf
        if not math.isfinite(number):
            raise ConfigError(f"{where}: expected a finite number, got {short_repr(value)}")
        return number
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {short_repr(value)}")
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        return build_config(tp, value, where)
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{where}: expected {_type_name(tp)}, got {type(value).__name__}")
    return value


def build_config(cls: type[C], mapping: Mapping[str, Any] | C | None, where: str) -> C:
    """Build the frozen dataclass ``cls`` from ``mapping``.

    Args:
        cls: a dataclass type whose fields all have defaults.
        mapping: field values; ``None`` gives the defaults; an instance of ``cls`` is returned as is.
        where: the component's name for error messages, e.g. ``"optimizer 'ga'"``.

    Raises:
        ConfigError: unknown key, wrong type, or a value rejected by the class's ``__post_init__``.
    """
    if mapping is None:
        mapping = {}
    if isinstance(mapping, cls):
        return mapping
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{where}: expected a mapping of options, got {type(mapping).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(mapping) - set(fields), key=str)
    if unknown:
        raise ConfigError(
            f"{where}: unknown option{'s' if len(unknown) > 1 else ''} {', '.join(map(short_repr, unknown))}; "
            f"known: {', '.join(sorted(fields)) or 'none'}"
        )
    values = {k: _coerce(v, hints[k], f"{where}: option {k!r}") for k, v in mapping.items()}
    try:
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def config_to_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready dict of a config dataclass (tuples become lists)."""
    return dataclasses.asdict(config)


#: A value starting with one of these is JSON (a list, an object or a quoted string) and must parse as such.
_JSON_OPENERS = ("[", "{", '"')


def _cut(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def split_kv_items(text: str, where: str) -> list[str]:
    """``'a=1,b=[1,2],c={"x":1,"y":2}'`` -> ``["a=1", "b=[1,2]", 'c={"x":1,"y":2}']``: split at commas,
    except inside a value that starts like JSON (``[``, ``{`` or ``"``), which runs to the end of the JSON
    value that starts there (:meth:`json.JSONDecoder.raw_decode`). A comma inside a plain word still
    separates items.

    Raises:
        ConfigError: a JSON-like value that is not closed, or not valid JSON.
    """
    items: list[str] = []
    i, n = 0, len(text)
    while True:
        start = i
        eq = text.find("=", i)
        comma = text.find(",", i)
        if eq < 0 or (0 <= comma < eq):  # no value here: "key" alone; parse_kv reports it
            if comma < 0:
                items.append(text[start:])
                return items
            items.append(text[start:comma])
            i = comma + 1
            continue
        j = eq + 1
        while j < n and text[j].isspace():
            j += 1
        if j < n and text[j] in _JSON_OPENERS:
            j = _json_end(text, j, where, text[start:eq].strip())
            while j < n and text[j] != ",":
                j += 1  # trailing characters: json.loads reports them
        else:
            j = text.find(",", j)
            j = n if j < 0 else j
        items.append(text[start:j])
        if j >= n:
            return items
        i = j + 1


_DECODER = json.JSONDecoder()


def _json_end(text: str, i: int, where: str, key: str = "") -> int:
    """Index just after the JSON list / object / string that starts at ``text[i]``."""
    try:
        _, end = _DECODER.raw_decode(text, i)
    except json.JSONDecodeError as exc:
        if exc.msg.startswith("Unterminated string"):
            raise ConfigError(f"{where}: unclosed string in {short_repr(text[i:])}") from None
        if exc.pos >= len(text):  # ran off the end: a bracket or brace never closed
            raise ConfigError(f"{where}: unclosed {text[i]!r} in {short_repr(text[i:])}") from None
        raise ConfigError(f"{where}: {key}={_cut(text[i:])} is not valid JSON "
                          f"({exc.msg} at character {exc.pos - i + 1})") from None
    except (ValueError, RecursionError):  # too deep, or too many digits
        raise ConfigError(f"{where}: {key}={_cut(text[i:])} is not usable JSON "
                          "(nested too deeply or a number too long)") from None
    return end


def _non_finite(value: Any) -> bool:
    """True when a number anywhere in a parsed JSON value is NaN or infinite."""
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, dict):
        return any(_non_finite(v) for v in value.values())
    if isinstance(value, list):
        return any(_non_finite(v) for v in value)
    return False


def _non_finite_word(raw: str) -> bool:
    """``nan``, ``inf``, ``-Infinity``, ...: a plain word that reads as a number that is not finite."""
    try:
        return not math.isfinite(float(raw))
    except ValueError:
        return False


def parse_kv(text: str, where: str) -> dict[str, Any]:
    """Parse ``"key=value,key=value"`` (CLI shorthand); each value is JSON where it parses as JSON.

    ``"rate=0.1,init=random,elite=true"`` gives ``{"rate": 0.1, "init": "random", "elite": True}``;
    lists and objects may contain commas: ``"initial_phases=[0,1.57,3.14],x={"a":1,"b":2}"`` gives
    ``{"initial_phases": [0, 1.57, 3.14], "x": {"a": 1, "b": 2}}``. Numbers, ``true`` / ``false`` and
    ``null`` are JSON; any other plain word stays a string. A value that starts like JSON (``[``,
    ``{`` or ``"``) must be valid JSON. Numbers must be finite: ``nan``, ``inf``, ``NaN``, ``Infinity``
    or ``1e999``, alone or inside a list or object, are refused.

    Raises:
        ConfigError: one line naming ``where`` and the key: an item without ``=``, an empty key,
            unbalanced brackets, a malformed JSON value or a number that is not finite.
    """
    out: dict[str, Any] = {}
    text = text.strip()
    if not text:
        return out
    for item in split_kv_items(text, where):
        if "=" not in item:
            raise ConfigError(f"{where}: expected key=value, got {item!r}")
        key, raw = (s.strip() for s in item.split("=", 1))
        if not key:
            raise ConfigError(f"{where}: empty key in {item!r}")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError as exc:
            if raw.startswith(_JSON_OPENERS):
                raise ConfigError(f"{where}: {key}={_cut(raw)} is not valid JSON "
                                  f"({exc.msg} at character {exc.pos + 1})") from None
            out[key] = raw  # a plain word: a string
        except (ValueError, RecursionError):  # too deep, or too many digits
            if raw.startswith(_JSON_OPENERS):
                raise ConfigError(f"{where}: {key}={_cut(raw)} is not usable JSON "
                                  "(nested too deeply or a number too long)") from None
            out[key] = raw
        if _non_finite(out[key]) or (isinstance(out[key], str) and not raw.startswith('"')
                                      and _non_finite_word(out[key])):
            raise ConfigError(f"{where}: {key}={_cut(raw)} is not a finite number")
    return out


def load_json_file(path, what: str) -> Any:
    """The parsed JSON of the file ``path``; ConfigError with a one-line reason naming ``what``
    (e.g. ``"config file"``) if it is missing, unreadable, not UTF-8 or not valid JSON."""
    import json
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{what} {str(p)!r} does not exist" if not p.exists() else f"{what} {str(p)!r} is not a file")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {str(p)!r} is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{what} {str(p)!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(p)!r} is nested too deeply") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise ConfigError(f"{what} {str(p)!r} is not usable JSON: {str(exc).splitlines()[0]}") from None
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
