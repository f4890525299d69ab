"""A seat belt between vehicle and occupant: slack, a stretchy web, a pretensioner and a
load limiter. An algebraic law with one state (the belt paid out), so its force follows
its inputs directly. Standard library only: this module is bundled into the FMUs.

With the excursion ``d = x_occupant - x_vehicle`` [m] and its rate ``d'`` [m/s]:

* the free length is ``L = slack - pretension (once t >= fire_time) + payout``;
* the tension is ``F = 0`` while ``d <= L``, else ``F = max(0, stiffness (d - L) +
  damping d')``; with the pretensioner and load limiter idle (``pretension = 0``, a
  ``load_limit`` never reached) that is exactly ``F = max(0, k (d - slack) + c d')``;
* the load limiter caps F at ``load_limit`` by paying out belt: wherever the law would
  exceed the limit, ``payout`` grows until it does not. It never shrinks, so once the load
  falls the belt unloads along ``stiffness`` from the longer free length.

The belt pulls the occupant rearward and the vehicle forward (toward the barrier) with F.

Defaults are representative of lumped occupant-restraint models of a frontal crash (after
Huang, *Vehicle Crash Mechanics*, CRC Press 2002): 25 mm of slack, a restraint stiffness of
150 kN/m (about 7 Hz with a 77.7 kg occupant), damping of 1.4 kN s/m (about 20 % of
critical), and a pretensioner that takes up 20 mm at 12 ms. The one lumped restraint
carries the whole occupant load (shoulder belt, lap belt and, in a car, the airbag), so its
limit of 20 kN (26 g on 77.7 kg) is well above a shoulder belt's own limiter of 3 to 6 kN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .restraint import RESTRAINT_INPUTS
from .spec import ModelSpec, Parameter, Signal, check_fields, check_finite

__all__ = ["BELT_INPUTS", "BELT_OUTPUTS", "BELT_PARAMETERS", "SPEC", "BeltModel", "BeltParameters"]

_INF = math.inf

#: The belt's parameters, in the order the FMU declares them.
BELT_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("slack", "m", 0.025, 0.0, _INF, False, True,
                  "free belt length before it takes load (excursion at first tension)"),
        Parameter("stiffness", "N/m", 1.5e5, 0.0, _INF, True, True,
                  "restraint stiffness once the slack is taken up"),
        Parameter("damping", "N.s/m", 1.4e3, 0.0, _INF, False, True,
                  "restraint damping on the excursion rate"),
        Parameter("load_limit", "N", 2.0e4, 0.0, _INF, True, True,
                  "load limiter: the belt pays out rather than exceed this tension"),
        Parameter("fire_time", "s", 0.012, 0.0, _INF, False, True,
                  "time the pretensioner fires, from first contact"),
        Parameter("pretension", "m", 0.02, 0.0, _INF, False, True,
                  "slack the pretensioner takes up when it fires (0: no pretensioner)"),
    )
}

#: The inputs: the vehicle's and the occupant's motion, as every restraint takes them.
BELT_INPUTS: dict[str, Signal] = RESTRAINT_INPUTS

#: The outputs of the belt (FMU names).
BELT_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F", "N", "belt tension >= 0: pulls the occupant rearward and the vehicle "
                         "forward"),
        Signal("excursion", "m", "occupant excursion relative to the vehicle, "
                                 "x_occupant - x_vehicle"),
        Signal("payout", "m", "belt paid out by the load limiter"),
    )
}

#: The Belt as the world outside its physics sees it. Its tension follows its inputs
#: directly (an algebraic law), which a master must know to order its evaluation.
SPEC = ModelSpec(
    name="Belt",
    description="Seat belt with slack, pretensioner and load limiter (crashfmu)",
    parameters=BELT_PARAMETERS, inputs=BELT_INPUTS, outputs=BELT_OUTPUTS,
    locals={"time": Signal("time", "s", "time since first contact, for the pretensioner")},
    feedthrough={"F": tuple(BELT_INPUTS), "excursion": ("x_vehicle", "x_occupant")},
    stop_time=0.15, step_size=1e-4)


@dataclass(frozen=True)
class BeltParameters:
    """Validated belt parameters (see ``BELT_PARAMETERS`` for units and ranges)."""

    slack: float = BELT_PARAMETERS["slack"].default
    stiffness: float = BELT_PARAMETERS["stiffness"].default
    damping: float = BELT_PARAMETERS["damping"].default
    load_limit: float = BELT_PARAMETERS["load_limit"].default
    fire_time: float = BELT_PARAMETERS["fire_time"].default
    pretension: float = BELT_PARAMETERS["pretension"].default

    def __post_init__(self) -> None:
        check_fields(self, BELT_PARAMETERS)


class BeltModel:
    """The belt's law and its one state, ``payout`` [m], at time ``time`` [s]."""

    def __init__(self, params: BeltParameters) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Back to the start: nothing paid out, the pretensioner not fired, t = 0."""
        self.payout = 0.0
        self.time = 0.0

    def free_length(self, time: float) -> float:
        """Excursion [m] at which the belt starts to pull, at ``time`` [s]."""
        p = self.params
        fired = p.pretension if time >= p.fire_time else 0.0
        return p.slack - fired + self.payout

    def tension(self, excursion: float, rate: float, time: float) -> float:
        """The law without the load limiter's cap [N], >= 0."""
        p = self.params
        stretch = excursion - self.free_length(time)
        if not stretch > 0.0:
            return 0.0
        force = p.stiffness * stretch + p.damping * rate
        return force if force > 0.0 else 0.0

    def force(self, excursion: float, rate: float, time: float | None = None) -> float:
        """Belt tension [N] for this excursion [m] and its rate [m/s], capped at the load
        limit (at the model's own time unless ``time`` [s] is given)."""
        force = self.tension(excursion, rate, self.time if time is None else time)
        limit = self.params.load_limit
        return limit if force > limit else force

    def commit(self, excursion: float, rate: float) -> None:
        """Pay out whatever belt keeps the tension at the limit, at the model's time.

        Raises ValueError, changing nothing, for inputs that are not finite.
        """
        for name, value in (("excursion", excursion), ("excursion rate", rate)):
            if not math.isfinite(value):
                check_finite(name, value, "m" if name == "excursion" else "m/s")
        excess = self.tension(excursion, rate, self.time) - self.params.load_limit
        if excess > 0.0:
            self.payout += excess / self.params.stiffness

    def advance(self, h: float, excursion: float, rate: float) -> None:
        """Commit the payout for the inputs at the step's start, then move on ``h`` s."""
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        self.commit(excursion, rate)
        self.time += h
