"""Reading speeds, lengths and forces as crash engineers write them ("50km/h", "636mm")."""

from __future__ import annotations

import math
import re

from .model.spec import G_STANDARD

__all__ = ["KMH", "PLAUSIBLE_BARE", "bare_number_warning", "kind_of_unit", "parse_quantity",
           "significant"]

#: One km/h in m/s.
KMH = 1.0 / 3.6

_FACTORS = {
    "speed": {"m/s": 1.0, "km/h": KMH, "kph": KMH, "mph": 0.44704},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "mass": {"kg": 1.0, "t": 1000.0},
    "acceleration": {"m/s2": 1.0, "m/s^2": 1.0, "g": G_STANDARD},
    "force": {"n": 1.0, "kn": 1e3},
    "dimensionless": {"": 1.0, "%": 0.01},
    "time": {"s": 1.0, "ms": 1e-3},
    "stiffness": {"n/m": 1.0, "kn/m": 1e3, "n/mm": 1e3, "kn/mm": 1e6},
    "damping": {"n.s/m": 1.0, "ns/m": 1.0, "kn.s/m": 1e3, "kns/m": 1e3},
    "frequency": {"rad/s": 1.0},
}
_SI = {"speed": "m/s", "length": "m", "mass": "kg", "acceleration": "m/s2", "force": "N",
       "dimensionless": "", "time": "s", "stiffness": "N/m", "damping": "N.s/m",
       "frequency": "rad/s"}
#: The kind of quantity of each unit the models' tables use (crashfmu.model.spec.UNITS).
_KIND_OF_UNIT = {"1": "dimensionless", "": "dimensionless",
                 **{unit: kind for kind, unit in _SI.items() if unit}}


def kind_of_unit(unit: str) -> str:
    """The kind of quantity a model's unit measures (``"m/s"`` -> ``"speed"``): which units
    a value of it may be written in."""
    try:
        return _KIND_OF_UNIT[unit]
    except KeyError:
        raise ValueError(f"the unit {unit!r} is not one crashfmu reads; known: "
                         f"{', '.join(u for u in _KIND_OF_UNIT if u)}") from None
#: Above these a bare number (taken in SI) is more likely a unit left out: the largest crush,
#: speed and time a frontal crash test plausibly has [m, m/s, s]. The paper's own slip was a
#: crush of 0.636 m printed as 0.636 mm.
PLAUSIBLE_BARE = {"length": 2.0, "speed": 100.0, "time": 1.0}
_BARE_HINT = {"length": "mm", "speed": "km/h", "time": "ms"}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(text: str | float, kind: str, name: str) -> float:
    """Return ``text`` in SI units; a bare number is taken as already in SI.

    ``kind`` is one of speed, length, mass, acceleration, force, dimensionless.
    Raises ValueError naming ``name``, the text and the units accepted.
    """
    if isinstance(text, (int, float)):
        return float(text)
    factors = _FACTORS[kind]
    match = _NUMBER.match(text)
    unit = match.group(2).lower().replace(" ", "") if match else None
    if match is None and text.strip().lower() in ("nan", "inf", "-inf", "+inf"):
        raise ValueError(f"{name} = {text!r} is not allowed: {name} must be a finite number")
    if unit == "":
        return float(match.group(1)) if match else math.nan  # a bare number is SI
    if match is None or unit not in factors:
        accepted = ", ".join(u for u in factors if u) or "none"
        raise ValueError(f"{name} = {text!r} is not understood: write a number, in "
                         f"{_SI[kind] or 'no unit'} or with one of the units {accepted} "
                         f"(for example {_example(kind)})")
    value = float(match.group(1)) * factors[unit]
    if not math.isfinite(value):
        raise ValueError(f"{name} = {text!r} is not a finite number")
    return value


def bare_number_warning(text: str | float, kind: str, name: str) -> str | None:
    """A warning when ``text`` is a bare number implausibly large for its quantity.

    A written unit never warns: the user said what they meant.
    """
    limit = PLAUSIBLE_BARE.get(kind)
    if limit is None:
        return None
    match = _NUMBER.match(str(text))
    if match is None or match.group(2) != "" or not abs(float(match.group(1))) > limit:
        return None
    value = float(match.group(1))
    return (f"{name} = {text} has no unit, so it is taken as {value:g} {_SI[kind]}; over "
            f"{limit:g} {_SI[kind]} is unusual for a crash test. If you meant "
            f"{value:g} {_BARE_HINT[kind]}, write {value:g}{_BARE_HINT[kind]}")


def _example(kind: str) -> str:
    return {"speed": "50km/h or 13.89", "length": "636mm or 0.636", "mass": "1500",
            "acceleration": "9.81 or 1g", "force": "2kN", "dimensionless": "0.157 or 15.7%",
            "time": "0.1ms or 1e-4", "stiffness": "120kN/m or 1.2e5",
            "damping": "1kNs/m or 1000", "frequency": "21.8"}[kind]


def significant(value: float, digits: int = 6) -> str:
    """A number for a table: ``digits`` significant digits, "-" when it is not finite."""
    return f"{value:.{digits}g}" if math.isfinite(value) else "-"
