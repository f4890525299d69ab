"""A lumped occupant: one mass, held back by the restraints' forces.

``m x'' = -(F_belt + F_airbag)`` in the ground frame, with the vehicle's sign convention (x
toward the barrier, from the vehicle's point of first contact). The belt tension ``F_belt``
>= 0 and the airbag force ``F_airbag`` >= 0 push the occupant rearward; an input per
restraint, so that each restraint's force stays its own signal. Their sum is the output
``F_restraint``, the load the occupant puts back into the vehicle (a direct feedthrough of
both inputs). Held constant over a communication step, the force gives a parabola, so
``advance`` is exact. Standard library only: this module is bundled into the FMUs.

With no airbag connected, ``F_airbag`` stays 0.0 and ``F_belt + 0.0`` is ``F_belt`` to the
bit: a belt-only system runs exactly as before the airbag input existed.

The default mass is the Hybrid III 50th-percentile adult male's, 171 lb (77.7 kg), as
usually cited for the dummy of 49 CFR Part 572 Subpart E.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .spec import ModelSpec, Parameter, Signal, check_fields, check_finite

__all__ = ["OCCUPANT_INPUTS", "OCCUPANT_OUTPUTS", "OCCUPANT_PARAMETERS", "SPEC", "OccupantModel",
           "OccupantParameters"]

_INF = math.inf

#: The occupant's parameters, in the order the FMU declares them.
OCCUPANT_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("mass", "kg", 77.7, 0.0, _INF, True, True,
                  "occupant mass (default: Hybrid III 50th-percentile male, 77.7 kg)",
                  label="Occupant mass"),
        Parameter("speed", "m/s", 13.89, -_INF, _INF, True, True,
                  "initial velocity toward the barrier; a system sets it to the "
                  "vehicle's impact speed",
                  label="Occupant initial speed"),
    )
}

#: The input of the occupant (FMU name).
OCCUPANT_INPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F_belt", "N", "belt tension on the occupant, >= 0, acting rearward"),
        Signal("F_airbag", "N", "airbag force on the occupant, >= 0, acting rearward "
                                "(0 when no airbag is connected)"),
    )
}

#: The outputs of the occupant (FMU names). Its motion is that of its one body, named
#: ``occupant``: a system's metrics and figure find it by that tag and name their metrics
#: after it (``occupant_excursion``, ``occupant_peak_deceleration``).
OCCUPANT_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x", "m", "occupant displacement in the ground frame, toward the barrier",
               body="occupant"),
        Signal("v", "m/s", "occupant velocity, positive toward the barrier",
               body="occupant"),
        Signal("a", "m/s2", "occupant acceleration, positive toward the barrier",
               body="occupant"),
        Signal("F_restraint", "N", "sum of the restraint forces on the occupant, "
                                   "F_belt + F_airbag: what the restraints put on the "
                                   "vehicle"),
    )
}

#: The Occupant as the world outside its physics sees it.
SPEC = ModelSpec(
    name="Occupant",
    description="Lumped occupant mass restrained by belt and airbag forces (crashfmu)",
    parameters=OCCUPANT_PARAMETERS, inputs=OCCUPANT_INPUTS, outputs=OCCUPANT_OUTPUTS,
    locals={"F_applied": Signal("F_applied", "N",
                                "F_belt + F_airbag held over the last step (behind the "
                                "output a)")},
    feedthrough={"F_restraint": ("F_belt", "F_airbag")},
    stop_time=0.15, step_size=1e-4, role="occupant")


@dataclass(frozen=True)
class OccupantParameters:
    """Validated occupant parameters: mass [kg] > 0 and initial velocity [m/s]."""

    mass: float = OCCUPANT_PARAMETERS["mass"].default
    speed: float = OCCUPANT_PARAMETERS["speed"].default

    def __post_init__(self) -> None:
        check_fields(self, OCCUPANT_PARAMETERS)


class OccupantModel:
    """State and exact stepping of the occupant mass under a piecewise-constant belt force.

    Attributes: ``x`` [m], ``v`` [m/s], ``a`` [m/s^2] (for the force of the last step) and
    ``F_applied`` [N], that force.
    """

    def __init__(self, params: OccupantParameters) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Back to the start: at x = 0, moving at the initial velocity, no belt force."""
        self.x = 0.0
        self.v = self.params.speed
        self.F_applied = 0.0
        self.a = 0.0

    @staticmethod
    def restraint_force(f_belt: float, f_airbag: float = 0.0) -> float:
        """The restraints' total force on the occupant [N]: belt plus airbag."""
        return f_belt + f_airbag

    def advance(self, h: float, f_belt: float, f_airbag: float = 0.0) -> None:
        """Step exactly by ``h`` seconds with the belt force held at ``f_belt`` [N] and
        the airbag force at ``f_airbag`` [N].

        Raises ValueError (and changes nothing) for a step that is not a finite number
        > 0 or a force that is not finite.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise InputError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        if not math.isfinite(f_belt):
            check_finite("F_belt", f_belt, "N")
        if not math.isfinite(f_airbag):
            check_finite("F_airbag", f_airbag, "N")
        f_belt = self.restraint_force(f_belt, f_airbag)
        accel = -f_belt / self.params.mass
        x1 = self.x + h * (self.v + 0.5 * accel * h)
        v1 = self.v + accel * h
        if not math.isfinite(x1 + v1):
            raise InputError(f"F_belt + F_airbag = {f_belt!r} N over a step of {h:g} s drives the "
                             f"occupant beyond floating-point range")
        self.x, self.v, self.a, self.F_applied = x1, v1, accel, f_belt
