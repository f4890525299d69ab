"""The MeasuredPulse FMU of a measured crash pulse: its record written into the FMU's
``resources/`` (``crashfmu.model.measured_pulse``'s table file), in every build.

Apart from ``crashfmu.fmu.build`` because it builds with either backend (pythonfmu, and
the native builds that themselves use ``build``), and reads ``crashfmu.pulse``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..model.measured_pulse import (
    SPEC,
    TABLE_RESOURCE,
    encode_table,
    starting_at,
    table_from_samples,
)
from ..model.spec import check_parameter
from ..registry import ModelEntry, entry
from .build import build_fmu

if TYPE_CHECKING:  # the pulse package needs numpy and scipy, imported where used
    from ..pulse.record import Pulse

__all__ = ["build_measured_pulse", "measured_pulse_entry"]


def measured_pulse_entry(pulse: Pulse, *, cfc: int | None = None, speed: float | None = None,
                         mass: float | None = None) -> ModelEntry:
    """The MeasuredPulse model entry that carries ``pulse``'s record in its ``resources``.

    The record is filtered with CFC ``cfc`` first where one is given (the whole record,
    its lead-in before time zero included, as ``crashfmu metrics --cfc`` does), then made a
    table from time zero (``crashfmu.model.measured_pulse.table_from_samples``). The FMU's
    ``speed`` [m/s] and ``mass`` [kg] start at the values given, else at the test's own
    (``Pulse.v0``, ``Pulse.mass``), else (mass only) at the spec's default.

    Raises
    ------
    InputError
        For a pulse that states no impact speed when none is given, a CFC the filter
        refuses, or a record the table refuses (NaN, time that does not increase, no
        sample after time zero, too many samples).
    """
    acceleration = pulse.acceleration
    if cfc is not None:
        from ..pulse.filters import cfc_filter

        acceleration = cfc_filter(pulse.time, acceleration, cfc)
    if speed is None:
        speed = pulse.v0
    if speed is None:
        raise InputError(f"{pulse.source} does not state the impact speed: give speed "
                         f"(the vehicle's velocity at time zero, m/s)")
    if mass is None:
        mass = pulse.mass
    base = entry(SPEC.name)
    table = table_from_samples(pulse.time.tolist(), acceleration.tolist(),
                               speed=check_parameter("speed", speed, base.spec.parameters),
                               mass=None if mass is None else check_parameter(
                                   "mass", mass, base.spec.parameters))
    return dataclasses.replace(base, spec=starting_at(table),
        resources=((TABLE_RESOURCE, encode_table(table)),))


def build_measured_pulse(pulse: Pulse, out_dir: str | Path, *, backend: str = "python",
                         fmi_version: int = 2, cfc: int | None = None,
                         speed: float | None = None, mass: float | None = None) -> Path:
    """Build the MeasuredPulse FMU of ``pulse`` (a ``crashfmu.pulse.Pulse``, as
    ``read_pulse`` gives it) into ``out_dir``; returns the path of ``MeasuredPulse.fmu``.

    ``backend`` is ``python`` (pythonfmu, FMI 2.0) or ``native`` (C, FMI 2.0 or, with
    ``fmi_version=3``, FMI 3.0); ``cfc``, ``speed`` and ``mass`` as ``measured_pulse_entry``.

    Raises InputError as ``measured_pulse_entry``, and for a backend or FMI version there
    is no such build of; BuildError when the build fails.
    """
    from .choices import backend_named

    source = measured_pulse_entry(pulse, cfc=cfc, speed=speed, mass=mass)
    backend = backend_named(backend)
    if fmi_version not in (2, 3):
        raise InputError(f"FMI version {fmi_version!r} is not known; use 2 or 3")
    if backend == "python":
        if fmi_version != 2:
            raise InputError("the pythonfmu build is FMI 2.0 only: FMI 3.0 needs "
                             "backend native")
        return build_fmu(source, out_dir)
    if source.c_file is None:
        raise InputError(f"{source.name} has no C model file yet, so no native build")
    if fmi_version == 3:
        from .native3 import build_native3

        return build_native3(source, out_dir)
    from .native import build_native

    return build_native(source, out_dir)
