"""What a restraint engineer reads off a coupled run: the occupant's load and excursion,
each restraint's force, first action and share of the work, the vehicle's crush, and (for
a one-body occupant) how its energy was shared out.

Every metric is found by role, on the layout of ``crashfmu.systems.roles``: per body of
the occupant (``occupant_excursion`` for the lumped ``Occupant``, whose one body is
``occupant``; ``chest_excursion`` and ``pelvis_excursion`` for ``TorsoPelvisOccupant``),
per restraint (``belt_peak_force``, ``airbag_peak_force``: the component's name), and the
vehicle's crush. No table of record columns or model names: a restraint model added to a
system gets its metrics from its spec and the system's connections.

Every function takes the record of a system run: ``time`` [s] and the columns the system
records, in SI units; a metric whose columns a run does not record is None. ``metrics_of``
gives a system's metrics from its record (its layout found by role, its occupant's bound
mass and speed), ``metric_table`` their names, units and meanings.

Ride-down efficiency follows the energy split of Huang, *Vehicle Crash Mechanics* (CRC
Press 2002): the restraints' force F does the work ``int F v_occupant dt`` on the occupant,
which is the occupant's kinetic energy ``m v0^2 / 2`` by the time it comes to rest. Writing
``v_occupant = (v_occupant - v_vehicle) + v_vehicle`` splits that work into what the
restraints absorb by stretching, ``int F (v_o - v_v) dt``, and what is carried off through
the vehicle's own motion, ``int F v_v dt`` (the ride-down). The efficiency is the ride-down
share, up to the occupant's velocity reaching zero. It, and ``restraint_work_error`` (the
restraints' whole work over ``m v0^2 / 2``, less 1: the coupling error of a co-simulation,
1.7e-3 for the belt-and-airbag system at 0.1 ms, Jacobi), are defined for a one-body
occupant only: between the bodies of a multi-body occupant its joints pass work on.

The lumped occupant is one mass for the whole body: its deceleration and 3 ms clip are
whole-body values, not those of a dummy's chest accelerometer, and their descriptions say
so for every one-body occupant.

The metric names of the lumped occupant's systems before 0.2 (``max_excursion``,
``peak_belt_force``, ``peak_airbag_force``) are accepted until 0.3 where a user names a
metric (``OLD_METRIC_NAMES``, ``metric_named``, ``Metrics``), with a DeprecationWarning
naming the new name.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Collection, Iterable
from dataclasses import dataclass

import numpy as np

from ..model.spec import G_STANDARD
from ..pulse.metrics import clip_3ms
from ..registry import MODELS
from .roles import Layout, layout_of
from .ssp import SystemDefinition

__all__ = ["BEHIND_SEAT_NOTED", "NO_LAYOUT", "OLD_METRIC_NAMES", "STOP", "BehindTheSeat",
           "Metrics", "behind_the_seat", "metric_named", "metric_table", "metrics_of",
           "occupant_of", "reason_notes", "role_metric_table", "role_metrics"]

#: The lumped occupant's metric names before 0.2 that are still accepted, with a
#: DeprecationWarning, until 0.3: old name -> name. The others kept their names
#: (``occupant_peak_deceleration``, ``belt_engage_time``, ``belt_energy_share``, ...).
OLD_METRIC_NAMES = {"max_excursion": "occupant_excursion",
                    "peak_belt_force": "belt_peak_force",
                    "peak_airbag_force": "airbag_peak_force"}

#: What sets a run's end to ``crashfmu system``, named in the remedy of a reason a longer
#: run would remove ("(run longer: --stop)"); a study's case names its own (``stop=``).
STOP = "--stop"


def _renamed(old: str, stacklevel: int) -> str:
    new = OLD_METRIC_NAMES[old]
    warnings.warn(_renamed_text(old), DeprecationWarning, stacklevel=stacklevel)
    return new


def _renamed_text(old: str) -> str:
    new = OLD_METRIC_NAMES[old]
    return f"metric {old!r} is now {new!r}; {old!r} is accepted until crashfmu 0.3"


def metric_named(name: str, known: Iterable[str]) -> str:
    """``name`` as one of the metrics ``known``: an old name (``"max_excursion"``) whose
    new one (``"occupant_excursion"``) is known gives the new one, with a
    DeprecationWarning and a note on the ``crashfmu`` logger (the command line prints it),
    accepted until 0.3; any other name is given back as it is (the caller says whether it
    is known)."""
    known = set(known)
    if name in OLD_METRIC_NAMES and name not in known and OLD_METRIC_NAMES[name] in known:
        logging.getLogger(__name__).warning(_renamed_text(name))
        return _renamed(name, stacklevel=3)
    return name


class Metrics(dict[str, float | None]):
    """A run's metrics by name, in their units (None: cannot be computed). An old name
    of ``OLD_METRIC_NAMES`` looked up (``metrics["max_excursion"]``, ``.get``) gives the
    new one's value with a DeprecationWarning, until 0.3; iteration, ``in`` and the JSON
    give the new names only."""

    def __missing__(self, key: str) -> float | None:
        if key in OLD_METRIC_NAMES and OLD_METRIC_NAMES[key] in self:
            return self[_renamed(key, stacklevel=3)]
        raise KeyError(key)

    def get(self, key: str, default: float | None = None) -> float | None:  # type: ignore[override]
        if key not in self and key in OLD_METRIC_NAMES and OLD_METRIC_NAMES[key] in self:
            return self[_renamed(key, stacklevel=3)]
        return super().get(key, default)


def _integral(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


# --------------------------------------------------------- by role (systems.roles)
def role_metric_table(layout: Layout) -> dict[str, tuple[str, str]]:
    """Name -> (unit, meaning) of every metric of a system laid out by role
    (``crashfmu.systems.roles.layout_of``), in the order they are reported: per body of
    the occupant (``chest_peak_deceleration``, ``chest_clip_3ms``, ``chest_excursion``),
    per restraint (``shoulder_belt_peak_force``, its located first times such as
    ``shoulder_belt_engage_time``, its ``..._energy_share``), for a one-body occupant
    ``restraint_work_error``, the vehicle's crush, and for a one-body occupant
    ``ride_down_efficiency``."""
    table: dict[str, tuple[str, str]] = {}
    one_body = len(layout.bodies) == 1
    for body in layout.bodies:
        # One body is the whole occupant: say that its load is no dummy chest's.
        whole = (", a whole-body value (the occupant is one mass), not a dummy's chest"
                 if one_body else "")
        who = body.name if one_body else f"occupant's {body.name}"
        table[f"{body.name}_peak_deceleration"] = (
            "g", f"largest deceleration of the {who}{whole} (g = {G_STANDARD} m/s2)")
        table[f"{body.name}_clip_3ms"] = (
            "g", f"3 ms clip (cumulative) of the {body.name}'s deceleration{whole} "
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
    if one_body and layout.restraints:
        table["restraint_work_error"] = (
            "1", "the restraints' work to the occupant's rest over its initial kinetic "
                 "energy, less 1: 0 in the continuous model, the coupling's and the "
                 "record's error in a run")
    if layout.crush is not None:
        table["vehicle_max_crush"] = ("m", "largest vehicle crush")
    if one_body and layout.restraints:
        table["ride_down_efficiency"] = (
            "1", "share of the occupant's initial kinetic energy carried off through the "
                 "vehicle's motion, to the occupant's rest (Huang 2002)")
    return table


def role_metrics(layout: Layout, run: np.ndarray, why: dict[str, str] | None = None,
                 occupant: tuple[float, float] | None = None,
                 wanted: Collection[str] | None = None, *, stop: str = STOP) -> Metrics:
    """Every metric of ``role_metric_table(layout)`` for one run (None: it cannot be
    computed, and ``why``, when given, gains the reason by metric name; a reason that a
    longer run would remove says so, naming ``stop``, what sets the run's end to its
    caller: ``--stop`` for ``crashfmu system``). ``occupant`` is
    a one-body occupant's mass [kg] and initial speed [m/s], for its initial kinetic
    energy (None: the ride-down and the work error are None).

    ``wanted``, when given, names the metrics to compute (a study's few, out of all of
    them): the others are neither computed nor in the result, and each one computed is
    the same to the bit as when all are (the same operations on the same columns; an
    energy share still sums every restraint's work).

    A restraint's energy share is its work ``int F v_body dt`` on the body it holds, up to
    that body's rest (its velocity first reaching 0, the last interval interpolated), over
    the sum of all the restraints' such work. The spine between the bodies passes work
    from one to the other, so the sum is not the occupant's initial kinetic energy: the
    shares say which restraint took the load, not an energy balance.
    """
    has = set(run.dtype.names or ())
    t = np.asarray(run["time"])
    table = role_metric_table(layout)
    keep = list(table) if wanted is None else [n for n in table if n in set(wanted)]
    found = Metrics(dict.fromkeys(table))
    need = set(keep).__contains__
    reasons: dict[str, str] = {}
    x_vehicle = np.asarray(run[layout.x_vehicle]) if layout.x_vehicle in has else None
    by_name = {b.name: b for b in layout.bodies}
    for body in layout.bodies:
        peak, clip = f"{body.name}_peak_deceleration", f"{body.name}_clip_3ms"
        if body.a in has and (need(peak) or need(clip)):
            decel = -np.asarray(run[body.a])
            if need(peak):
                found[peak] = float(np.max(decel)) / G_STANDARD
            if need(clip) and t[-1] > 0.003:  # a bisection: the dearest metric of a run
                found[clip] = clip_3ms(t, decel) / G_STANDARD
            elif need(clip):
                reasons[clip] = "the run is shorter than 3 ms"
        excursion = f"{body.name}_excursion"
        if need(excursion) and body.x in has and x_vehicle is not None:
            found[excursion] = _largest(np.asarray(run[body.x]) - x_vehicle, t, reasons,
                                        excursion, f"the {body.name} still moves forward "
                                        f"relative to the vehicle", stop)
    shares = any(need(f"{r.component}_energy_share") for r in layout.restraints)
    works: dict[str, float | None] = {}
    for r in layout.restraints:
        if r.force not in has:
            continue
        force = np.asarray(run[r.force])
        if need(f"{r.component}_peak_force"):
            found[f"{r.component}_peak_force"] = float(np.max(force))
        for name, column in r.firsts:
            if need(name) and column in has and run.size:
                value = float(run[column][-1])
                found[name] = value if value >= 0.0 else None
                if found[name] is None:
                    reasons[name] = f"{r.component} never acts within the run"
        body = by_name[r.body]
        if shares and body.v in has:  # every restraint's work: a share is over their sum
            works[r.component] = _work_to_stop(t, force * np.asarray(run[body.v]),
                                               np.asarray(run[body.v]))
    done = [w for w in works.values() if w is not None]
    if shares and works and len(done) == len(works) and sum(done) > 0.0:
        for component, work in works.items():
            found[f"{component}_energy_share"] = (None if work is None
                                                  else work / sum(done))
    elif shares:
        for r in layout.restraints:
            reasons.setdefault(f"{r.component}_energy_share",
                               "a body does not come to rest within the run")
    if need("ride_down_efficiency") or need("restraint_work_error"):
        _energy_split(layout, run, occupant, found, reasons)
    if need("vehicle_max_crush") and layout.crush is not None and layout.crush in has:
        # (The largest over the run, as it is: a measured pulse's vehicle moves on at its
        # record's last speed past its end, so its crush may grow to any stop, and the
        # rule of the excursion would give none at every one.)
        found["vehicle_max_crush"] = float(np.max(run[layout.crush]))
    kept = Metrics({name: found[name] for name in keep})
    for name, got in kept.items():
        if got is None and name not in reasons:
            reasons[name] = "the run does not record what it needs"
    if why is not None:
        why.update({name: reason for name, reason in reasons.items() if name in kept})
    return kept


def _largest(values: np.ndarray, t: np.ndarray, reasons: dict[str, str], name: str,
             still: str, stop: str) -> float | None:
    """The largest of an excursion's ``values``, or None (and ``reasons[name]``) when
    the run ends before it: the largest is the last sample and the values still grow
    there, so the run's end, not the motion, set it (a 5 kN belt at 56 km/h holds the
    occupant beyond 150 ms, and its excursion at 150 ms is no largest). A largest held
    flat to the end (a body at rest against its restraint) is one."""
    largest = float(np.max(values))
    if values.size >= 2 and values[-1] == largest and values[-1] > values[-2]:
        rate = (values[-1] - values[-2]) / (t[-1] - t[-2])
        reasons[name] = (f"{still} at the run's end ({rate:.3g} m/s at {t[-1] * 1e3:g} ms): "
                         f"the largest lies beyond the run (run longer: {stop})")
        return None
    return largest


def _energy_split(layout: Layout, run: np.ndarray, occupant: tuple[float, float] | None,
                  found: Metrics, reasons: dict[str, str]) -> None:
    """A one-body occupant's ``restraint_work_error`` and ``ride_down_efficiency`` into
    ``found`` (their reasons into ``reasons`` where they cannot be computed)."""
    has = set(run.dtype.names or ())
    body = layout.bodies[0]
    names = ("restraint_work_error", "ride_down_efficiency")
    forces = [r.force for r in layout.restraints]
    if occupant is None or not 0.5 * occupant[0] * occupant[1] ** 2 > 0.0:
        # (Said as it is: an occupant at rest has its mass, and a zero speed gives it no
        # kinetic energy to share out; "no mass and initial speed" was said of both.)
        why = (f"the occupant ({layout.occupant}) gives no mass and initial speed"
               if occupant is None else
               f"the occupant ({layout.occupant}) starts with no kinetic energy (mass "
               f"{occupant[0]:g} kg, initial speed {occupant[1]:g} m/s)")
        for name in names:
            reasons[name] = f"{why}: there is no energy to share out"
        return
    if body.v not in has or any(f not in has for f in forces):
        for name in names:
            reasons[name] = "the run does not record the occupant's velocity and the forces"
        return
    t, v_body = np.asarray(run["time"]), np.asarray(run[body.v])
    total = np.sum([np.asarray(run[f]) for f in forces], axis=0)
    energy = 0.5 * occupant[0] * occupant[1] ** 2
    work = _work_to_stop(t, total * v_body, v_body)
    if work is None:
        for name in names:
            reasons[name] = "the occupant does not come to rest within the run"
        return
    found["restraint_work_error"] = work / energy - 1.0
    if layout.v_vehicle not in has:
        reasons["ride_down_efficiency"] = "the run does not record the vehicle's velocity"
        return
    ride_down = _work_to_stop(t, total * np.asarray(run[layout.v_vehicle]), v_body)
    found["ride_down_efficiency"] = None if ride_down is None else ride_down / energy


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


def occupant_of(system: SystemDefinition) -> str:
    """The component of a system whose registered model's role is ``occupant``; "" if
    there is none, or more than one (then the system must name it in ``[metrics]``)."""
    found = [c for c, m in system.components.items()
             if m in MODELS and MODELS[m].spec.role == "occupant"]
    return found[0] if len(found) == 1 else ""


def metrics_of(system: SystemDefinition, record: np.ndarray,
               notes: list[str] | None = None, *, wanted: Collection[str] | None = None,
               layout: Layout | None = None, reasons: dict[str, str] | None = None,
               stop: str = STOP) -> Metrics:
    """The system metrics of a run, found by role (``crashfmu.systems.roles.layout_of``,
    ``crashfmu.systems.metrics.role_metrics``); for a one-body occupant also its energy
    split, with its bound mass and initial speed (its model's defaults where nothing is
    bound). The occupant is the component ``[metrics] occupant`` names, else the one
    component whose model's role is ``occupant``. ``notes``, when given, gains why each
    metric that is None is, one note per reason, and why a system has none at all.

    ``wanted``: only these metrics (``role_metrics``; the same values to the bit).
    ``layout``: the system's ``layout_of``, where the caller has it already (the cases of
    a study share one: the layout follows the components and connections, which a case's
    values do not change).
    ``reasons``, when given, gains metric -> why it is None (``role_metrics``), the same
    reasons as the notes, unworded into notes: a caller that words its own message (a
    study's case) takes them from here, never parses the notes apart.
    ``stop``: what sets the run's end, named in a reason a longer run would remove (``--stop``
    for ``crashfmu system``; a study's case names the study's stop)."""
    if layout is None:
        layout = layout_of(system)
    why: dict[str, str] = {}
    if layout is None:
        if notes is not None:
            notes.append(NO_LAYOUT)
        return Metrics()
    energy = None
    model = MODELS.get(system.components.get(layout.occupant, ""))
    table = model.spec.parameters if model is not None else {}
    if len(layout.bodies) == 1 and "mass" in table and "speed" in table:
        bound = system.bound(layout.occupant)
        energy = (bound.get("mass", table["mass"].default),
                  bound.get("speed", table["speed"].default))
    found = role_metrics(layout, record, why, energy, wanted, stop=stop)
    if reasons is not None:
        reasons.update(why)
    if notes is not None:
        notes += reason_notes(why)
    if notes is not None:
        notes += [f"{c}: a restraint, but {reason}, so it has no metrics and no line in the "
                  f"figure" for c, reason in layout.left_out]
    return found


#: How far behind its seated position [m] a body may go before a run says so: 1 mm,
#: above the round-off of a relative displacement of metres, and well under the tens of
#: mm of a seat back's padding (so a run that says nothing has no body in the seat back).
BEHIND_SEAT_NOTED = 1e-3


@dataclass(frozen=True)
class BehindTheSeat:
    """A body that goes more than ``BEHIND_SEAT_NOTED`` behind its seated position (its
    displacement relative to the vehicle below where it started): how deep [m], from
    when and when deepest [s], and the seated position itself (relative to the vehicle
    [m], where the figure's band starts)."""

    body: str
    depth: float
    start: float
    deepest: float
    seated: float

    def note(self) -> str:
        return (f"the {self.body} goes {self.depth * 1e3:.0f} mm behind its seated position "
                f"(from {self.start * 1e3:.0f} ms, deepest at {self.deepest * 1e3:.0f} ms): "
                f"the occupant model has no seat back, which would stop it there, so from "
                f"{self.start * 1e3:.0f} ms on it moves as an occupant with no seat")


def behind_the_seat(layout: Layout, record: np.ndarray) -> list[BehindTheSeat]:
    """Each body of the run that goes behind its seated position (``BehindTheSeat``). The
    occupant models have no seat back, so a body that rebounds off its restraints moves
    on through where the seat back would stop it; from then on its motion is of an
    occupant with no seat, and a figure or a metric of it past that time is no real
    occupant's (a run says so in a note, and its figure greys the band)."""
    has = set(record.dtype.names or ())
    if layout.x_vehicle not in has or not record.size:
        return []
    t, x_vehicle = np.asarray(record["time"]), np.asarray(record[layout.x_vehicle])
    found = []
    for body in layout.bodies:
        if body.x not in has:
            continue
        relative = np.asarray(record[body.x]) - x_vehicle
        moved = relative - relative[0]
        behind = np.flatnonzero(moved < -BEHIND_SEAT_NOTED)
        if behind.size:
            deepest = int(np.argmin(moved))
            found.append(BehindTheSeat(body.name, float(-moved[deepest]),
                                       float(t[behind[0]]), float(t[deepest]),
                                       float(relative[0])))
    return found


#: Why a system has no metrics and no figure.
NO_LAYOUT = ("no metrics and no figure: the system has no one vehicle (role vehicle) and "
             "one occupant (role occupant, outputs tagged with their body) with a "
             "restraint (role restraint) between them, so no occupant or restraint "
             "metrics apply; --metric 'max(COMPONENT.OUTPUT)' (min, final, at(TIME, ...)) "
             "reports any recorded output")


def reason_notes(why: dict[str, str]) -> list[str]:
    """One note per reason why metrics are None (``why``: metric -> reason), naming them
    ("a_energy_share, b_energy_share: none, a body does not come to rest ...")."""
    by_reason: dict[str, list[str]] = {}
    for name, reason in why.items():
        by_reason.setdefault(reason, []).append(name)
    return [f"{', '.join(names)}: none, {reason}" for reason, names in by_reason.items()]


def metric_table(system: SystemDefinition) -> dict[str, tuple[str, str]]:
    """Name -> (unit, meaning) of every metric a run of ``system`` reports, in order:
    those of its layout by role (``crashfmu.systems.roles``); none where it has no
    layout."""
    layout = layout_of(system)
    return {} if layout is None else role_metric_table(layout)
