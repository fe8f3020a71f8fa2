"""Fault attribution: an exception raised inside a plugin's code is reported as that plugin's fault.

Every call from gaitlab into a component (optimizer ``_ask`` / ``_tell``, controller ``trajectory``,
defect ``modify_robot`` / ``modify_targets``, fitness, backend ``build`` / ``rollout``, and their
constructors) runs inside :func:`plugin_code`. An exception other than a :class:`GaitlabError` that
escapes it becomes a :class:`PluginFault`, whose one-line message is

    <kind> '<name>' (package <dist>) raised <Type>: <message>

and whose exit status is :data:`EXIT_PLUGIN_FAULT` (``gaitlab --debug`` shows the original traceback,
chained as the fault's cause). A GaitlabError a plugin raises on purpose (a ConfigError about its
options) passes through unchanged. Values a plugin returns are checked by the caller, which raises
:func:`bad_value` (a PluginFault too) naming the plugin.

The package comes from the registry: :meth:`gaitlab.engine.registry.PluginSpec.load` records, for each
loaded class or object, its kind, registered name and distribution (:func:`remember`). A component
that was not loaded through the registry (built directly in a test) is named by its class attribute
``name`` and the distribution of its top-level module. Engine-free.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import sys
import weakref
from typing import Any

from gaitlab.api.errors import GaitlabError, PluginError

#: Exit status of ``gaitlab`` when a plugin raised (see docs/reliability.md).
EXIT_PLUGIN_FAULT = 4
#: Longest exception message kept in a fault's one-line message [characters].
MAX_MESSAGE = 300

_ORIGINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_ORIGINS_BY_ID: dict[int, tuple[Any, tuple[str, str, str]]] = {}  # for objects that take no weak reference


class PluginFault(PluginError):
    """A plugin raised, or returned a value of the wrong kind, while gaitlab called it.

    Attributes:
        kind, name, package: the component (``optimizer``, ``'ga'``, ``gaitlab``).
        detail: what went wrong, e.g. ``raised ZeroDivisionError: division by zero``.
    """

    exit_code = EXIT_PLUGIN_FAULT

    def __init__(self, kind: str, name: str, package: str, detail: str):
        self.kind, self.name, self.package, self.detail = kind, name, package, detail
        super().__init__(f"{kind} '{name}' (package {package or 'unknown'}) {detail}")

    def __reduce__(self):  # crosses process boundaries (worker pools) intact
        return type(self), (self.kind, self.name, self.package, self.detail)


def remember(obj: Any, kind: str, name: str, package: str) -> None:
    """Record that ``obj`` (a class, function or object loaded by the registry) is ``kind`` ``name`` of
    distribution ``package``."""
    info = (kind, name, package)
    try:
        _ORIGINS[obj] = info
    except TypeError:
        _ORIGINS_BY_ID[id(obj)] = (obj, info)


def _lookup(obj: Any) -> tuple[str, str, str] | None:
    try:
        info = _ORIGINS.get(obj)
    except TypeError:
        info = None
    if info is None:
        entry = _ORIGINS_BY_ID.get(id(obj))
        info = entry[1] if entry is not None and entry[0] is obj else None
    return info


def _distribution(module: str) -> str:
    top = (module or "").split(".")[0]
    try:
        dists = _packages_distributions(tuple(sys.path)).get(top)
    except Exception:  # noqa: BLE001 - best effort
        dists = None
    return dists[0] if dists else ""


@functools.lru_cache(maxsize=4)
def _packages_distributions(path: tuple[str, ...]) -> dict[str, list[str]]:
    """importlib.metadata.packages_distributions() for one ``sys.path``: it reads every installed
    distribution's file list (about 1 s with torch installed), so it is read once per search path (a
    package installed into a path entry while the process runs is attributed from the next process on)."""
    return importlib.metadata.packages_distributions()


def origin(component: Any, kind: str | None = None) -> tuple[str, str, str]:
    """(kind, name, package) of a component instance or class."""
    for obj in (component, type(component)):
        info = _lookup(obj)
        if info is not None:
            return info
    cls = component if isinstance(component, type) else type(component)
    name = _declared(component, cls, "name") or cls.__name__
    return (kind or _declared(component, cls, "kind") or "plugin", str(name), _distribution(cls.__module__))


def _declared(component: Any, cls: type, attr: str) -> str:
    """The component's (or its class's) declared ``attr``, "" where none is: a plugin's code may hand any
    object to the fault machinery, so this reads the instance's and the classes' namespaces only."""
    if not isinstance(component, type):
        try:
            own = vars(component)
        except TypeError:  # an object without a __dict__
            own = {}
        if attr in own:
            return str(own[attr] or "")
    for klass in cls.__mro__:
        if attr in vars(klass):
            return str(vars(klass)[attr] or "")
    return ""


def one_line(text: str, limit: int = MAX_MESSAGE) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fault_of(component: Any, exc: BaseException, kind: str | None = None) -> PluginFault:
    """The PluginFault reporting that ``component`` raised ``exc``."""
    k, n, p = origin(component, kind)
    try:
        message = str(exc)
    except Exception:  # noqa: BLE001 - a __str__ that raises
        message = "<message not printable>"
    return PluginFault(k, n, p, f"raised {type(exc).__name__}: {one_line(message)}" if message.strip()
                       else f"raised {type(exc).__name__}")


def bad_value(component: Any, what: str, kind: str | None = None) -> PluginFault:
    """A PluginFault saying that ``component`` returned ``what`` (e.g. ``"int from modify_robot, expected a
    RobotSpec"``)."""
    k, n, p = origin(component, kind)
    return PluginFault(k, n, p, f"returned {what}")


@contextlib.contextmanager
def plugin_code(component: Any, kind: str | None = None):
    """Run a call into ``component``'s code: an exception that is not a GaitlabError becomes its PluginFault."""
    try:
        yield
    except GaitlabError:
        raise
    except Exception as exc:
        raise fault_of(component, exc, kind) from exc
