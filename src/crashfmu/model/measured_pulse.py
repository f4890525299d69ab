"""A vehicle whose acceleration is a measured record: the sled test's vehicle
(``MeasuredPulse``). Standard library only: this module is bundled into the FMUs.

The record is a table of times ``t_0 = 0 < t_1 < ... < t_(n-1)`` [s] and accelerations
``a_i`` [m/s^2], forward-positive (a frontal crash pulse is negative), as
``crashfmu.pulse`` reads it. Between samples the acceleration is linear; integrated
exactly, the motion is a cubic per interval. With ``tau = t - t_i`` in interval
``[t_i, t_(i+1)]`` of length ``h`` and slope ``s = (a_(i+1) - a_i) / h``:

* ``a(t) = scale (a_i + s tau)``;
* ``v(t) = speed + scale (V_i + a_i tau + s tau^2 / 2)``;
* ``x(t) = speed t + scale (X_i + V_i tau + a_i tau^2 / 2 + s tau^3 / 6)``,

where ``V_i`` and ``X_i`` are the integrals of the record to ``t_i`` (``V_0 = X_0 = 0``,
``V_(i+1) = V_i + h (a_i + a_(i+1)) / 2``, ``X_(i+1) = X_i + V_i h + h^2 (2 a_i + a_(i+1)) / 6``).
Past the record's end ``a = 0``: v stays at its last value and x goes on at it.
``crush = x``, as CrashPulse's ``crush`` is the vehicle's displacement while in contact.

The table is carried in the FMU's ``resources/`` as bytes in the format of
``encode_table`` (``decode_table`` checks them as an attacker's); this module only turns
bytes into a table and back, and opens no file. ``table_from_samples`` makes a table of
any record: samples before time zero are dropped, and a record whose first sample comes
after time zero takes its value at zero from the sample before zero (or, where
there is none, holds that first sample's value back to it).
"""

from __future__ import annotations

import bisect
import math
import struct
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from .errors import InputError
from .spec import ModelSpec, Parameter, Signal, check_fields, check_parameter

__all__ = [
    "DEFAULT_TABLE",
    "MAGIC",
    "MAX_SAMPLES",
    "MEASURED_PULSE_OUTPUTS",
    "MEASURED_PULSE_PARAMETERS",
    "SPEC",
    "TABLE_RESOURCE",
    "MeasuredPulseModel",
    "MeasuredPulseParameters",
    "PulseTable",
    "decode_table",
    "encode_table",
    "starting_at",
    "table_checksum",
    "table_from_samples",
]

_INF = math.inf

#: The file name of the table inside the FMU's ``resources/`` folder.
TABLE_RESOURCE = "measured_pulse.bin"
#: The first 8 bytes of a table file: its format's name and version (1).
MAGIC = b"CFMUPLS1"
#: The most samples a table may hold: 16 MB of doubles, over an hour at 100 kHz (a crash
#: record at 10 kHz for 0.3 s has 3,000), so that a made-up count cannot ask for gigabytes.
MAX_SAMPLES = 1_000_000
_HEADER = struct.Struct("<8sQdd")  # magic, number of samples, speed, mass (NaN: none)
_CHECKSUM = struct.Struct("<Q")   # 64-bit FNV-1a of every byte before it

#: The MeasuredPulse's parameters, in the order the FMU declares them.
MEASURED_PULSE_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("speed", "m/s", 15.56, 0.0, _INF, False, True,
                  "impact speed, toward the barrier: the velocity at t = 0 (56 km/h, the "
                  "NCAP full-frontal test)", label="Impact speed"),
        Parameter("mass", "kg", 1500.0, 0.0, _INF, True, True,
                  "the tested vehicle's mass: reported only, the record moves the vehicle "
                  "whatever it is", label="Vehicle mass"),
        Parameter("scale", "1", 1.0, 0.0, _INF, False, True,
                  "factor on the recorded acceleration (pulse scaling; 1: as measured)",
                  label="Pulse scale"),
    )
}

#: The outputs, named as CrashPulse's, so that it takes the place of a system's vehicle.
MEASURED_PULSE_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x", "m", "displacement from first contact, toward the barrier"),
        Signal("v", "m/s", "velocity, toward the barrier"),
        Signal("a", "m/s2", "acceleration, forward-positive (the record times scale; 0 "
                            "past its end)"),
        Signal("crush", "m", "deformation of the structure, taken as the displacement x"),
    )
}

#: The MeasuredPulse as the world outside its physics sees it: no inputs (the record
#: cannot feel the restraints' loads, so it drives one-way systems only).
SPEC = ModelSpec(
    name="MeasuredPulse",
    description="Vehicle moved by a measured acceleration record (sled pulse), piecewise "
                "linear and integrated exactly (crashfmu)",
    parameters=MEASURED_PULSE_PARAMETERS, inputs={}, outputs=MEASURED_PULSE_OUTPUTS,
    locals={"time": Signal("time", "s", "time since first contact")},
    stop_time=0.15, step_size=1e-4, role="vehicle")


