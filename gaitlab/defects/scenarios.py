"""Named damage scenarios: lists of defect specs, legs named as the default hexapod names them.

Hexapod legs: FR, MR, RR, RL, ML, FL (the study's legs 1..6, numbered around the body). A scenario that names
a leg a robot does not have refuses to run on it (one line). ``all-leg-loss`` is a family: the hexapod's 6
single-leg and 15 two-leg losses, named ``leg-loss:<legs>``; ``leg-loss:<legs>`` (e.g. ``leg-loss:R2+L3``)
works for the legs of any robot (see :func:`gaitlab.engine.scenarios.get_scenario`).
"""

from __future__ import annotations

import itertools

from gaitlab.api.scenarios import Scenario, leg_loss  # noqa: F401  (re-exported)
from gaitlab.engine.scenarios import expand, get_scenario  # noqa: F401  (re-exported)

LEG_NAMES = ("FR", "MR", "RR", "RL", "ML", "FL")


def _remove(*legs: int) -> tuple[dict, ...]:
    return tuple({"name": "remove-leg", "leg": LEG_NAMES[leg]} for leg in legs)


def _leg_loss(legs: tuple[int, ...]) -> Scenario:
    return leg_loss(tuple(LEG_NAMES[i] for i in legs))


SCENARIOS: dict[str, Scenario] = {s.name: s for s in [
    Scenario("intact", "no damage", ()),
    Scenario("study-light", "the study's light damage: front leg FR partially removed (tibia cut to 40 %)",
             ({"name": "shorten-leg", "leg": "FR", "fraction": 0.4, "segments": "tibia"},)),
    Scenario("study-heavy", "the study's heavy damage: legs MR and RL removed (asymmetric), FR's tibia servo "
             "locked at 0 rad", _remove(1, 3) + ({"name": "lock-joint", "leg": "FR", "joint": "tibia", "angle": 0.0},)),
    Scenario("S1", "one failed leg: FR removed", _remove(0)),
    Scenario("S2", "two opposite legs: MR and ML removed", _remove(1, 4)),
    Scenario("S3", "two legs one apart: FR and RR removed", _remove(0, 2)),
    Scenario("S4", "two adjacent legs: FR and MR removed", _remove(0, 1)),
    Scenario("slippery", "floor friction cut to 30 %", ({"name": "friction", "factor": 0.3},)),
    Scenario("weak-front", "FR's servos at 30 % torque", ({"name": "weak-motor", "leg": "FR", "factor": 0.3},)),
]}

def _shortened(legs: tuple[int, ...], fraction: float = 0.3) -> Scenario:
    names = tuple(LEG_NAMES[i] for i in legs)
    return Scenario(f"shortened:{'+'.join(names)}", f"legs {', '.join(names)} cut to {fraction:.0%} (femur and tibia)",
                    tuple({"name": "shorten-leg", "leg": n, "fraction": fraction, "segments": "tibia+femur"}
                          for n in names))


#: The pairs of legs the training damages use: two of each kind (opposite, one apart, adjacent).
TRAINING_PAIRS = ((0, 3), (1, 4), (0, 2), (1, 3), (0, 1), (2, 3))

#: The training damages of the damage-aware priors (``gaitlab priors build``): legs shortened, never lost,
#: so that none is a test damage of ``all-leg-loss``. Every single leg, and two pairs of each kind
#: (opposite, one apart, adjacent).
PRIOR_TRAINING = tuple(_shortened((i,)) for i in range(6)) + tuple(_shortened(pair) for pair in TRAINING_PAIRS)


def _mirrored(legs: tuple[int, ...]) -> tuple[int, ...]:
    """The legs' mirror images across the body's long axis (FR <-> FL, MR <-> ML, RR <-> RL), sorted."""
    return tuple(sorted(len(LEG_NAMES) - 1 - i for i in legs))


#: The training set closed under the robot's mirror image (``prior-training-mirrored``): the 12 shortened legs
#: and the mirror images of their pairs that are not among them (RR+FL, RL+FL, RR+ML, ML+FL), so that each
#: pair of legs and its mirror pair train alike. The hexapod is left-right symmetric: a repertoire for a pair
#: says as much about its mirror pair. Still no leg is lost.
PRIOR_TRAINING_MIRRORED = PRIOR_TRAINING + tuple(
    _shortened(m) for m in dict.fromkeys(_mirrored(p) for p in TRAINING_PAIRS) if m not in TRAINING_PAIRS)


