"""A vehicle on a fitted law (``LawCrash``): a loading curve of straight pieces, a straight
unloading of its own stiffness, made hysteretic and stepped exactly. Standard library only:
this module is bundled into the FMUs.

The mass obeys ``m x'' = m g + F_ext - F`` (x toward the barrier, from first contact), as
CrashPulse's, so that it takes CrashPulse's place in any system. The contact force ``F``:

* loading, ``F = L(x)``, while the crush grows past the largest crush so far ``x_peak``:
  the loading curve ``L``, straight pieces through the points ``(c_i, F_i)`` (from
  ``c_0 = 0``) and on beyond the last with ``final_stiffness``. Without a table the curve
  is the bilinear law of the parameters: ``k1 x`` up to ``x_knee``, then
  ``k1 x_knee + k2 (x - x_knee)``;
* unloading and reloading along ``F = L(x_peak) + k_unload (x - x_peak)`` below
  ``x_peak``; reloading goes back along that line to ``x_peak`` and on along ``L``;
* no force at or below the set ``s = x_peak - L(x_peak) / k_unload`` (separated); the
  mass re-contacts when it comes back to ``s``.

With the applied force ``f = m g + F_ext`` held over a communication step, each piece is a
linear oscillator ``m y'' = -K y`` about its own equilibrium (``K`` the piece's slope:
a sinusoid for K > 0, hyperbolic for K < 0, a parabola for K = 0) or free flight, each
with a closed form. ``advance`` steps along them and lands exactly on every piece end and
phase change: a piece end is crossed at the time the closed form gives from the velocity
the energy leaves there (as ``vehicle_laws.Impact`` does for one free impact); the
unloading line, free flight and the phase changes are CrashPulse's
(``hysteresis.HystereticMass``, which both vehicles share). So one free impact reproduces
``vehicle_laws.Impact`` to rounding, whatever the step.

A table comes in the FMU's ``resources/`` as bytes in the format of ``encode_table``
(``decode_table`` checks them as an attacker's), with the starts of the parameters of the
FMU built for it (the fitted values); this module only turns bytes into a table and back,
and opens no file.
"""

from __future__ import annotations

import bisect
import math
import struct
from dataclasses import dataclass, field, replace
from typing import ClassVar

from .errors import InputError
from .hysteresis import FREE, LOADING, UNLOADING, HystereticMass
from .measured_pulse import table_checksum as _fnv1a  # the same 64-bit FNV-1a
from .spec import ModelSpec, Parameter, Signal, check_fields, check_parameter

__all__ = [
    "CURVE_RESOURCE",
    "FREE",
    "LAW_CRASH_PARAMETERS",
    "LOADING",
    "MAGIC",
    "MAX_EVENTS_PER_STEP",
    "MAX_POINTS",
    "SPEC",
    "UNLOADING",
    "Curve",
    "LawCrashModel",
    "LawCrashParameters",
    "LawTable",
    "bilinear_curve",
    "decode_table",
    "encode_table",
    "starting_at",
]

_INF = math.inf

#: A step with more piece ends and phase changes than this is refused: only a force that
#: chatters the mass against the structure makes so many; smaller steps pass.
MAX_EVENTS_PER_STEP = 100_000

#: The file name of the loading table inside the FMU's ``resources/`` folder.
CURVE_RESOURCE = "law_crash.bin"
#: The first 8 bytes of a table file: its format's name and version (1).
MAGIC = b"CFMULAW1"
#: The most points a table may hold (a fitted table has one per 5 mm of crush: some 150).
MAX_POINTS = 100_000
#: magic, number of points (0: the parameters' curve), final slope, the parameters' starts
_HEADER = struct.Struct("<8sQd7d")
_CHECKSUM = struct.Struct("<Q")   # 64-bit FNV-1a of every byte before it

