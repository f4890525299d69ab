"""What a restraint engineer reads off a coupled run: occupant load, excursion, belt and
airbag forces, and how the occupant's energy was shared out.

Every function takes the record of a system run: ``time`` [s] and the columns the system
records, in SI units. The metrics read the columns of the occupant systems
(``system_models/systems/``: ``a_occupant``, ``excursion``, ``belt_force``,
``airbag_force``, ``crush``, ``v_vehicle``, ``v_occupant``); a metric whose columns a system
does not record is None. The restraint force on the occupant is the sum of the restraint
columns it records (``RESTRAINTS``): the belt's alone in a belted system.

Ride-down efficiency follows the energy split of Huang, *Vehicle Crash Mechanics* (CRC
Press 2002): the restraint's force F does the work ``int F v_occupant dt`` on the occupant,
which is the occupant's kinetic energy ``m v0^2 / 2`` by the time it comes to rest. Writing
``v_occupant = (v_occupant - v_vehicle) + v_vehicle`` splits that work into what the
restraint absorbs by stretching, ``int F (v_o - v_v) dt``, and what is carried off through
the vehicle's own motion, ``int F v_v dt`` (the ride-down). The efficiency is the ride-down
share, up to the occupant's velocity reaching zero.

The same work, restraint by restraint (``int F_r v_occupant dt`` up to rest), over the
restraints' whole work is each restraint's energy share: the shares add up to 1 by
construction. The occupant's equation of motion ``m v' = -(F_belt + F_airbag)`` says that
the whole work is the occupant's initial kinetic energy; a co-simulation (and the sampled
record) misses it by its coupling error, which ``energy_shares`` reports beside the shares
(``restraint_work_error``; 1.7e-3 for the belt-and-airbag system at 0.1 ms, Jacobi).

The lumped occupant is one mass for the whole body: its deceleration and 3 ms clip are
whole-body values, not those of a dummy's chest accelerometer.

A metric that cannot be computed is None, and ``system_metrics`` says why in its ``why``.

A system whose occupant's outputs name its bodies (the torso-pelvis systems) has metrics
of another set, found by role rather than by column (``role_metrics``, on the layout of
``crashfmu.systems.roles``): each body's deceleration, 3 ms clip and excursion, each
restraint's peak force, located first time and energy share.
"""

from __future__ import annotations

import numpy as np

from ..model.spec import G_STANDARD
from ..pulse.metrics import clip_3ms
from .roles import Layout

__all__ = ["RESTRAINTS", "SYSTEM_METRICS", "energy_shares", "ride_down_efficiency",
           "role_metric_table", "role_metrics", "system_metrics"]

#: The record columns of the restraints' forces on the occupant, and the metric of each
#: one's energy share.
RESTRAINTS = {"belt_force": "belt_energy_share", "airbag_force": "airbag_energy_share"}

#: Name -> (unit, meaning) of every system metric, in the order they are reported.
SYSTEM_METRICS = {
    "occupant_peak_deceleration": ("g", f"largest deceleration of the lumped occupant, "
                                        f"a whole-body value, not a dummy's chest "
                                        f"(g = {G_STANDARD} m/s2)"),
    "occupant_clip_3ms": ("g", f"3 ms clip (cumulative) of the lumped occupant's "
                               f"deceleration, a whole-body value, not a dummy's chest clip "
                               f"(g = {G_STANDARD} m/s2)"),
    "max_excursion": ("m", "largest occupant excursion relative to the vehicle"),
    "peak_belt_force": ("N", "largest belt tension"),
    "belt_engage_time": ("s", "first time the belt pulls, located within the step"),
    "peak_airbag_force": ("N", "largest airbag force"),
    "airbag_contact_time": ("s", "first time the airbag pushes (the occupant in the "
                                 "fired bag), located within the step"),
    "belt_energy_share": ("1", "the belt's share of the restraints' work on the occupant, "
                               "to the occupant's rest (the shares add up to 1)"),
    "airbag_energy_share": ("1", "the airbag's share of the restraints' work on the "
                                 "occupant, to the occupant's rest (the shares add up to 1)"),
    "restraint_work_error": ("1", "the restraints' work to the occupant's rest over its "
                                  "initial kinetic energy, less 1: 0 in the continuous "
                                  "model, the coupling's and the record's error in a run"),
    "vehicle_max_crush": ("m", "largest vehicle crush"),
    "ride_down_efficiency": ("1", "share of the occupant's initial kinetic energy carried "
                                  "off through the vehicle's motion, to the occupant's rest "
                                  "(Huang 2002)"),
}


