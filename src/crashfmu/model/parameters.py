"""The crash model's parameter table and spec (CrashPulse), and the checks derived from it.

Every place that needs a parameter's unit, default, allowed range or description reads it
here: the closed form, the FMU slave, the FMU's model description, the CLI options and the
error messages. Standard library only, because this module is bundled into the FMU.

The vehicle defaults are the paper's frontal example (Luo et al., AIMS Press 2023, §3.3):
1500 kg at 50 km/h (13.89 m/s), 0.636 m of maximum crush, restitution 0.157.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .errors import InputError
from .spec import (
    Calculated,
    ModelSpec,
    Parameter,
    Signal,
    check_fields,
    check_finite,
    check_parameter,
)

__all__ = [
    "CALCULATED",
    "INPUTS",
    "OUTPUTS",
    "PARAMETERS",
    "SPEC",
    "STATE",
    "CrashParameters",
    "DerivedQuantities",
    "check_finite",
    "check_representable",
]

_INF = math.inf

#: The model parameters, in the order the FMU declares them.
PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("mass", "kg", 1500.0, 0.0, _INF, True, True,
                  "vehicle (or impactor) mass",
                  label="Vehicle mass"),
        Parameter("speed", "m/s", 13.89, 0.0, _INF, True, True,
                  "impact speed, toward the barrier",
                  label="Impact speed"),
        Parameter("x_max", "m", 0.636, 0.0, _INF, True, True,
                  "maximum dynamic crush of a single free impact",
                  label="Maximum crush x_max"),
        Parameter("e", "1", 0.157, 0.0, 1.0, True, False,
                  "coefficient of restitution, rebound speed over impact speed",
                  label="Coefficient of restitution e"),
        Parameter("g", "m/s2", 0.0, -_INF, _INF, True, True,
                  "gravity along the impact axis, positive toward the barrier "
                  "(9.81 for a drop weight, 0 for a vehicle)",
                  label="Gravity along the impact axis"),
    )
}


#: The input of the crash model (the coupling force).
INPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F_ext", "N", "external force on the mass along the impact axis, "
                             "positive toward the barrier"),
    )
}

#: The outputs of the crash model (FMU names; the drivers' column names too).
OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x", "m", "displacement of the mass from first contact, toward the barrier"),
        Signal("v", "m/s", "velocity of the mass, positive toward the barrier"),
        Signal("a", "m/s2", "acceleration of the mass, positive toward the barrier"),
        Signal("crush", "m", "deformation of the structure; keeps the permanent set "
                             "after separation"),
        Signal("F", "N", "contact force between mass and barrier, >= 0"),
        Signal("phase", "", "0 free, 1 loading, 2 unloading or reloading", integer=True),
    )
}

#: Quantities derived from the parameters alone (FMU calculated parameters). Each formula
#: is the one source of its quantity: the Python physics evaluates it (``DerivedQuantities``)
#: and the native build writes it into C.
CALCULATED: dict[str, Calculated] = {
    c.name: c
    for c in (
        Calculated("k", "N/m", "mass * (omega * omega)",
                   "loading stiffness m v^2 / x_max^2 (paper Eq 5)"),
        Calculated("k_unload", "N/m", "k / (e * e)", "unloading stiffness k / e^2 (from Eq 8)"),
        Calculated("omega", "rad/s", "speed / x_max", "loading circular frequency v / x_max"),
        Calculated("omega_unload", "rad/s", "omega / e",
                   "unloading circular frequency omega / e (Eq 8)"),
        Calculated("t_max", "s", "pi / (2.0 * omega)", "time of maximum crush pi / (2 omega)"),
        Calculated("t_end", "s", "t_max + pi / (2.0 * omega_unload)",
                   "time of separation t_max + pi / (2 omega_unload)"),
        Calculated("C", "m", "x_max * (1.0 - e * e)", "residual (permanent) crush "
                                                      "x_max (1 - e^2)"),
        Calculated("v_rebound", "m/s", "-e * speed", "velocity at separation, -e v "
                                                     "(negative: away from the barrier)"),
    )
}

#: Internal state the FMU registers as local variables, so that saved FMU states hold it.
STATE: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x_peak", "m", "largest crush so far; unloading and reloading start there"),
        Signal("f_ext_applied", "N", "F_ext held over the last step (behind the output a)",
               attribute="f_ext"),
    )
}

#: CrashPulse as the world outside its physics sees it.
SPEC = ModelSpec(
    name="CrashPulse",
    description=("Spring-mass frontal crash pulse (Luo et al. 2023): bilinear hysteretic "
                 "contact stepped exactly; one free impact reproduces the closed form"),
    parameters=PARAMETERS, inputs=INPUTS, outputs=OUTPUTS, locals=STATE,
    calculated=CALCULATED, stop_time=0.12, step_size=1e-4, role="vehicle")


def check_representable(mass: float, speed: float, x_max: float, e: float,
                        g: float = 0.0) -> None:
    """Refuse a combination whose stiffnesses, frequencies or weight leave float range.

    Each value can be allowed on its own (5e-324 m/s is > 0, 1e308 m/s2 is finite) while
    k = m v^2 / x_max^2 underflows to 0, k / e^2 overflows or the weight m g is infinite;
    the model cannot run on such numbers.
    """
    if not math.isfinite(mass * g):
        raise InputError(f"mass = {mass!r} kg and g = {g!r} m/s2 together give a weight "
                         f"m g = {mass * g!r} N, outside floating-point range")
    try:
        omega = speed / x_max
        derived = {"omega": omega, "omega_unload": omega / e, "k": mass * omega * omega,
                   "k_unload": mass * omega * omega / (e * e)}
    except (ZeroDivisionError, OverflowError):
        derived = {"k_unload": math.nan}
    for name, value in derived.items():
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(
                f"mass = {mass!r} kg, speed = {speed!r} m/s, x_max = {x_max!r} m and "
                f"e = {e!r} together give {name} = {value!r}, outside floating-point "
                f"range: the stiffnesses k, k_unload and frequencies omega, omega_unload "
                f"must be finite numbers > 0")


class _Scope(dict[str, Any]):
    """The names a formula reads, looked up on the object (parameters and, in turn, other
    calculated parameters)."""

    def __init__(self, owner: Any) -> None:
        super().__init__()
        self.owner = owner

    def __missing__(self, name: str) -> Any:
        try:
            return getattr(self.owner, name)
        except AttributeError:  # not the object's: a global of the formula (pi)
            raise KeyError(name) from None


def _calculated(name: str) -> Any:
    """A property evaluating the formula of ``CALCULATED[name]`` on the object's values."""
    c = CALCULATED[name]
    return property(lambda self: c.evaluate(_Scope(self)),
                    doc=f"{c.description[0].upper()}{c.description[1:]} [{c.unit}].")


