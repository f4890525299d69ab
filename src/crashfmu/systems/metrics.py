"""What a restraint engineer reads off a coupled run: occupant load, excursion, belt force.

Every function takes the record of a system run: ``time`` [s] and the columns the system
records, in SI units. The metrics read the columns of the belted-occupant systems
(``system_models/systems/``: ``a_occupant``, ``excursion``, ``belt_force``, ``crush``,
``v_vehicle``, ``v_occupant``); a metric whose columns a system does not record is None.

Ride-down efficiency follows the energy split of Huang, *Vehicle Crash Mechanics* (CRC
Press 2002): the restraint's force F does the work ``int F v_occupant dt`` on the occupant,
which is the occupant's kinetic energy ``m v0^2 / 2`` by the time it comes to rest. Writing
``v_occupant = (v_occupant - v_vehicle) + v_vehicle`` splits that work into what the
restraint absorbs by stretching, ``int F (v_o - v_v) dt``, and what is carried off through
the vehicle's own motion, ``int F v_v dt`` (the ride-down). The efficiency is the ride-down
share, up to the occupant's velocity reaching zero.
"""

from __future__ import annotations

import numpy as np

from ..model.spec import G_STANDARD
from ..pulse.metrics import clip_3ms

__all__ = ["SYSTEM_METRICS", "ride_down_efficiency", "system_metrics"]

#: Name -> (unit, meaning) of every system metric, in the order they are reported.
SYSTEM_METRICS = {
    "occupant_peak_deceleration": ("g", f"largest occupant deceleration (g = {G_STANDARD} "
                                        f"m/s2)"),
    "occupant_clip_3ms": ("g", f"occupant 3 ms clip, cumulative (g = {G_STANDARD} m/s2)"),
    "max_excursion": ("m", "largest occupant excursion relative to the vehicle"),
    "peak_belt_force": ("N", "largest belt tension"),
    "belt_engage_time": ("s", "first time the belt pulls"),
    "vehicle_max_crush": ("m", "largest vehicle crush"),
    "ride_down_efficiency": ("1", "share of the occupant's initial kinetic energy carried "
                                  "off through the vehicle's motion, to the occupant's rest "
                                  "(Huang 2002)"),
}


def _integral(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def ride_down_efficiency(run: np.ndarray, occupant_mass: float,
                         occupant_speed: float) -> float | None:
    """Ride-down share [1] of the occupant's initial kinetic energy (mass [kg], initial
    speed [m/s]); None if the occupant does not come to rest within the run.

    The belt does no work before the run's first sample (it is slack at first contact),
    so a record that starts a step late loses nothing here.
    """
    t, v_o = np.asarray(run["time"]), np.asarray(run["v_occupant"])
    stops = np.flatnonzero(v_o <= 0.0)
    energy = 0.5 * occupant_mass * occupant_speed ** 2
    if stops.size == 0 or not energy > 0.0:
        return None
    # Up to the sample where it stops, interpolating the last interval to v_o = 0.
    end = int(stops[0])
    f, v_v = np.asarray(run["belt_force"]), np.asarray(run["v_vehicle"])
    ride_down = _integral(f[:end + 1] * v_v[:end + 1], t[:end + 1])
    if end > 0:
        share = v_o[end - 1] / (v_o[end - 1] - v_o[end])  # of the last interval, to rest
        last = 0.5 * (f[end - 1] * v_v[end - 1] + f[end] * v_v[end]) * (t[end] - t[end - 1])
        ride_down -= (1.0 - share) * last
    return ride_down / energy


def system_metrics(run: np.ndarray, occupant_mass: float | None,
                   occupant_speed: float | None) -> dict[str, float | None]:
    """Every metric of ``SYSTEM_METRICS`` for one run, in its unit (None: not in the run);
    the occupant's mass [kg] and initial speed [m/s] give its initial kinetic energy
    (None: the system has no occupant to share it out)."""
    has = set(run.dtype.names or ())
    t = np.asarray(run["time"])
    found: dict[str, float | None] = dict.fromkeys(SYSTEM_METRICS)
    if "a_occupant" in has:
        decel = -np.asarray(run["a_occupant"])
        found["occupant_peak_deceleration"] = float(np.max(decel)) / G_STANDARD
        found["occupant_clip_3ms"] = (clip_3ms(t, decel) / G_STANDARD if t[-1] > 0.003
                                      else None)
    if "excursion" in has:
        found["max_excursion"] = float(np.max(run["excursion"]))
    if "belt_force" in has:
        pulling = np.flatnonzero(np.asarray(run["belt_force"]) > 0.0)
        found["peak_belt_force"] = float(np.max(run["belt_force"]))
        found["belt_engage_time"] = float(t[pulling[0]]) if pulling.size else None
    if "crush" in has:
        found["vehicle_max_crush"] = float(np.max(run["crush"]))
    if {"belt_force", "v_vehicle", "v_occupant"} <= has and occupant_mass is not None \
            and occupant_speed is not None:
        found["ride_down_efficiency"] = ride_down_efficiency(run, occupant_mass,
                                                             occupant_speed)
    return found
