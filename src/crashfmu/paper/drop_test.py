"""Drop-test design and accident reconstruction helpers (paper §4.2, Table 2; Eq 5-8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError
from ..model.spec import G_STANDARD

__all__ = [
    "Reconstruction",
    "drop_energy",
    "drop_height",
    "drop_speed",
    "equal_energy_height",
    "reconstruct_impact",
]

# Standard gravity by default; the paper's Table 2 uses 9.8.
_G = G_STANDARD


def _positive(name: str, value: float, unit: str) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0):
        raise InputError(f"{name} = {value!r} {unit} is not allowed: {name} must be a "
                         f"finite number > 0 {unit}")
    return number


def drop_energy(mass: float, height: float, g: float = _G) -> float:
    """Potential energy E = m g h [J] of a drop weight of ``mass`` [kg] at ``height`` [m]."""
    return _positive("mass", mass, "kg") * _positive("g", g, "m/s2") * _positive(
        "height", height, "m")


def drop_speed(height: float, g: float = _G) -> float:
    """Impact speed v = sqrt(2 g h) [m/s] after a free fall from ``height`` [m]."""
    return math.sqrt(2.0 * _positive("g", g, "m/s2") * _positive("height", height, "m"))


def drop_height(speed: float, g: float = _G) -> float:
    """Drop height h = v^2 / (2 g) [m] that gives impact ``speed`` [m/s]."""
    return _positive("speed", speed, "m/s") ** 2 / (2.0 * _positive("g", g, "m/s2"))


def equal_energy_height(mass_1: float, height_1: float, mass_2: float) -> float:
    """Height h2 = m1 h1 / m2 [m] at which ``mass_2`` carries the energy of m1 at h1."""
    return (_positive("mass_1", mass_1, "kg") * _positive("height_1", height_1, "m")
            / _positive("mass_2", mass_2, "kg"))


@dataclass(frozen=True)
class Reconstruction:
    """Impact speed [m/s] and maximum crush [m] that leave a given residual crush."""

    speed: float
    x_max: float
    omega: float


def reconstruct_impact(residual_crush: float, e: float, *, omega: float | None = None,
                       k: float | None = None, mass: float | None = None) -> Reconstruction:
    """The reverse question of accident reconstruction.

    From the residual crush C [m] measured on the wreck, the restitution e and the loading
    stiffness, given either as ``omega`` [rad/s] or as ``k`` [N/m] with ``mass`` [kg]:
    x_max = C / (1 - e^2) and v = omega x_max.
    """
    c = _positive("residual_crush", residual_crush, "m")
    e = float(e)
    if not (math.isfinite(e) and 0.0 < e < 1.0):
        raise InputError(f"e = {e!r} is not allowed here: a residual crush needs a "
                         f"restitution in (0, 1); e = 1 leaves no permanent crush")
    if (omega is None) == (k is None):
        raise InputError("give the loading stiffness either as omega [rad/s] or as k "
                         "[N/m] with mass [kg], not both")
    if omega is None:
        if mass is None:
            raise InputError("k [N/m] needs the mass [kg] to give omega = sqrt(k / m)")
        assert k is not None  # one of omega and k is given, checked above
        omega = math.sqrt(_positive("k", k, "N/m") / _positive("mass", mass, "kg"))
    omega = _positive("omega", omega, "rad/s")
    x_max = c / (1.0 - e * e)
    return Reconstruction(speed=omega * x_max, x_max=x_max, omega=omega)
