"""Plugin discovery and the component registry.

:func:`get_plugin_manager` builds a fresh pluggy manager, loads every plugin module advertised in the
``gaitlab`` entry-point group (the built-ins take the same path) and isolates failures: a plugin
that fails to import or to register is recorded in :attr:`Registry.failures` by name, and every
other plugin keeps working.

Environment:
    GAITLAB_DISABLE_PLUGINS: comma-separated entry-point names not to load.
    GAITLAB_LOAD_PLUGINS: comma-separated entry-point names to load exclusively (``builtin`` is
        always loaded unless disabled).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pluggy

from gaitlab.api import hookspecs
from gaitlab.api.errors import PluginError
from gaitlab.api.faults import remember

ENTRY_POINT_GROUP = "gaitlab"
BUILTIN = "builtin"
BUILTIN_MODULE = "gaitlab.plugins"


@dataclass
class PluginSpec:
    """One registered component, loaded lazily.

    Attributes:
        kind: ``backend``, ``controller``, ``optimizer``, ``defect``, ``fitness`` or ``executor``.
        name: the name users type (``--backend mujoco``).
        target: ``"module:attribute"`` or the object itself.
        requires: modules that must be importable for it to work.
        plugin: the entry-point name of the plugin that registered it.
        package: the distribution that ships that plugin.
        description: one line.
    """

    kind: str
    name: str
    target: Any
    requires: tuple[str, ...] = ()
    plugin: str = ""
    package: str = ""
    description: str = ""
    _loaded: Any = field(default=None, repr=False)

    def missing(self) -> list[str]:
        """Required modules that cannot be found (checked without importing them)."""
        out = []
        for mod in self.requires:
            try:
                if importlib.util.find_spec(mod) is None:
                    out.append(mod)
            except (ImportError, ValueError):
                out.append(mod)
        return out

    def status(self) -> tuple[bool, str]:
        """(usable, reason): usable when every required module can be found."""
        missing = self.missing()
        if missing:
            extra = f" (pip install 'gaitlab[{self.name}]')" if self.package == "gaitlab" and self.kind in ("backend", "executor") else ""
            return False, f"missing module{'s' if len(missing) > 1 else ''} {', '.join(missing)}{extra}"
        return True, "ok"

    def load(self) -> Any:
        """Import and return the target; raises PluginError naming the component on failure."""
        if self._loaded is not None:
            return self._loaded
        if not isinstance(self.target, str):
            self._loaded = self.target
            remember(self._loaded, self.kind, self.name, self.package)
            return self._loaded
        ok, reason = self.status()
        if not ok:
            raise PluginError(f"{self.kind} {self.name!r} is not usable: {reason}")
        module, _, attr = self.target.partition(":")
        try:
            obj = importlib.import_module(module)
            for part in attr.split(".") if attr else ():
                obj = getattr(obj, part)
        except Exception as exc:  # a broken plugin must not take the others down
            raise PluginError(
                f"{self.kind} {self.name!r} (plugin {self.plugin!r}) failed to load: {type(exc).__name__}: {exc}"
            ) from exc
        self._loaded = obj
        remember(obj, self.kind, self.name, self.package)
        return obj


@dataclass
class PluginFailure:
    """A plugin that could not be imported or whose registration raised."""

    plugin: str
    package: str
    stage: str  # "import" or the hook name
    error: str


class Registry:
    """Components by kind and name, as registered by the loaded plugins."""

    def __init__(self) -> None:
        self.specs: dict[str, dict[str, PluginSpec]] = {k: {} for k in hookspecs.KINDS}
        self.failures: list[PluginFailure] = []
        self.plugins: dict[str, str] = {}  # entry-point name -> package

    def names(self, kind: str) -> list[str]:
        return sorted(self.specs[kind])

    def spec(self, kind: str, name: str) -> PluginSpec:
        try:
            return self.specs[kind][name]
        except KeyError:
            known = ", ".join(self.names(kind)) or "none"
            hint = ""
            broken = self.broken_plugins()
            if broken:
                hint = f" (plugins that failed to load: {', '.join(broken)}; 'gaitlab plugins' says why)"
            raise PluginError(f"unknown {kind} {name!r}; available: {known}{hint}") from None

    def broken_plugins(self) -> list[str]:
        """Each plugin that failed to import or to register, once (``"NAME (package DIST)"``), in the order of
        its first failure: a plugin whose import failed fails no later stage, but one whose registration
        hooks failed may fail several."""
        out: dict[str, None] = {}
        for f in self.failures:
            out.setdefault(f"{f.plugin} (package {f.package})" if f.package else f.plugin, None)
        return list(out)

    def get(self, kind: str, name: str) -> Any:
        """The loaded class (or object) registered as ``name`` of ``kind``."""
        return self.spec(kind, name).load()

    def all(self) -> list[PluginSpec]:
        return [s for k in hookspecs.KINDS for _, s in sorted(self.specs[k].items())]


def _env_list(name: str) -> set[str] | None:
    value = os.environ.get(name)
    if value is None or not value.strip():
        return None
    return {v.strip() for v in value.split(",") if v.strip()}


def _entry_points() -> list[importlib.metadata.EntryPoint]:
    return list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))


def get_plugin_manager() -> tuple[pluggy.PluginManager, Registry]:
    """A new plugin manager with every enabled plugin loaded, and the registry they filled.

    Never called at import time; call it when components are needed (the CLI does so per command).
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    registry = Registry()
    disabled = _env_list("GAITLAB_DISABLE_PLUGINS") or set()
    only = _env_list("GAITLAB_LOAD_PLUGINS")

    candidates: list[tuple[str, str, Callable[[], Any]]] = []
    seen = set()
    for ep in _entry_points():
        if ep.name in seen:
            continue
        seen.add(ep.name)
        package = ep.dist.name if getattr(ep, "dist", None) is not None else ""
        candidates.append((ep.name, package, ep.load))
    if BUILTIN not in seen:  # running from a source tree that is not installed
        candidates.append((BUILTIN, "gaitlab", lambda: importlib.import_module(BUILTIN_MODULE)))
    candidates.sort(key=lambda c: c[0] != BUILTIN)  # built-ins register first and keep their names

    for name, package, loader in candidates:
        if name in disabled or (only is not None and name not in only and name != BUILTIN):
            continue
        try:
            module = loader()
            pm.register(module, name=name)
        except Exception as exc:
            registry.failures.append(PluginFailure(name, package, "import", f"{type(exc).__name__}: {exc}"))
            continue
        registry.plugins[name] = package

    for kind, hook_name in hookspecs.REGISTER_HOOKS.items():
        hook = getattr(pm.hook, hook_name)
        for impl in hook.get_hookimpls():  # registration order (builtin first)
            plugin_name = pm.get_name(impl.plugin) or "?"
            package = registry.plugins.get(plugin_name, "")

            def register(name: str, target: Any, *, requires=(), description: str = "",
                         _kind=kind, _plugin=plugin_name, _package=package) -> None:
                if not isinstance(name, str) or not name:
                    raise PluginError(f"plugin {_plugin!r} registered a {_kind} with an invalid name {name!r}")
                if name in registry.specs[_kind]:
                    prev = registry.specs[_kind][name]
                    raise PluginError(
                        f"plugin {_plugin!r} registered {_kind} {name!r}, already registered by {prev.plugin!r}")
                registry.specs[_kind][name] = PluginSpec(_kind, name, target, tuple(requires), _plugin, _package,
                                                         description)

            try:
                impl.function(register=register)
            except Exception as exc:
                registry.failures.append(PluginFailure(plugin_name, package, hook_name, f"{type(exc).__name__}: {exc}"))
    return pm, registry


def get_registry() -> Registry:
    """Shortcut for ``get_plugin_manager()[1]``."""
    return get_plugin_manager()[1]


def call_lifecycle(pm: pluggy.PluginManager, hook_name: str, **kwargs) -> list[str]:
    """Call a lifecycle hook on every plugin, isolating failures; returns error messages."""
    errors = []
    for impl in getattr(pm.hook, hook_name).get_hookimpls():
        try:
            impl.function(**{k: kwargs[k] for k in impl.argnames})
        except Exception as exc:
            errors.append(f"plugin {pm.get_name(impl.plugin)!r} failed in {hook_name}: {type(exc).__name__}: {exc}")
    return errors