class DerivedQuantities:
    """What follows from mass, speed, x_max and e (paper Eqs 1-9), written once.

    Plain arithmetic, so the same formulas serve one crash in floats (``CrashParameters``,
    the FMU) and thousands in numpy arrays (``crashfmu.paper.closed_form.Inversion``). The FMU's
    calculated parameters are the formulas of ``CALCULATED``, evaluated as they stand.
    """

    mass: Any
    speed: Any
    x_max: Any
    e: Any

    omega = _calculated("omega")
    omega_unload = _calculated("omega_unload")
    k = _calculated("k")
    k_unload = _calculated("k_unload")
    t_max = _calculated("t_max")
    t_end = _calculated("t_end")
    C = _calculated("C")
    v_rebound = _calculated("v_rebound")

    @property
    def impulse(self) -> Any:
        """Impulse of the barrier on the vehicle m (v' - v) [N s] (Eqs 1, 9)."""
        return self.mass * (self.v_rebound - self.speed)

    @property
    def delta_v(self) -> Any:
        """Velocity change v (1 + e) [m/s], a positive magnitude."""
        return self.speed * (1.0 + self.e)

    @property
    def energy(self) -> Any:
        """Impact energy m v^2 / 2 [J], equal to the maximum deformation energy."""
        return 0.5 * self.mass * self.speed ** 2

    @property
    def energy_lost(self) -> Any:
        """Energy dissipated E (1 - e^2) [J] (Eq 3)."""
        return self.energy * (1.0 - self.e ** 2)

    @property
    def energy_rebound(self) -> Any:
        """Kinetic energy at separation m v'^2 / 2 [J]."""
        return 0.5 * self.mass * self.v_rebound ** 2

    @property
    def peak_force(self) -> Any:
        """Peak contact force k x_max [N], at t_max."""
        return self.k * self.x_max

    @property
    def peak_deceleration(self) -> Any:
        """Peak deceleration v omega [m/s^2], at t_max."""
        return self.speed * self.omega


@dataclass(frozen=True)
class CrashParameters(DerivedQuantities):
    """Validated parameters of one frontal impact, and what follows from them.

    Parameters
    ----------
    mass : float
        Vehicle or impactor mass [kg], > 0.
    speed : float
        Impact speed toward the barrier [m/s], > 0.
    x_max : float
        Maximum dynamic crush of a free impact [m], > 0.
    e : float
        Coefficient of restitution [1], 0 < e <= 1.
    g : float
        Gravity along the impact axis [m/s^2], positive toward the barrier; 0 for a vehicle.

    Raises
    ------
    InputError
        (a ValueError) on construction, for any value outside its range (see ``PARAMETERS``).
    """

    mass: float = PARAMETERS["mass"].default
    speed: float = PARAMETERS["speed"].default
    x_max: float = PARAMETERS["x_max"].default
    e: float = PARAMETERS["e"].default
    g: float = PARAMETERS["g"].default

    def __post_init__(self) -> None:
        check_fields(self, PARAMETERS)
        check_representable(self.mass, self.speed, self.x_max, self.e, self.g)

    @classmethod
    def from_rebound(cls, mass: float, speed: float, x_max: float, rebound_speed: float,
                     g: float = 0.0) -> CrashParameters:
        """Build from a measured rebound speed |v'| [m/s] instead of e (paper Eq 2).

        The rebound speed is a magnitude: it must be finite, > 0 and below the impact
        speed.
        """
        speed = check_parameter("speed", speed, PARAMETERS)
        try:
            rebound = float(rebound_speed)
        except (TypeError, ValueError):
            rebound = math.nan
        if not (math.isfinite(rebound) and 0.0 < rebound < speed):
            raise InputError(
                f"rebound_speed = {rebound_speed!r} m/s is not allowed: the rebound speed "
                f"(magnitude of the velocity at separation) must be a finite number in "
                f"(0, {speed:g}) m/s, that is above 0 and below the impact speed")
        return cls(mass=mass, speed=speed, x_max=x_max, e=rebound / speed, g=g)

    def calculated(self) -> dict[str, float]:
        """All calculated parameters by their FMU names (see ``CALCULATED``)."""
        return {name: float(getattr(self, name)) for name in CALCULATED}