#: The LawCrash's parameters, in the order the FMU declares them. The defaults are the
#: bilinear fit of NHTSA test 10146 (curve 93, CFC 60; docs/pulse.md), rounded.
LAW_CRASH_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("mass", "kg", 1719.0, 0.0, _INF, True, True,
                  "vehicle mass (NHTSA 10146's test mass)", label="Vehicle mass"),
        Parameter("speed", "m/s", 15.86, 0.0, _INF, False, True,
                  "impact speed, toward the barrier (57.09 km/h, NHTSA 10146)",
                  label="Impact speed"),
        Parameter("k1", "N/m", 1.015e6, 0.0, _INF, True, True,
                  "loading stiffness up to the knee (bilinear fit of NHTSA 10146)",
                  label="Loading stiffness k1"),
        Parameter("k2", "N/m", 6.72e5, 0.0, _INF, False, True,
                  "loading stiffness beyond the knee (bilinear fit of NHTSA 10146)",
                  label="Loading stiffness k2"),
        Parameter("x_knee", "m", 0.166, 0.0, _INF, True, True,
                  "crush at the knee (bilinear fit of NHTSA 10146)", label="Knee crush"),
        Parameter("k_unload", "N/m", 2.78e7, 0.0, _INF, True, True,
                  "unloading stiffness from the peak (fitted to NHTSA 10146's rebound)",
                  label="Unloading stiffness"),
        Parameter("g", "m/s2", 0.0, -_INF, _INF, True, True,
                  "gravity along the impact axis, positive toward the barrier (0 for a "
                  "vehicle)", label="Gravity along the impact axis"),
    )
}

_INPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F_ext", "N", "external force on the mass along the impact axis, "
                             "positive toward the barrier"),
    )
}

#: The outputs, named as CrashPulse's, so that it takes the place of a system's vehicle.
_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x", "m", "displacement of the mass from first contact, toward the barrier"),
        Signal("v", "m/s", "velocity of the mass, positive toward the barrier"),
        Signal("a", "m/s2", "acceleration of the mass, positive toward the barrier"),
        Signal("crush", "m", "deformation of the structure; keeps the set after "
                             "separation"),
        Signal("F", "N", "contact force between mass and barrier, >= 0"),
        Signal("phase", "", "0 free, 1 loading, 2 unloading or reloading", integer=True),
    )
}

_STATE: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x_peak", "m", "largest crush so far; unloading and reloading start there"),
        Signal("f_ext_applied", "N", "F_ext held over the last step (behind the output a)",
               attribute="f_ext"),
    )
}

#: LawCrash as the world outside its physics sees it.
SPEC = ModelSpec(
    name="LawCrash",
    description=("Vehicle on a fitted law (bilinear, or a force-crush table in "
                 "resources/): loading along straight pieces, unloading of its own "
                 "stiffness, hysteretic and stepped exactly (crashfmu)"),
    parameters=LAW_CRASH_PARAMETERS, inputs=_INPUTS, outputs=_OUTPUTS, locals=_STATE,
    stop_time=0.15, step_size=1e-4, role="vehicle")


@dataclass(frozen=True)
class LawCrashParameters:
    """Validated LawCrash parameters (see ``LAW_CRASH_PARAMETERS``)."""

    mass: float = LAW_CRASH_PARAMETERS["mass"].default
    speed: float = LAW_CRASH_PARAMETERS["speed"].default
    k1: float = LAW_CRASH_PARAMETERS["k1"].default
    k2: float = LAW_CRASH_PARAMETERS["k2"].default
    x_knee: float = LAW_CRASH_PARAMETERS["x_knee"].default
    k_unload: float = LAW_CRASH_PARAMETERS["k_unload"].default
    g: float = LAW_CRASH_PARAMETERS["g"].default

    def __post_init__(self) -> None:
        check_fields(self, LAW_CRASH_PARAMETERS)
        if not math.isfinite(self.mass * self.g):
            raise InputError(f"mass = {self.mass!r} kg and g = {self.g!r} m/s2 together "
                             f"give a weight outside floating-point range")
        if not math.isfinite(self.k1 * self.x_knee):
            raise InputError(f"k1 = {self.k1!r} N/m and x_knee = {self.x_knee!r} m give a "
                             f"knee force outside floating-point range")