#: Every leg and every pair of legs shortened (``prior-training-pairs``, 21 damages): the mirrored set, then the
#: five pairs it lacks (FR+ML, FR+FL, MR+RR, MR+FL, RL+ML), so that each of the 21 leg losses has its legs
#: shortened among the training damages; still no leg is lost.
PRIOR_TRAINING_PAIRS = PRIOR_TRAINING_MIRRORED + tuple(
    _shortened(p) for p in itertools.combinations(range(6), 2)
    if _shortened(p).name not in {s.name for s in PRIOR_TRAINING_MIRRORED})


def _weak(legs: tuple[int, ...], factor: float = 0.2) -> Scenario:
    names = tuple(LEG_NAMES[i] for i in legs)
    return Scenario(f"weak:{'+'.join(names)}", f"legs {', '.join(names)}: every servo at {factor:.0%} torque",
                    tuple({"name": "weak-motor", "leg": n, "joint": "all", "factor": factor} for n in names))


def _locked(leg: int, joint: str = "femur", angle: float = 0.0) -> Scenario:
    name = LEG_NAMES[leg]
    return Scenario(f"locked:{name}-{joint}", f"leg {name}'s {joint} servo seized at {angle:g} rad",
                    ({"name": "lock-joint", "leg": name, "joint": joint, "angle": angle},))


#: A wider training set (``prior-training-mixed``), three kinds of damage short of a lost leg: the 12 shortened
#: legs, the same legs and pairs with every servo at 20 % torque, and each leg's femur seized at 0 rad. No leg
#: is lost, so none is a test damage of ``all-leg-loss``.
PRIOR_TRAINING_MIXED = PRIOR_TRAINING + tuple(_weak((i,)) for i in range(6)) + tuple(
    _weak(pair) for pair in TRAINING_PAIRS) + tuple(_locked(i) for i in range(6))

#: The legs and pairs of the mirrored training set, in its order.
MIRRORED_LEGS = tuple((i,) for i in range(6)) + TRAINING_PAIRS + tuple(
    m for m in dict.fromkeys(_mirrored(p) for p in TRAINING_PAIRS) if m not in TRAINING_PAIRS)


def _held_up(legs: tuple[int, ...], femur: float = -1.5, tibia: float = 0.0, kind: str = "lifted",
             note: str = "the foot rarely touches the floor") -> Scenario:
    names = tuple(LEG_NAMES[i] for i in legs)
    return Scenario(f"{kind}:{'+'.join(names)}", f"legs {', '.join(names)} held up: femur seized at {femur:g} rad, tibia "
                    f"at {tibia:g} rad ({note})",
                    tuple({"name": "lock-joint", "leg": n, "joint": j, "angle": a}
                          for n in names for j, a in (("femur", femur), ("tibia", tibia))))


#: The mirrored set's 16 legs and pairs held off the floor instead of shortened (``prior-training-lifted``): each
#: femur seized raised at -1.5 rad, its tibia at 0 rad, so that the foot touches the floor as little as a lost
#: leg's (a duty factor of 0-0.15 under the default map's best gaits) while the leg, its mass and its coxa stay.
#: Seized servos, not lost legs: none is a test damage of ``all-leg-loss``.
PRIOR_TRAINING_LIFTED = tuple(_held_up(legs) for legs in MIRRORED_LEGS)

#: The same legs and pairs pointing straight up (``prior-training-raised``): femur seized at -1.5 rad and tibia
#: at +1.5 rad, so the foot sits about 0.2 m above the coxa and never reaches the floor, where a lifted leg's
#: outstretched tibia can still catch it when the body rolls (a lifted leg's outrigger, which a lost leg lacks).
#: Seized servos, not lost legs: none is a test damage of ``all-leg-loss``.
PRIOR_TRAINING_RAISED = tuple(_held_up(legs, tibia=1.5, kind="raised", note="the foot never reaches the floor")
                              for legs in MIRRORED_LEGS)

#: Families of scenarios: name -> members.
FAMILIES: dict[str, tuple[Scenario, ...]] = {
    "all-leg-loss": tuple(_leg_loss(c) for n in (1, 2) for c in itertools.combinations(range(6), n)),
    "prior-training": PRIOR_TRAINING,
    "prior-training-mirrored": PRIOR_TRAINING_MIRRORED,
    "prior-training-pairs": PRIOR_TRAINING_PAIRS,
    "prior-training-mixed": PRIOR_TRAINING_MIXED,
    "prior-training-lifted": PRIOR_TRAINING_LIFTED,
    "prior-training-raised": PRIOR_TRAINING_RAISED,
}
