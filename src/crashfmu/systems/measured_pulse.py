"""A system whose vehicle is a measured pulse: a sled test.

The component of role ``vehicle`` (CrashPulse in the shipped systems) is replaced by
``MeasuredPulse``, whose record cannot feel the restraints' loads: only a one-way system
(nothing connected into its vehicle) can take it. ``check_one_way`` refuses a two-way
system in one line that names its one-way twin; ``with_measured_pulse`` gives the
system with the vehicle replaced, its bindings of the vehicle kept where MeasuredPulse has
the parameter, and a ``[follows]`` rule of the vehicle's closed form (the 5-30 rule's time
to fire) replaced by its value for the record.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from ..errors import InputError
from ..model.measured_pulse import SPEC as MEASURED_PULSE
from ..model.measured_pulse import PulseTable
from ..registry import MODELS, system_sources
from .follows import RULES
from .ssp import SystemDefinition, load_system_source

__all__ = ["check_one_way", "five_thirty_fire_time", "one_way_systems", "one_way_twin",
           "vehicle_component", "with_measured_pulse"]


def vehicle_component(system: SystemDefinition) -> str:
    """The system's one component of role ``vehicle``. InputError for none or several."""
    vehicles = [c for c, m in system.components.items()
                if m in MODELS and MODELS[m].spec.role == "vehicle"]
    if len(vehicles) != 1:
        raise InputError(f"{system.name}: a measured pulse replaces the system's vehicle, "
                         f"and it has {len(vehicles) or 'none'}"
                         f"{': ' + ', '.join(vehicles) if vehicles else ''} (one component "
                         f"of a model of role vehicle is needed)")
    return vehicles[0]


def _into(system: SystemDefinition, component: str) -> list[str]:
    """The connections into ``component``, as "from -> to"."""
    return [f"{a}.{x} -> {b}.{y}" for (a, x), (b, y) in system.connections if b == component]


def one_way_twin(system: SystemDefinition,
                 candidates: Iterable[SystemDefinition] | None = None) -> str | None:
    """The name of the shipped system (or of ``candidates``) that is ``system`` without its
    connections into the vehicle: the same components and every other connection. None
    when there is none."""
    vehicle = vehicle_component(system)
    wanted = {c for c in system.connections if c[1][0] != vehicle}
    pool = candidates if candidates is not None else (
        load_system_source(p) for p in system_sources())
    for other in pool:
        if (other.name != system.name and other.components == system.components
                and set(other.connections) == wanted):
            return other.name
    return None


def check_one_way(system: SystemDefinition) -> str:
    """The vehicle component of a one-way ``system``; InputError, in one line naming its
    one-way twin, for a system that connects anything into its vehicle."""
    vehicle = vehicle_component(system)
    into = _into(system, vehicle)
    if not into:
        return vehicle
    twin = one_way_twin(system)
    instead = (f"use its one-way twin {twin}" if twin else
               f"no shipped system is its one-way twin: leave out the connection"
               f"{'s' if len(into) > 1 else ''} into {vehicle}")
    raise InputError(f"{system.name} is a two-way system ({', '.join(into)}): a measured "
                     f"pulse cannot take the restraints' loads; {instead}")


def one_way_systems() -> list[SystemDefinition]:
    """The shipped systems that can take a measured pulse (one vehicle, nothing into it)."""
    found = []
    for source in system_sources():
        system = load_system_source(source)
        vehicles = [c for c, m in system.components.items()
                    if m in MODELS and MODELS[m].spec.role == "vehicle"]
        if len(vehicles) == 1 and not _into(system, vehicles[0]):
            found.append(system)
    return found


def five_thirty_fire_time(table: PulseTable, speed: float, scale: float = 1.0) -> float:
    """The 5-30 rule's time to fire [s] for the vehicle moved by ``table`` from ``speed``
    [m/s] at ``scale``: when an unrestrained occupant has moved 127 mm relative to it,
    less 30 ms (0 when that is negative). InputError when it does not move that far
    within the record.

    The rule as ``crashfmu.pulse.metrics.pulse_metrics`` gives it (``time_to_fire``) for
    the record from time zero, so that a system built with the pulse (``crashfmu build
    --pulse``) and a run on it (``crashfmu system --pulse``, whose output shows that
    metric) fire at the same time: one rule, not two.
    """
    from ..pulse.metrics import Kinematics, five_thirty

    kinematics = Kinematics(table.times, [scale * a for a in table.accelerations], speed)
    found = five_thirty(kinematics)
    if found is None:
        raise InputError(f"the 5-30 rule gives no time to fire for this record (speed "
                         f"{speed:g} m/s): an unrestrained occupant does not move 127 mm "
                         f"relative to the vehicle within it; give the fire time a value "
                         f"of its own")
    return max(found[1], 0.0)


def with_measured_pulse(system: SystemDefinition, table: PulseTable, *,
                        name: str | None = None) -> SystemDefinition:
    """``system`` with its vehicle a ``MeasuredPulse`` of ``table``.

    The vehicle's bindings are kept where MeasuredPulse has the parameter (``speed``,
    ``mass``; x_max and e go) and set to the table's speed and mass where it has them;
    a follower of a vehicle parameter keeps following it; a follower of a rule of the
    closed-form vehicle (``5-30``) is bound to the rule's value for the record
    (``five_thirty_fire_time``). ``name``: the new system's (default: the system's own
    with ``MeasuredPulse`` after it).

    Raises InputError for a two-way system (``check_one_way``).
    """
    vehicle = check_one_way(system)
    own = set(MEASURED_PULSE.parameters)
    parameters = {k: v for k, v in system.parameters.items()
                  if k.partition(".")[0] != vehicle or k.partition(".")[2] in own}
    for field_name in ("speed", "mass"):
        value = getattr(table, field_name)
        if value is not None:
            parameters[f"{vehicle}.{field_name}"] = value
    speed = parameters.get(f"{vehicle}.speed", MEASURED_PULSE.parameters["speed"].default)
    scale = parameters.get(f"{vehicle}.scale", 1.0)
    follows = {}
    for follower, source in system.follows.items():
        if source in RULES:
            parameters[follower] = five_thirty_fire_time(table, speed, scale)
        else:
            follows[follower] = source
            if source in parameters:  # the follower starts with what it follows
                parameters[follower] = parameters[source]
    return dataclasses.replace(
        system, name=name or f"{system.name}MeasuredPulse",
        description=f"{system.description} (the vehicle: a measured pulse)".strip(),
        components={**system.components, vehicle: MEASURED_PULSE.name},
        parameters=parameters, follows=follows, container=False)