@dataclass(frozen=True)
class Curve:
    """A loading curve of straight pieces: points ``crush`` [m] (from 0, increasing) and
    ``force`` [N] (>= 0), and ``final_stiffness`` [N/m] (>= 0) beyond the last point."""

    crush: tuple[float, ...]
    force: tuple[float, ...]
    final_stiffness: float

    def __post_init__(self) -> None:
        _check_curve(self.crush, self.force, self.final_stiffness)

    def slope(self, piece: int) -> float:
        """The stiffness dF/dx [N/m] of piece ``piece`` (the last goes on for ever)."""
        if piece >= len(self.crush) - 1:
            return self.final_stiffness
        return ((self.force[piece + 1] - self.force[piece])
                / (self.crush[piece + 1] - self.crush[piece]))

    def piece(self, x: float) -> int:
        """The piece that holds crush ``x`` [m] (a point starts its piece)."""
        return max(bisect.bisect_right(self.crush, x) - 1, 0)

    def __call__(self, x: float) -> float:
        """The loading force [N] at crush ``x`` [m] >= 0."""
        piece = self.piece(x)
        return self.force[piece] + self.slope(piece) * (x - self.crush[piece])


def _check_curve(crush: tuple[float, ...], force: tuple[float, ...],
                 final_stiffness: float) -> None:
    """Refuse, in one line, a curve the model cannot run on."""
    if len(crush) != len(force):
        raise InputError(f"the loading table has {len(crush)} crush points but "
                         f"{len(force)} forces: they must pair up")
    if not 1 <= len(crush) <= MAX_POINTS:
        raise InputError(f"the loading table has {len(crush)} points: 1 to {MAX_POINTS} "
                         f"are allowed")
    for i, (c, f) in enumerate(zip(crush, force, strict=True)):
        if not (math.isfinite(c) and math.isfinite(f)):
            raise InputError(f"the loading table's point {i} is (crush = {c!r} m, force = "
                             f"{f!r} N): crush and force must be finite numbers")
        if i == 0 and c != 0.0:
            raise InputError(f"the loading table starts at crush {c!r} m: it must start at "
                             f"0 m (first contact)")
        if i > 0 and not c > crush[i - 1]:
            raise InputError(f"the loading table's crush goes from {crush[i - 1]!r} m to "
                             f"{c!r} m at point {i}: it must increase strictly")
        if f < 0.0:
            raise InputError(f"the loading table's force at point {i} is {f!r} N: it must "
                             f"be >= 0 N")
        if i > 0 and not math.isfinite((f - force[i - 1]) / (c - crush[i - 1])):
            raise InputError(f"the loading table's slope between points {i - 1} and {i} "
                             f"is outside floating-point range")
    if not (final_stiffness >= 0.0 and math.isfinite(final_stiffness)):
        raise InputError(f"the loading table's stiffness beyond its last point is "
                         f"{final_stiffness!r} N/m: it must be a finite number >= 0 N/m")


def bilinear_curve(k1: float, k2: float, x_knee: float) -> Curve:
    """The parameters' loading curve: ``k1`` [N/m] up to ``x_knee`` [m], then ``k2``."""
    return Curve((0.0, x_knee), (0.0, k1 * x_knee), k2)


@dataclass(frozen=True)
class LawTable:
    """What the table file holds: the loading ``curve`` (None: the parameters' bilinear
    curve) and ``starts``, the parameters' start values of the FMU built for it (name ->
    value, SI units; those not given keep the spec's defaults)."""

    curve: Curve | None = None
    starts: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, value in self.starts.items():
            if name not in LAW_CRASH_PARAMETERS:
                raise InputError(f"{name}: no LawCrash parameter; the parameters are "
                                 f"{', '.join(LAW_CRASH_PARAMETERS)}")
            check_parameter(name, value, LAW_CRASH_PARAMETERS)


def encode_table(table: LawTable) -> bytes:
    """The table file's bytes: ``MAGIC``, the number of points n (uint64; 0: the curve of
    the parameters k1, k2, x_knee), the final stiffness (float64), the start of each
    parameter in the order of ``LAW_CRASH_PARAMETERS`` (float64, NaN where not given), the
    n crush values and then the n forces (float64), and the checksum of all that (uint64,
    64-bit FNV-1a); every number little-endian. 88 + 16 n bytes."""
    starts = [table.starts.get(name, math.nan) for name in LAW_CRASH_PARAMETERS]
    curve = table.curve
    if curve is None:
        body = _HEADER.pack(MAGIC, 0, 0.0, *starts)
    else:
        n = len(curve.crush)
        body = (_HEADER.pack(MAGIC, n, curve.final_stiffness, *starts)
                + struct.pack(f"<{n}d", *curve.crush) + struct.pack(f"<{n}d", *curve.force))
    return body + _CHECKSUM.pack(_fnv1a(body))


