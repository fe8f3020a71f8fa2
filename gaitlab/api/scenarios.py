"""Damage scenarios: named lists of defect specs, registered as plugins (``gaitlab_register_scenarios``).

A plugin registers a :class:`Scenario` (``register(name, Scenario(...))`` or ``"module:attr"``) or a family,
a tuple of Scenarios that ``gaitlab bench`` and ``gaitlab scenarios`` expand (``all-leg-loss``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Scenario:
    """A named list of defect specs (``{"name": defect, **options}``)."""

    name: str
    description: str
    defects: tuple[dict, ...]



def leg_loss(legs: tuple[str, ...]) -> Scenario:
    """The scenario ``leg-loss:<A>+<B>...``: the legs named removed (any robot that has them)."""
    label = "+".join(legs)
    return Scenario(f"leg-loss:{label}", f"leg{'s' if len(legs) > 1 else ''} {label} removed",
                    tuple({"name": "remove-leg", "leg": leg} for leg in legs))
