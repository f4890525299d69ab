"""The occupant's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the README's equation written out again, on purpose
without the FMU's code (standard library only).

``m x'' = -(F_belt + F_airbag)``; ``F_restraint = F_belt + F_airbag`` is what the
restraints put back on the vehicle. One mode, no events.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


class OccupantLaw:
    """The occupant: states ``x`` [m], ``v`` [m/s]; inputs ``F_belt``, ``F_airbag`` [N]."""

    states = ("x", "v")
    clock: tuple[float, ...] = ()
    max_step = math.inf

    def __init__(self, parameters: Mapping[str, float]) -> None:
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "x": (), "v": (), "a": ("F_belt", "F_airbag"),
            "F_restraint": ("F_belt", "F_airbag")}
        self.mass = parameters["mass"]
        self.speed = parameters["speed"]
        # A crash's travel is of the order of a metre, its speeds of the impact speed.
        self.scales = (1.0, max(abs(self.speed), 1.0))

    def start(self) -> list[float]:
        return [0.0, self.speed]

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name == "x":
            return y[0]
        if name == "v":
            return y[1]
        if name == "a":
            return -(u["F_belt"] + u["F_airbag"]) / self.mass
        if name == "F_restraint":
            return u["F_belt"] + u["F_airbag"]
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        return [y[1], -(u["F_belt"] + u["F_airbag"]) / self.mass]

    def events(self) -> dict[str, int]:
        return {}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        raise KeyError(name)

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        return list(y)


def law(parameters: Mapping[str, float]) -> OccupantLaw:
    """The occupant's law for these parameter values (SI units)."""
    return OccupantLaw(parameters)