def decode_table(data: bytes, where: str = "the loading table") -> LawTable:
    """The table in bytes written by ``encode_table``, checked as an attacker's: its
    magic, its count against its length (before anything is unpacked), its checksum and
    every value. Raises InputError naming ``where`` and what is wrong, in one line."""
    if len(data) < _HEADER.size + _CHECKSUM.size or data[:len(MAGIC)] != MAGIC:
        raise InputError(f"{where} is not a crashfmu loading table (format "
                         f"{MAGIC.decode()}): it does not start with that name")
    _, n, final, *starts = _HEADER.unpack_from(data)
    if n > MAX_POINTS:
        raise InputError(f"{where} says it holds {n} points: 0 to {MAX_POINTS} are allowed")
    expected = _HEADER.size + 16 * n + _CHECKSUM.size
    if len(data) != expected:
        raise InputError(f"{where} is {len(data)} bytes long, but {n} points take "
                         f"{expected}: it is truncated or has bytes added")
    body = data[:-_CHECKSUM.size]
    (stored,) = _CHECKSUM.unpack_from(data, len(body))
    if stored != _fnv1a(body):
        raise InputError(f"{where} is damaged: its checksum does not match its bytes")
    given = {name: value for name, value in zip(LAW_CRASH_PARAMETERS, starts, strict=True)
             if not math.isnan(value)}
    try:
        curve = None
        if n > 0:
            crush = struct.unpack_from(f"<{n}d", data, _HEADER.size)
            force = struct.unpack_from(f"<{n}d", data, _HEADER.size + 8 * n)
            curve = Curve(crush, force, final)
        return LawTable(curve, given)
    except InputError as error:
        raise InputError(f"{where}: {error}") from None


def starting_at(table: LawTable) -> ModelSpec:
    """``SPEC`` with the starts of the table's parameters: the spec of its FMU."""
    parameters = dict(SPEC.parameters)
    for name, value in table.starts.items():
        parameters[name] = replace(parameters[name], default=value)
    return replace(SPEC, parameters=parameters)


class LawCrashModel(HystereticMass):
    """State and exact stepping of one mass against a structure of a fitted law.

    Parameters
    ----------
    params : LawCrashParameters
        Mass, impact speed, the bilinear curve, the unloading stiffness and gravity.
    curve : Curve or None
        The loading curve of a table; None: the bilinear curve of ``params``.

    The state and outputs (``time``, ``x``, ``v``, ``x_peak``, ``phase``, ``a``, ``F``,
    ``crush``) are ``HystereticMass``'s.
    """

    max_events: ClassVar[int] = MAX_EVENTS_PER_STEP
    events_counted: ClassVar[str] = "piece ends and contact phase changes"

    def __init__(self, params: LawCrashParameters, curve: Curve | None = None) -> None:
        self.params = params
        self.curve = curve if curve is not None else bilinear_curve(
            params.k1, params.k2, params.x_knee)
        self.mass = params.mass
        self.k_unload = params.k_unload
        self.omega_unload = math.sqrt(params.k_unload / params.mass)
        self.weight = params.mass * params.g
        self.reset()

    # ------------------------------------------------------------------ outputs
    def loading_force(self, x: float) -> float:
        """The loading curve at the crush ``x`` [N]."""
        return self.curve(x)

    def depth(self) -> float:
        """How far below ``x_peak`` the unloading line reaches zero force [m]:
        L(x_peak) / k_unload."""
        return self.curve(self.x_peak) / self.k_unload

    def contact_force(self) -> float:
        """Contact force of the present state [N], >= 0."""
        if self.phase == LOADING:
            return self.curve(self.x) if self.x > 0.0 else self.curve.force[0]
        if self.phase == UNLOADING:
            force = self.curve(self.x_peak) + self.k_unload * (self.x - self.x_peak)
            return force if force > 0.0 else 0.0
        return 0.0

    # ------------------------------------------------------------------ stepping
    def _load(self, f: float, remaining: float) -> float:
        """Advance along the loading curve to the end of the step, the piece's end or the
        turn (v = 0); return the time used. The mass moves toward the barrier (v >= 0),
        so it crosses each piece once."""
        curve, m = self.curve, self.mass
        j = curve.piece(self.x)
        x, v = self.x, self.v
        slope = curve.slope(j)
        net = curve.force[j] + slope * (x - curve.crush[j]) - f  # resisting force [N]
        length = curve.crush[j + 1] - x if j + 1 < len(curve.crush) else math.inf
        crossed = _cross(net, slope, v, length, m)
        if crossed is not None:
            used, v_end = crossed
            event = "end"
        else:
            used, dx_turn = _turn(net, slope, v, m)
            event = "turn"
        if used >= remaining:
            dx, v1 = _move(net, slope, v, m, remaining)
            self.x = x + dx
            self.v = v1
            self.x_peak = max(self.x_peak, self.x)
            return remaining
        if event == "end":
            self.x = self.x_peak = curve.crush[j + 1]
            self.v = v_end
        else:
            self.x = self.x_peak = x + dx_turn
            self.v = 0.0
            self.phase = UNLOADING
        return used

