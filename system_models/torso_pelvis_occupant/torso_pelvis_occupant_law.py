"""TorsoPelvisOccupant's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the equations of issue 30 written out again, on purpose
without the FMU's code (standard library only).

Two bodies joined by the spine, ``F_spine = spine_stiffness (x_torso - x_pelvis) +
spine_damping (v_torso - v_pelvis)``:

* ``torso_mass x_torso'' = -(F_shoulder + F_airbag + F_spine)``;
* ``pelvis_mass x_pelvis'' = -(F_lap + F_knee) + F_spine``;

both from ``x = 0`` at ``speed``. ``F_restraint`` is the sum of the four inputs, what the
restraints put back on the vehicle. One mode, no events.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


class TorsoPelvisOccupantLaw:
    """States ``x_torso``, ``v_torso``, ``x_pelvis``, ``v_pelvis`` [m, m/s]."""

    states = ("x_torso", "v_torso", "x_pelvis", "v_pelvis")
    clock: tuple[float, ...] = ()

    def __init__(self, parameters: Mapping[str, float]) -> None:
        self.torso_mass = parameters["torso_mass"]
        self.pelvis_mass = parameters["pelvis_mass"]
        self.k = parameters["spine_stiffness"]
        self.c = parameters["spine_damping"]
        self.speed = parameters["speed"]
        forces = ("F_shoulder", "F_airbag", "F_lap", "F_knee")
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "x_torso": (), "v_torso": (), "a_torso": ("F_shoulder", "F_airbag"),
            "x_pelvis": (), "v_pelvis": (), "a_pelvis": ("F_lap", "F_knee"),
            "F_restraint": forces}
        speed = max(abs(self.speed), 1.0)
        self.scales = (1.0, speed, 1.0, speed)
        # The two bodies' relative oscillation on the spine, sqrt(k / reduced mass), is
        # this law's fastest motion: dense output at 1/20 rad of it.
        spine = math.sqrt(self.k * (1.0 / self.torso_mass + 1.0 / self.pelvis_mass))
        self.max_step = 0.05 / spine if spine > 0.0 else math.inf

    def start(self) -> list[float]:
        return [0.0, self.speed, 0.0, self.speed]

    def accelerations(self, y: Sequence[float], u: Mapping[str, float]
                      ) -> tuple[float, float]:
        """(torso, pelvis) accelerations [m/s^2]."""
        x_t, v_t, x_p, v_p = y
        spine = self.k * (x_t - x_p) + self.c * (v_t - v_p)
        torso = -(u["F_shoulder"] + u["F_airbag"] + spine) / self.torso_mass
        pelvis = (spine - (u["F_lap"] + u["F_knee"])) / self.pelvis_mass
        return torso, pelvis

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name in ("x_torso", "v_torso", "x_pelvis", "v_pelvis"):
            return y[self.states.index(name)]
        if name == "a_torso":
            return self.accelerations(y, u)[0]
        if name == "a_pelvis":
            return self.accelerations(y, u)[1]
        if name == "F_restraint":
            return u["F_shoulder"] + u["F_airbag"] + u["F_lap"] + u["F_knee"]
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        torso, pelvis = self.accelerations(y, u)
        return [y[1], torso, y[3], pelvis]

    def events(self) -> dict[str, int]:
        return {}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        raise KeyError(name)

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        return list(y)


def law(parameters: Mapping[str, float]) -> TorsoPelvisOccupantLaw:
    """TorsoPelvisOccupant's law for these parameter values (SI units)."""
    return TorsoPelvisOccupantLaw(parameters)