def _integral(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _restraint_force(run: np.ndarray) -> np.ndarray:
    """The restraints' total force on the occupant [N]: the sum of the columns of
    ``RESTRAINTS`` the run records (the belt's own array when it is the only one)."""
    columns = [c for c in RESTRAINTS if c in (run.dtype.names or ())]
    total = np.asarray(run[columns[0]])
    for column in columns[1:]:
        total = total + np.asarray(run[column])
    return total


def _work_to_rest(run: np.ndarray, power: np.ndarray, energy: float) -> float | None:
    """``int power dt`` [J] from the first sample to the occupant's rest, as a share of
    ``energy`` [J]; None if the occupant does not come to rest within the run."""
    t, v_o = np.asarray(run["time"]), np.asarray(run["v_occupant"])
    stops = np.flatnonzero(v_o <= 0.0)
    if stops.size == 0 or not energy > 0.0:
        return None
    # Up to the sample where it stops, interpolating the last interval to v_o = 0.
    end = int(stops[0])
    work = _integral(power[:end + 1], t[:end + 1])
    if end > 0:
        share = v_o[end - 1] / (v_o[end - 1] - v_o[end])  # of the last interval, to rest
        last = 0.5 * (power[end - 1] + power[end]) * (t[end] - t[end - 1])
        work -= (1.0 - share) * last
    return float(work / energy)


def ride_down_efficiency(run: np.ndarray, occupant_mass: float,
                         occupant_speed: float) -> float | None:
    """Ride-down share [1] of the occupant's initial kinetic energy (mass [kg], initial
    speed [m/s]); None if the occupant does not come to rest within the run.

    The restraints do no work before the run's first sample (the belt is slack and the
    airbag not fired at first contact), so a record that starts a step late loses nothing
    here.
    """
    energy = 0.5 * occupant_mass * occupant_speed ** 2
    power = _restraint_force(run) * np.asarray(run["v_vehicle"])
    return _work_to_rest(run, power, energy)


def energy_shares(run: np.ndarray, occupant_mass: float, occupant_speed: float
                  ) -> dict[str, float | None]:
    """Each recorded restraint's share [1] of the restraints' work ``int F v_occupant dt``
    on the occupant up to its rest, keyed by the metric names of ``RESTRAINTS`` (they add
    up to 1), and ``restraint_work_error``: that work over the occupant's initial kinetic
    energy (mass [kg], initial speed [m/s]), less 1. All None where the occupant does not
    come to rest within the run."""
    energy = 0.5 * occupant_mass * occupant_speed ** 2
    v_o = np.asarray(run["v_occupant"])
    works = {metric: _work_to_rest(run, np.asarray(run[column]) * v_o, energy)
             for column, metric in RESTRAINTS.items() if column in (run.dtype.names or ())}
    done = [w for w in works.values() if w is not None]
    if len(done) < len(works) or not done or not sum(done) > 0.0:
        return {**dict.fromkeys(works), "restraint_work_error": None}
    total = sum(done)
    return {**{m: w / total for m, w in works.items() if w is not None},
            "restraint_work_error": total - 1.0}


def system_metrics(run: np.ndarray, occupant_mass: float | None,
                   occupant_speed: float | None, why: dict[str, str] | None = None
                   ) -> dict[str, float | None]:
    """Every metric of ``SYSTEM_METRICS`` for one run, in its unit (None: it cannot be
    computed, and ``why``, when given, gains the reason by metric name); the occupant's
    mass [kg] and initial speed [m/s] give its initial kinetic energy (None: the system has
    no occupant to share it out).

    The belt's and the airbag's first times come from their FMUs' own located times
    (``belt_engage_time``, ``airbag_contact_time`` columns) where the run records them,
    else from the first sample with force (up to a step late)."""
    has = set(run.dtype.names or ())
    t = np.asarray(run["time"])
    found: dict[str, float | None] = dict.fromkeys(SYSTEM_METRICS)
    reasons: dict[str, str] = {}
    if "a_occupant" in has:
        decel = -np.asarray(run["a_occupant"])
        found["occupant_peak_deceleration"] = float(np.max(decel)) / G_STANDARD
        if t[-1] > 0.003:
            found["occupant_clip_3ms"] = clip_3ms(t, decel) / G_STANDARD
        else:
            reasons["occupant_clip_3ms"] = "the run is shorter than 3 ms"
    if "excursion" in has:
        found["max_excursion"] = float(np.max(run["excursion"]))
    for force, peak, first, located, what in (
            ("belt_force", "peak_belt_force", "belt_engage_time", "belt_engage_time",
             "the belt never pulls"),
            ("airbag_force", "peak_airbag_force", "airbag_contact_time",
             "airbag_contact_time", "the airbag never pushes")):
        if force not in has:
            continue
        found[peak] = float(np.max(run[force]))
        if located in has and run.size:
            value = float(run[located][-1])
            found[first] = value if value >= 0.0 else None
        else:
            acting = np.flatnonzero(np.asarray(run[force]) > 0.0)
            found[first] = float(t[acting[0]]) if acting.size else None
        if found[first] is None:
            reasons[first] = f"{what} within the run"
    if "crush" in has:
        found["vehicle_max_crush"] = float(np.max(run["crush"]))
    energy_known = occupant_mass is not None and occupant_speed is not None
    restraints = [c for c in RESTRAINTS if c in has]
    if not energy_known:
        for name in ("ride_down_efficiency", "restraint_work_error",
                     *(RESTRAINTS[c] for c in restraints)):
            reasons[name] = ("the system has no occupant (no component of the occupant role, "
                             "nor [metrics] occupant)")
    elif "v_occupant" not in has:
        for name in ("ride_down_efficiency", "restraint_work_error",
                     *(RESTRAINTS[c] for c in restraints)):
            reasons[name] = "the run does not record v_occupant"
    else:
        if "v_vehicle" in has and restraints:
            found["ride_down_efficiency"] = ride_down_efficiency(
                run, occupant_mass, occupant_speed)  # type: ignore[arg-type]
        if restraints:
            found.update(energy_shares(run, occupant_mass, occupant_speed))  # type: ignore[arg-type]
        for name in ("ride_down_efficiency", "restraint_work_error",
                     *(RESTRAINTS[c] for c in restraints)):
            if found[name] is None and name not in reasons:
                reasons[name] = ("the occupant does not come to rest within the run" if
                                 "v_vehicle" in has or name != "ride_down_efficiency"
                                 else "the run does not record v_vehicle")
    columns = {"occupant_peak_deceleration": "a_occupant", "occupant_clip_3ms": "a_occupant",
               "max_excursion": "excursion", "peak_belt_force": "belt_force",
               "belt_engage_time": "belt_force", "peak_airbag_force": "airbag_force",
               "airbag_contact_time": "airbag_force", "belt_energy_share": "belt_force",
               "airbag_energy_share": "airbag_force", "vehicle_max_crush": "crush",
               "ride_down_efficiency": "v_vehicle", "restraint_work_error": "v_occupant"}
    for name, column in columns.items():
        if found[name] is None and name not in reasons and column not in has:
            reasons[name] = f"the run does not record {column}"
    if why is not None:
        why.update(reasons)
    return found


# --------------------------------------------------------- by role (systems.roles)
def role_metric_table(layout: Layout) -> dict[str, tuple[str, str]]:
    """Name -> (unit, meaning) of every metric of a system laid out by role
    (``crashfmu.systems.roles.layout_of``), in the order they are reported: per body of
    the occupant (``chest_peak_deceleration``, ``chest_clip_3ms``, ``chest_excursion``),
    per restraint (``shoulder_belt_peak_force``, its located first times such as
    ``shoulder_belt_engage_time``, its ``..._energy_share``) and the vehicle's crush."""
    table: dict[str, tuple[str, str]] = {}
    for body in layout.bodies:
        table[f"{body.name}_peak_deceleration"] = (
            "g", f"largest deceleration of the occupant's {body.name} (g = {G_STANDARD} m/s2)")
        table[f"{body.name}_clip_3ms"] = (
            "g", f"3 ms clip (cumulative) of the {body.name}'s deceleration "
                 f"(g = {G_STANDARD} m/s2)")
        table[f"{body.name}_excursion"] = (
            "m", f"largest {body.name} excursion relative to the vehicle")
    for r in layout.restraints:
        table[f"{r.component}_peak_force"] = ("N", f"largest force of {r.component} (on the "
                                                   f"{r.body})")
        for name, _ in r.firsts:
            table[name] = ("s", f"first time {r.component} acts, located within the step")
    for r in layout.restraints:
        table[f"{r.component}_energy_share"] = (
            "1", f"{r.component}'s share of the restraints' work on the bodies they hold, "
                 f"each body's to its rest (the shares add up to 1)")
    if layout.crush is not None:
        table["vehicle_max_crush"] = ("m", "largest vehicle crush")
    return table


def role_metrics(layout: Layout, run: np.ndarray, why: dict[str, str] | None = None
                 ) -> dict[str, float | None]:
    """Every metric of ``role_metric_table(layout)`` for one run (None: it cannot be
    computed, and ``why``, when given, gains the reason by metric name).

    A restraint's energy share is its work ``int F v_body dt`` on the body it holds, up to
    that body's rest (its velocity first reaching 0, the last interval interpolated), over
    the sum of all the restraints' such work. The spine between the bodies passes work
    from one to the other, so the sum is not the occupant's initial kinetic energy: the
    shares say which restraint took the load, not an energy balance.
    """
    has = set(run.dtype.names or ())
    t = np.asarray(run["time"])
    found: dict[str, float | None] = dict.fromkeys(role_metric_table(layout))
    reasons: dict[str, str] = {}
    x_vehicle = np.asarray(run[layout.x_vehicle]) if layout.x_vehicle in has else None
    by_name = {b.name: b for b in layout.bodies}
    for body in layout.bodies:
        if body.a in has:
            decel = -np.asarray(run[body.a])
            found[f"{body.name}_peak_deceleration"] = float(np.max(decel)) / G_STANDARD
            if t[-1] > 0.003:
                found[f"{body.name}_clip_3ms"] = clip_3ms(t, decel) / G_STANDARD
            else:
                reasons[f"{body.name}_clip_3ms"] = "the run is shorter than 3 ms"
        if body.x in has and x_vehicle is not None:
            found[f"{body.name}_excursion"] = float(np.max(np.asarray(run[body.x])
                                                           - x_vehicle))
    works: dict[str, float | None] = {}
    for r in layout.restraints:
        if r.force not in has:
            continue
        force = np.asarray(run[r.force])
        found[f"{r.component}_peak_force"] = float(np.max(force))
        for name, column in r.firsts:
            if column in has and run.size:
                value = float(run[column][-1])
                found[name] = value if value >= 0.0 else None
                if found[name] is None:
                    reasons[name] = f"{r.component} never acts within the run"
        body = by_name[r.body]
        if body.v in has:
            works[r.component] = _work_to_stop(t, force * np.asarray(run[body.v]),
                                               np.asarray(run[body.v]))
    done = [w for w in works.values() if w is not None]
    if works and len(done) == len(works) and sum(done) > 0.0:
        for component, work in works.items():
            found[f"{component}_energy_share"] = (None if work is None
                                                  else work / sum(done))
    else:
        for r in layout.restraints:
            reasons.setdefault(f"{r.component}_energy_share",
                               "a body does not come to rest within the run")
    if layout.crush is not None and layout.crush in has:
        found["vehicle_max_crush"] = float(np.max(run[layout.crush]))
    for name, got in found.items():
        if got is None and name not in reasons:
            reasons[name] = "the run does not record what it needs"
    if why is not None:
        why.update(reasons)
    return found


def _work_to_stop(t: np.ndarray, power: np.ndarray, v: np.ndarray) -> float | None:
    """``int power dt`` [J] from the first sample to where ``v`` first reaches 0 (the last
    interval interpolated to it); None if it never does."""
    stops = np.flatnonzero(v <= 0.0)
    if stops.size == 0:
        return None
    end = int(stops[0])
    work = _integral(power[:end + 1], t[:end + 1])
    if end > 0:
        share = v[end - 1] / (v[end - 1] - v[end])
        work -= (1.0 - share) * 0.5 * (power[end - 1] + power[end]) * (t[end] - t[end - 1])
    return float(work)