def _move(net: float, slope: float, v: float, m: float, tau: float) -> tuple[float, float]:
    """(dx [m], v [m/s]) after ``tau`` [s] on a piece entered at ``v`` with the resisting
    force ``net`` [N] (contact minus applied) and the stiffness ``slope`` [N/m]."""
    if slope == 0.0:
        accel = -net / m
        return tau * (v + 0.5 * accel * tau), v + accel * tau
    w = math.sqrt(abs(slope) / m)
    y0, u0 = net / slope, v / w  # offset from the piece's equilibrium [m], v / w [m]
    wt = w * tau
    if slope > 0.0:
        sn, cm = math.sin(wt), 2.0 * math.sin(0.5 * wt) ** 2
        return u0 * sn - y0 * cm, v - w * (y0 * sn + u0 * cm)
    sh, ch = math.sinh(wt), 2.0 * math.sinh(0.5 * wt) ** 2  # cosh - 1 without cancelling
    return u0 * sh + y0 * ch, v + w * (y0 * sh + u0 * ch)


def _cross(net: float, slope: float, v: float, length: float, m: float
           ) -> tuple[float, float] | None:
    """(time [s], velocity [m/s]) to cross the rest of a piece, ``length`` [m], entered
    at ``v`` >= 0 with the resisting force ``net`` [N]; None if the mass stops first."""
    if math.isinf(length):
        return None
    work = net * length + 0.5 * slope * length * length  # the work the piece takes [J]
    left = v * v - 2.0 * work / m
    if not left > 0.0:
        return None
    v1 = math.sqrt(left)
    if slope == 0.0:
        return 2.0 * length / (v + v1), v1
    w = math.sqrt(abs(slope) / m)
    y0, y1 = net / slope, net / slope + length
    u0, u1 = v / w, v1 / w
    if slope > 0.0:
        # (y, u) turns clockwise on a circle, u > 0 all the way: no wrap of the angle.
        return (math.atan2(y1, u1) - math.atan2(y0, u0)) / w, v1
    # Hyperbolic: u - y decays as exp(-w t) and u + y grows as exp(w t); whichever is
    # > 0 at the start stays so. log1p of the relative change, not log of the ratio: as
    # exact, and C's log has a symbol of glibc 2.29 (log1p's loads on older ones).
    if u0 - y0 > 0.0:
        return math.log1p(((u0 - y0) - (u1 - y1)) / (u1 - y1)) / w, v1
    return math.log1p(((u1 + y1) - (u0 + y0)) / (u0 + y0)) / w, v1


def _turn(net: float, slope: float, v: float, m: float) -> tuple[float, float]:
    """(time [s], dx [m]) from the present state to where the velocity is zero on its
    piece; (inf, inf) where it never is (a piece that does not stop the mass)."""
    if slope == 0.0:
        if not net > 0.0:
            return math.inf, math.inf
        return m * v / net, 0.5 * m * v * v / net
    w = math.sqrt(abs(slope) / m)
    y0, u0 = net / slope, v / w
    if slope > 0.0:
        radius = math.hypot(y0, u0)
        dx = u0 * u0 / (radius + y0) if y0 > 0.0 else radius - y0
        return (0.5 * math.pi - math.atan2(y0, u0)) / w, dx
    # s < 0 stops the mass only while the force resists (y < 0) and |y| > u.
    if not (y0 < 0.0 and u0 + y0 < 0.0):
        return math.inf, math.inf
    y1 = -math.sqrt((y0 - u0) * (y0 + u0))
    return math.log1p(((u0 - y0) + y1) / -y1) / w, y1 - y0
