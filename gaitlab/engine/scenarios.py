"""Damage scenarios: named lists of defect specs, registered as plugins (``gaitlab_register_scenarios``).

A plugin registers a :class:`Scenario` (``register(name, Scenario(...))`` or ``"module:attr"``) or a family,
a tuple of Scenarios that ``gaitlab bench`` and ``gaitlab scenarios`` expand (``all-leg-loss``).
"""

from __future__ import annotations

from gaitlab.api.errors import ConfigError, PluginError
from gaitlab.api.scenarios import Scenario, leg_loss


def _registered(registry) -> dict[str, object]:
    out = {}
    for name in registry.names("scenario"):
        obj = registry.get("scenario", name)
        if not (isinstance(obj, Scenario) or (isinstance(obj, tuple) and obj and all(isinstance(s, Scenario) for s in obj))):
            raise PluginError(f"scenario {name!r} is not a gaitlab.api.scenarios.Scenario or a tuple of them")
        out[name] = obj
    return out


def scenarios(registry=None) -> tuple[dict[str, Scenario], dict[str, tuple[Scenario, ...]]]:
    """(named scenarios, families) of every loaded plugin, in registration order."""
    from gaitlab.engine.registry import get_registry

    reg = _registered(registry if registry is not None else get_registry())
    single = {n: s for n, s in reg.items() if isinstance(s, Scenario)}
    families = {n: s for n, s in reg.items() if isinstance(s, tuple)}
    return single, families


def get_scenario(name: str, registry=None) -> Scenario:
    """The scenario ``name`` (a family member such as ``leg-loss:FR+MR`` too, and ``leg-loss:<legs>`` for the
    legs of any robot); ConfigError if unknown."""
    single, families = scenarios(registry)
    if name in single:
        return single[name]
    for members in families.values():
        for s in members:
            if s.name == name:
                return s
    if isinstance(name, str) and name.startswith("leg-loss:") and all(name[len("leg-loss:"):].split("+")):
        return leg_loss(tuple(name[len("leg-loss:"):].split("+")))
    if name in families:
        raise ConfigError(f"scenario {name!r} is a family of {len(families[name])} scenarios; pick one, e.g. "
                          f"{families[name][0].name!r} (see 'gaitlab scenarios')")
    raise ConfigError(f"unknown scenario {name!r}; available: {', '.join(single)}, {', '.join(families)} "
                      "(see 'gaitlab scenarios')")


def check_scenario(name: str, robot, registry=None) -> None:
    """ConfigError (one line) if scenario ``name`` names legs that ``robot`` does not have."""
    scenario = get_scenario(name, registry)
    named = [d["leg"] for d in scenario.defects if isinstance(d.get("leg"), str)]
    missing = [leg for leg in dict.fromkeys(named) if leg not in robot.leg_names]
    if missing:
        raise ConfigError(f"scenario {name!r} ({scenario.description}) names leg(s) {', '.join(missing)}, which "
                          f"robot {robot.name!r} does not have (legs {', '.join(robot.leg_names)}); "
                          "leg-loss:<legs> works for any robot")


def expand(name: str, registry=None) -> tuple[Scenario, ...]:
    """A scenario, or every member of a family."""
    _, families = scenarios(registry)
    if name in families:
        return families[name]
    return (get_scenario(name, registry),)
