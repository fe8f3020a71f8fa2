"""Robots by name: ``--robot`` parsed and built through the registry (``gaitlab_register_robots``)."""

from __future__ import annotations

from gaitlab.api.robot import LeggedRobot

#: File name endings that ``--robot`` reads as a model file to import (robot ``imported``, option ``path``).
MODEL_SUFFIXES = (".xml", ".mjcf", ".urdf")


def parse_robot(text: str) -> tuple[str, dict]:
    """``"NAME"``, ``"NAME:key=value,..."`` or a model file ``"path/to/model.xml"`` (``.urdf``, ``.mjcf``;
    options after ``:`` too, as in ``ant.xml:kp=50``) -> (registered name, options)."""
    from gaitlab.api.config import parse_kv
    from gaitlab.api.errors import ConfigError

    if not isinstance(text, str):
        raise ConfigError(f"robot: expected a registered robot's name, got a {type(text).__name__}")
    head, sep, rest = text.partition(":")
    for suffix in MODEL_SUFFIXES:  # a path may hold ':' itself: split at the ':' after the suffix
        at = text.lower().find(suffix + ":")
        if text.lower().endswith(suffix) or at >= 0:
            end = len(text) if text.lower().endswith(suffix) else at + len(suffix)
            head, sep, rest = text[:end], text[end:end + 1], text[end + 1:]
            options = parse_kv(rest, f"robot {head!r}") if sep else {}
            if "path" in options:
                raise ConfigError(f"robot {head!r}: 'path' is the file itself, not an option")
            return "imported", {"path": head, **options}
    name = head.strip()
    if not name:
        raise ConfigError(f"robot {text!r}: expected NAME, NAME:key=value,... or a model file (.xml, .urdf)")
    return name, (parse_kv(rest, f"robot {name!r}") if sep else {})


def _check_options(name: str, factory, options: dict) -> None:
    """ConfigError for an option the factory does not take (its keyword parameters are the options)."""
    import inspect

    from gaitlab.api.errors import ConfigError

    if not options:
        return
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin or a C callable: let the call decide
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    known = [n for n, p in params.items() if n != "name" and p.kind in
             (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    for key in options:
        if key not in known:
            raise ConfigError(f"robot {name!r}: unknown option {key!r}; options: {', '.join(known) or 'none'}")


def build_robot(name: str, registry=None) -> LeggedRobot:
    """The robot ``name`` names (see :func:`parse_robot`) built by its registered factory, called with the
    options as keyword arguments; ConfigError naming the robots there are, or a bad option."""
    from gaitlab.api.errors import ConfigError, PluginError
    from gaitlab.engine.registry import get_registry

    key, options = parse_robot(name)
    registry = registry if registry is not None else get_registry()
    names = registry.names("robot")
    if key not in names:
        raise ConfigError(f"unknown robot {key!r}; available: {', '.join(names) or 'none'} "
                          "(or a model file: .xml, .urdf)")
    factory = registry.get("robot", key)
    _check_options(key, factory, options)
    try:
        robot = factory(**options)
    except ConfigError:
        raise
    except TypeError as exc:
        if options and "keyword argument" in str(exc):  # an option a **kwargs factory passed on did not fit
            raise ConfigError(f"robot {key!r}: unknown option ({exc})") from exc
        raise PluginError(f"robot {key!r} could not be built: {type(exc).__name__}: {exc}") from exc
    except Exception as exc:
        raise PluginError(f"robot {key!r} could not be built: {type(exc).__name__}: {exc}") from exc
    if not isinstance(robot, LeggedRobot):
        raise PluginError(f"robot {key!r}: its factory returned {type(robot).__name__}, not a legged robot "
                          "(see gaitlab.api.robot.LeggedRobot)")
    return robot


def default_controller(robot: str | None = None, registry=None) -> str:
    """The controller used where none is named: ``sincos`` (the study's gait law) for a robot whose legs are
    the parametric coxa-femur-tibia chain, else ``sine`` (one sine per joint, started from a phase pattern of
    the detected legs: it drives any legged robot, imported ones too). ``robot``: a robot spec (default the
    hexapod)."""
    from gaitlab.api.robot import three_joint_legs

    return "sincos" if three_joint_legs(build_robot(robot or "hexapod", registry)) else "sine"