def table_checksum(data: bytes) -> int:
    """The 64-bit FNV-1a hash of ``data``: the table file's check against damage (not
    against someone who writes a matching one on purpose; the values are checked too)."""
    value = 14695981039346656037
    for byte in data:
        value = ((value ^ byte) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return value


class PulseTable:
    """A checked acceleration record from t = 0 and its integrals at the samples.

    ``times`` [s] start at 0 and increase strictly; ``accelerations`` [m/s^2] are finite.
    ``speed`` [m/s] and ``mass`` [kg], where given, are the test's: the starts of the
    FMU's parameters of those names (None: the spec's defaults).
    ``velocity_gain[i]`` [m/s] and ``travel_gain[i]`` [m] are the exact integrals of the
    record (once and twice) from 0 to ``times[i]``.
    """

    __slots__ = ("accelerations", "mass", "speed", "times", "travel_gain", "velocity_gain")

    def __init__(self, times: Sequence[float], accelerations: Sequence[float], *,
                 speed: float | None = None, mass: float | None = None) -> None:
        t = tuple(float(v) for v in times)
        a = tuple(float(v) for v in accelerations)
        _check_table(t, a)
        for name, value in (("speed", speed), ("mass", mass)):
            if value is not None:
                check_parameter(name, value, MEASURED_PULSE_PARAMETERS)
        self.times, self.accelerations = t, a
        self.speed = None if speed is None else float(speed)
        self.mass = None if mass is None else float(mass)
        gains_v, gains_x = [0.0], [0.0]
        for i in range(len(t) - 1):
            h = t[i + 1] - t[i]
            gains_x.append(gains_x[-1] + gains_v[-1] * h + h * h * (2.0 * a[i] + a[i + 1]) / 6.0)
            gains_v.append(gains_v[-1] + h * (a[i] + a[i + 1]) / 2.0)
            _check_finite(i, t, a, gains_v[-1], gains_x[-1])
        self.velocity_gain, self.travel_gain = tuple(gains_v), tuple(gains_x)

    @property
    def end(self) -> float:
        """The record's last time [s]."""
        return self.times[-1]

    def integrals(self, t: float) -> tuple[float, float, float]:
        """The record's acceleration [m/s^2] at ``t`` >= 0 [s], and its integrals once
        [m/s] and twice [m] from 0 to ``t``, exact (0 acceleration past the end)."""
        times, a = self.times, self.accelerations
        if t >= times[-1]:
            tau = t - times[-1]
            gain = self.velocity_gain[-1]
            return (0.0 if tau > 0.0 else a[-1]), gain, self.travel_gain[-1] + gain * tau
        i = max(bisect.bisect_right(times, t) - 1, 0)
        tau = t - times[i]
        slope = (a[i + 1] - a[i]) / (times[i + 1] - times[i])
        gain = self.velocity_gain[i]
        return (a[i] + slope * tau,
                gain + tau * (a[i] + slope * tau / 2.0),
                self.travel_gain[i] + tau * (gain + tau * (a[i] / 2.0 + slope * tau / 6.0)))


def _check_table(t: tuple[float, ...], a: tuple[float, ...]) -> None:
    """Refuse, in one line, a table the model cannot run on."""
    if len(t) != len(a):
        raise InputError(f"the pulse table has {len(t)} times but {len(a)} accelerations: "
                         f"they must pair up")
    if not 2 <= len(t) <= MAX_SAMPLES:
        raise InputError(f"the pulse table has {len(t)} samples: 2 to {MAX_SAMPLES} are "
                         f"allowed")
    for i, (ti, ai) in enumerate(zip(t, a, strict=True)):
        if not (math.isfinite(ti) and math.isfinite(ai)):
            raise InputError(f"the pulse table's sample {i} is (t = {ti!r} s, a = {ai!r} "
                             f"m/s2): times and accelerations must be finite numbers")
        if i == 0 and ti != 0.0:
            raise InputError(f"the pulse table starts at t = {ti!r} s: it must start at "
                             f"t = 0 (impact)")
        if i > 0 and not ti > t[i - 1]:
            raise InputError(f"the pulse table's time goes from {t[i - 1]!r} s to {ti!r} s "
                             f"at sample {i}: it must increase strictly")


def _check_finite(i: int, t: tuple[float, ...], a: tuple[float, ...], gain_v: float,
                  gain_x: float) -> None:
    """Refuse, in one line, an interval whose slope or integrals overflow a double (finite
    samples such as a = -1e308 m/s2, or times 1e-320 s apart): the FMU would give inf
    and NaN for x, v or a there."""
    slope = (a[i + 1] - a[i]) / (t[i + 1] - t[i])
    if not (math.isfinite(slope) and math.isfinite(gain_v) and math.isfinite(gain_x)):
        raise InputError(f"the pulse table overflows between samples {i} and {i + 1} (t = "
                         f"{t[i]!r} to {t[i + 1]!r} s, a = {a[i]!r} to {a[i + 1]!r} m/s2): "
                         f"its slope and integrals must be finite numbers")


def table_from_samples(times: Iterable[float], accelerations: Iterable[float], *,
                       speed: float | None = None, mass: float | None = None) -> PulseTable:
    """The table of a record from time zero on: samples before t = 0 are dropped; where
    the first sample left comes after 0, the acceleration at t = 0 is the record's own
    there, interpolated linearly from the sample before it (as
    ``crashfmu.pulse.metrics.from_time_zero`` takes it, so that the pulse's metrics and
    the vehicle the FMU moves are one record), or held back from that first sample where
    the record has none before 0.

    ``speed`` and ``mass`` as ``PulseTable``'s. Raises InputError for a record with no
    sample at or after 0 (or a table it refuses).
    """
    samples = [(float(t), float(a)) for t, a in zip(times, accelerations, strict=True)]
    kept = [(t, a) for t, a in samples if t >= 0.0]
    if not kept:
        raise InputError("the record has no sample at or after time zero (impact): there "
                         "is no pulse to drive the vehicle with")
    if kept[0][0] > 0.0:
        before = [(t, a) for t, a in samples if t < 0.0]
        (t_after, a_after), a_zero = kept[0], kept[0][1]
        if before:
            # The same operations as from_time_zero's, so the same bits.
            t_before, a_before = before[-1]
            a_zero = a_before + (a_after - a_before) * (0.0 - t_before) / (
                t_after - t_before)
        kept.insert(0, (0.0, a_zero))
    return PulseTable([t for t, _ in kept], [a for _, a in kept], speed=speed, mass=mass)


def encode_table(table: PulseTable) -> bytes:
    """The table file's bytes: ``MAGIC``, the number of samples n (uint64), the speed
    and the mass (float64, NaN where not given), the n times and then the n
    accelerations (float64), and the checksum of all that (uint64, ``table_checksum``);
    every number little-endian. 40 + 16 n bytes."""
    n = len(table.times)
    starts = (math.nan if v is None else v for v in (table.speed, table.mass))
    body = (_HEADER.pack(MAGIC, n, *starts) + struct.pack(f"<{n}d", *table.times)
            + struct.pack(f"<{n}d", *table.accelerations))
    return body + _CHECKSUM.pack(table_checksum(body))


def decode_table(data: bytes, where: str = "the pulse table") -> PulseTable:
    """The table in bytes written by ``encode_table``, checked as an attacker's: its
    magic, its count against its length (before anything is unpacked), its checksum and
    every value. Raises InputError naming ``where`` and what is wrong, in one line."""
    if len(data) < _HEADER.size + _CHECKSUM.size or data[:len(MAGIC)] != MAGIC:
        raise InputError(f"{where} is not a crashfmu pulse table (format "
                         f"{MAGIC.decode()}): it does not start with that name")
    _, n, speed, mass = _HEADER.unpack_from(data)
    if not 2 <= n <= MAX_SAMPLES:
        raise InputError(f"{where} says it holds {n} samples: 2 to {MAX_SAMPLES} are "
                         f"allowed")
    expected = _HEADER.size + 16 * n + _CHECKSUM.size
    if len(data) != expected:
        raise InputError(f"{where} is {len(data)} bytes long, but {n} samples take "
                         f"{expected}: it is truncated or has bytes added")
    body = data[:-_CHECKSUM.size]
    (stored,) = _CHECKSUM.unpack_from(data, len(body))
    if stored != table_checksum(body):
        raise InputError(f"{where} is damaged: its checksum does not match its bytes")
    times = struct.unpack_from(f"<{n}d", data, _HEADER.size)
    accelerations = struct.unpack_from(f"<{n}d", data, _HEADER.size + 8 * n)
    try:
        return PulseTable(times, accelerations, speed=None if math.isnan(speed) else speed,
                          mass=None if math.isnan(mass) else mass)
    except InputError as error:
        raise InputError(f"{where}: {error}") from None


def _default_table() -> PulseTable:
    """A half sine of 100 ms sampled every 2 ms, its peak 267 m/s2 (27 g), so that the
    vehicle loses 17.0 m/s from 56 km/h (15.56 m/s) and rebounds at about 1.4 m/s: what the
    FMU runs on when it was built without a measured record (``crashfmu build``)."""
    duration, peak, samples = 0.1, 17.0 * math.pi / 0.2, 51
    times = [i * duration / (samples - 1) for i in range(samples)]
    return PulseTable(times, [-peak * math.sin(math.pi * t / duration) for t in times])


#: The record of an FMU built without one (see ``_default_table``).
DEFAULT_TABLE = _default_table()


def starting_at(table: PulseTable) -> ModelSpec:
    """``SPEC`` with the starts of ``speed`` and ``mass`` at the table's own, where it
    has them: the spec of an FMU built for that record."""
    parameters = dict(SPEC.parameters)
    for name in ("speed", "mass"):
        value = getattr(table, name)
        if value is not None:
            parameters[name] = replace(parameters[name], default=value)
    return replace(SPEC, parameters=parameters)


@dataclass(frozen=True)
class MeasuredPulseParameters:
    """Validated MeasuredPulse parameters (see ``MEASURED_PULSE_PARAMETERS``)."""

    speed: float = MEASURED_PULSE_PARAMETERS["speed"].default
    mass: float = MEASURED_PULSE_PARAMETERS["mass"].default
    scale: float = MEASURED_PULSE_PARAMETERS["scale"].default

    def __post_init__(self) -> None:
        check_fields(self, MEASURED_PULSE_PARAMETERS)


def _check_scaled(params: MeasuredPulseParameters, table: PulseTable) -> None:
    """Refuse, in one line, a scale that takes the record or its integrals over the
    record (at its samples) out of floating-point range: the FMU would give inf and NaN
    for x, v or a. The same check, in the same words, as measured_pulse_model.c's."""
    peak_a = max(abs(a) for a in table.accelerations)
    peak_v = max(abs(v) for v in table.velocity_gain)
    peak_x = max(abs(x) for x in table.travel_gain)
    scale, speed = params.scale, params.speed
    if not math.isfinite(speed * table.end):
        raise InputError(f"speed = {speed!r} m/s is not allowed: over the record's "
                         f"{table.end!r} s the vehicle would travel beyond floating-point "
                         f"range; speed must be below about "
                         f"{sys.float_info.max / table.end:.3g} m/s")
    if (math.isfinite(scale * peak_a) and math.isfinite(speed + scale * peak_v)
            and math.isfinite(speed * table.end + scale * peak_x)):
        return
    limit = sys.float_info.max / max(peak_a, peak_v, peak_x)
    raise InputError(f"scale = {scale!r} is not allowed: the record scaled by it leaves "
                     f"floating-point range (its largest |a| is {peak_a!r} m/s2, its "
                     f"integrals over its {table.end!r} s reach {peak_v!r} m/s and "
                     f"{peak_x!r} m, at speed = {speed!r} m/s); scale must be a finite "
                     f"number >= 0 below about {limit:.3g}")


class MeasuredPulseModel:
    """The vehicle moved by a record: its clock ``time`` [s] and, at that time, ``x`` [m],
    ``v`` [m/s], ``a`` [m/s^2] and ``crush`` [m]. The record is not state: a saved state
    is the time alone, the table comes with the model."""

    def __init__(self, params: MeasuredPulseParameters, table: PulseTable) -> None:
        _check_scaled(params, table)
        self.params = params
        self.table = table
        self.reset()

    def reset(self) -> None:
        """Back to t = 0."""
        self.at(0.0)

    @property
    def time(self) -> float:
        return self._time

    @time.setter
    def time(self, value: float) -> None:  # a restored FMU state sets the time
        self.at(float(value))

    def at(self, t: float) -> None:
        """Put the vehicle at time ``t`` [s] >= 0 (its motion there, exactly)."""
        p = self.params
        a, gain_v, gain_x = self.table.integrals(t)
        self._time = t
        self.a = p.scale * a
        self.v = p.speed + p.scale * gain_v
        self.x = p.speed * t + p.scale * gain_x
        self.crush = self.x

    @property
    def ended(self) -> bool:
        """Whether the clock is past the record's end (where a = 0 is assumed)."""
        return self._time > self.table.end

    def advance(self, h: float) -> None:
        """Move on by ``h`` s. Raises InputError, changing nothing, for a step that is not
        a finite number > 0."""
        if not (h > 0.0 and math.isfinite(h)):
            raise InputError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        start = self._time
        self.at(start + h)
        if not (math.isfinite(self.x) and math.isfinite(self.v) and math.isfinite(self.a)):
            x, v, a = self.x, self.v, self.a
            self.at(start)
            raise InputError(f"a step of {h:g} s to t = {start + h!r} s drives the vehicle "
                             f"beyond floating-point range (x = {x!r} m, v = {v!r} m/s, "
                             f"a = {a!r} m/s2); the model cannot represent it")
