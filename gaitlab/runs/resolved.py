"""The options a run's plugins resolved, and their check before a run folder is resumed or reused.

``config.json`` records the options a run was *given* (``RunConfig.optimizer_config``, ...). What a plugin
makes of them depends on its defaults, which may change between gaitlab versions (``ite``'s ``length_scale``
went from 0.4 to 0.2). So a run folder also records, under ``resolved``, each plugin's ``Config`` dataclass
as built from the given options (:func:`gaitlab.api.config.build_config`: defaults filled in), as JSON data::

    "resolved": {"optimizer": {...}, "controller": {...}, "fitness": {...},
                 "backends": {"<engine>[@<fidelity>]": {...}}, "measures": {"<name>": {...}}}

``backends`` holds the options of each engine the run scores on at its fidelity profile (the profile's
options with the run's ``backend_config`` on top; physics draws and the executor's settings, such as a
threaded backend's ``threads``, left out);
``measures`` those of the measures it computes. ``resolved`` is not part of ``config_sha256``, which
checks the config as given. :func:`check_resolved` resolves the options again with the installed plugins
and refuses a folder whose record differs, in one line.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import re
from collections.abc import Callable
from typing import Any

from gaitlab.api.config import build_config
from gaitlab.api.errors import ConfigError
from gaitlab.api.faults import plugin_code
from gaitlab.runs.config import RunConfig

#: Warnings of a run: the CLI prints them on stderr as 'gaitlab: warning: ...'.
log = logging.getLogger("gaitlab")

#: The ``gaitlab run`` option that gives each kind's options.
OPTION_FLAGS = {"optimizer": "--optimizer-opt", "controller": "--controller-opt", "fitness": "--fitness-opt",
                "backend": "--backend-opt"}


@dataclasses.dataclass(frozen=True)
class Difference:
    """One option whose resolved value differs: ``recorded`` / ``current`` are JSON data, :data:`MISSING`
    where the option did not exist."""

    kind: str  # optimizer, controller, fitness, backend, measure
    plugin: str  # its registered name (a backend at a profile: "mujoco@fast")
    option: str
    recorded: Any
    current: Any


#: The value of an option that one side does not have.
MISSING = object()


def _json(value: Any) -> Any:
    """``value`` as JSON data (tuples become lists; anything JSON cannot hold becomes its repr)."""
    return json.loads(json.dumps(value, default=repr))


def _resolve(registry, kind: str, name: str, given: Any) -> dict | None:
    """The ``Config`` of plugin ``name`` of ``kind`` built from ``given``, as JSON data (None: its Config is no
    dataclass)."""
    cls = registry.get(kind, name)
    with plugin_code(cls, kind):
        conf = build_config(cls.Config, given, f"{kind} {name!r}")
    if not dataclasses.is_dataclass(conf):
        return None
    return _json(dataclasses.asdict(conf))


def resolved_options(cfg: RunConfig, registry) -> dict[str, Any]:
    """What ``config.json`` records as ``resolved`` for ``cfg`` (see the module's docstring).

    Raises:
        ConfigError: an option a plugin refuses (unknown key, wrong type), naming the plugin.
    """
    from gaitlab.engine.fidelity import resolve_fidelity, score_key
    from gaitlab.engine.measuring import parse_measure
    from gaitlab.engine.multi import is_multi, parse_engine_entries
    from gaitlab.runs.build import measure_specs

    out: dict[str, Any] = {
        "optimizer": _resolve(registry, "optimizer", cfg.optimizer, cfg.optimizer_config),
        "controller": _resolve(registry, "controller", cfg.controller, cfg.controller_config),
        "fitness": _resolve(registry, "fitness", cfg.fitness, cfg.fitness_config),
    }
    entries = parse_engine_entries(cfg.backend) if is_multi(cfg) else ((cfg.backend, cfg.fidelity),)
    backends = {}
    for b, p in entries:
        cls = registry.get("backend", b)
        options = _resolve(registry, "backend", b, resolve_fidelity(cls, p, cfg.backend_config))
        if options is not None and cls.capabilities.threads:  # the executor sets them: never a score
            options.pop("threads", None)
        backends[score_key(b, p)] = options
    out["backends"] = backends
    measures = {}
    for spec in measure_specs(cfg, registry):
        name, options = parse_measure(spec)
        measures[name] = _resolve(registry, "measure", name, options)
    out["measures"] = measures
    return out


def _plugins(cfg: RunConfig, resolved: dict) -> dict[tuple[str, str], Any]:
    """(kind, plugin name) -> options of a ``resolved`` record."""
    out: dict[tuple[str, str], Any] = {}
    for kind, name in (("optimizer", cfg.optimizer), ("controller", cfg.controller), ("fitness", cfg.fitness)):
        if kind in resolved:
            out[kind, name] = resolved[kind]
    for kind, group in (("backend", "backends"), ("measure", "measures")):
        if isinstance(resolved.get(group), dict):
            out.update({(kind, name): opts for name, opts in resolved[group].items()})
    return out


def differences(cfg: RunConfig, recorded: dict, current: dict) -> list[Difference]:
    """The options of ``recorded`` (a folder's ``resolved``) that differ from ``current``
    (:func:`resolved_options` now), plugin by plugin, option by option; a plugin that only one side has
    (a measure an optimizer no longer asks for) is left out."""
    old, new = _plugins(cfg, recorded), _plugins(cfg, current)
    out = []
    for key in new:
        if key not in old or not isinstance(old[key], dict) or not isinstance(new[key], dict):
            continue
        before, now = old[key], new[key]
        for option in [*now, *(k for k in before if k not in now)]:
            b, n = before.get(option, MISSING), now.get(option, MISSING)
            if b is MISSING or n is MISSING or _json(b) != n:
                out.append(Difference(key[0], key[1], option, b, n))
    return out


def _value(v: Any) -> str:
    return "(none)" if v is MISSING else json.dumps(v)


def describe(diffs: list[Difference]) -> str:
    """``optimizer 'ite' length_scale: 0.4 recorded, 0.2 now; backend 'mujoco' ...`` (one line)."""
    parts: dict[tuple[str, str], list[str]] = {}
    for d in diffs:
        parts.setdefault((d.kind, d.plugin), []).append(f"{d.option}: {_value(d.recorded)} recorded, "
                                                        f"{_value(d.current)} now")
    return "; ".join(f"{kind} {plugin!r} {', '.join(opts)}" for (kind, plugin), opts in parts.items())


def _kv_value(v: Any) -> str:
    """``v`` as the value of a ``key=value`` option (:func:`gaitlab.api.config.parse_kv` reads it back): JSON,
    but a plain word unquoted."""
    if isinstance(v, str) and re.fullmatch(r"[A-Za-z_][\w.-]*", v) and v.lower() not in _JSON_WORDS:
        return v
    return json.dumps(v)


#: Plain words that parse_kv reads as something other than a string.
_JSON_WORDS = {"true", "false", "null", "nan", "inf", "infinity"}


def explicit(diffs: list[Difference]) -> str:
    """The recorded values as options to give (``length_scale=0.4,kappa=0.05``); options that one side does
    not have are left out."""
    return ",".join(f"{d.option}={_kv_value(d.recorded)}" for d in diffs
                    if d.recorded is not MISSING and d.current is not MISSING)


def resume_advice(diffs: list[Difference], made_with: str | None) -> str:
    """What ``gaitlab resume`` tells to do about ``diffs``: give the recorded values explicitly to a new run, or
    continue the run with the gaitlab that made it."""
    plugins = dict.fromkeys((d.kind, d.plugin) for d in diffs)
    give = []
    for kind, plugin in plugins:
        opts = explicit([d for d in diffs if (d.kind, d.plugin) == (kind, plugin)])
        if opts:
            give.append(f"--measure {plugin}:{opts}" if kind == "measure" else f"{OPTION_FLAGS[kind]} {opts}")
    give = " ".join(give)
    new = f"start a new run that gives them explicitly ({give})" if give else "start a new run"
    old = f"resume it with the gaitlab that made it ({made_with})" if made_with else "resume it with the gaitlab that made it"
    return f"{new}, or {old}"


def study_advice(diffs: list[Difference], made_with: str | None = None) -> str:
    """What a study (``gaitlab bench adapt``, ``gaitlab compare``) tells to do about a run folder it would reuse
    that was made under other plugin defaults: pass the optimizer's recorded values explicitly (to get the runs
    as they were made), or use a new ``--out`` folder (for this gaitlab's defaults)."""
    mine = [d for d in diffs if d.kind == "optimizer"]
    opts = explicit(mine)
    give = f"pass {mine[0].plugin}:{opts} explicitly to get the runs as they were made, or " if opts else ""
    return f"{give}use a new --out folder for this gaitlab's defaults"


def _installed_version() -> str | None:
    from gaitlab.engine.versions import engine_versions

    return engine_versions(("gaitlab",)).get("gaitlab")


#: ``advice(diffs, made_with)``: what a refusal tells to do; ``made_with``: "gaitlab X.Y" that made the folder.
AdviceFn = Callable[[list[Difference], "str | None"], str]


def check_resolved(store, cfg: RunConfig, registry, advice: AdviceFn = resume_advice) -> None:
    """Refuse the run folder of ``store`` (config ``cfg``) when the options its plugins resolve to now differ
    from those it recorded: ConfigError in one line naming the folder, each plugin and option with the recorded
    and the current value, and ``advice(diffs, gaitlab version that made the folder)``. A folder made before
    gaitlab recorded them gets one warning that its options cannot be checked."""
    record = store.read_record()
    recorded = record.get("resolved")
    versions = record.get("versions")
    made_with = versions.get("gaitlab") if isinstance(versions, dict) else None
    if not isinstance(made_with, str) or made_with == _installed_version():
        made_with = None  # unknown, or the same version number (a build of it before the default changed)
    else:
        made_with = f"gaitlab {made_with}"
    if recorded is None:
        log.warning("run folder %r records only the options it was given, not those its plugins resolved them to "
                    "(it was made before gaitlab recorded them): a changed default cannot be detected",
                    str(store.path))
        return
    if not isinstance(recorded, dict):
        raise ConfigError(f"{str(store.path / 'config.json')!r} is damaged (its 'resolved' is not an object)")
    try:
        current = resolved_options(cfg, registry)
    except ConfigError as exc:
        raise ConfigError(f"run folder {str(store.path)!r}: {exc}") from None
    diffs = differences(cfg, recorded, current)
    if diffs:
        raise ConfigError(f"run folder {str(store.path)!r} was made with other plugin defaults than this gaitlab's: "
                          f"{describe(diffs)}; {advice(diffs, made_with)}")
