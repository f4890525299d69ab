"""The paper's closed-form inversion of a frontal impact (Luo et al. 2023, Eqs 1-9).

From mass m, impact speed v, maximum crush x_max and restitution e (or rebound speed v'),
the spring-mass model gives the whole crash course in closed form:

* loading, 0 <= t <= t_m = pi / (2 w), w = v / x_max (Eq 6):
  a = -v w sin(w t), v(t) = v cos(w t), x = (v / w) sin(w t);
* unloading, t_m <= t <= t_end = t_m + pi / (2 w'), w' = w / e (Eq 7, with the ERRATA
  fix of the stray "c"): a = -v w cos(w' tau), v(t) = -(v w / w') sin(w' tau),
  x = (v w / w'^2)(cos(w' tau) - 1) + x_max, tau = t - t_m;
* after separation the mass leaves at v' = -e v and the crush stays at C = x_max (1 - e^2).

Everything is vectorised: parameters may be arrays (a thousand cases in one call), and
``history`` evaluates every case at every time (result shape ``cases + times``).
Only numpy is used; nothing here knows of FMI or files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..model.parameters import (
    OUTPUTS,
    PARAMETERS,
    CrashParameters,
    DerivedQuantities,
    check_representable,
)
from ..model.spec import G_STANDARD, allowed, out_of_range_message

__all__ = ["G_STANDARD", "HISTORY_UNITS", "History", "Inversion", "check_array",
           "loading_travel_time", "unrepresentable"]


#: Units of the columns of a ``History`` record: time, then CrashPulse's outputs (their
#: units from its spec) in the order a History holds them.
HISTORY_UNITS = {"time": "s", **{name: OUTPUTS[name].unit
                                 for name in ("a", "v", "x", "crush", "F", "phase")}}

FloatArray = NDArray[np.float64]


def check_array(name: str, values: ArrayLike) -> FloatArray:
    """Return ``values`` as a float array if every element is allowed for ``name``.

    Raises ValueError naming the parameter, the first offending value and the range.
    """
    array = np.asarray(values, dtype=float)
    ok = np.asarray(allowed(PARAMETERS[name], array))
    if not np.all(ok):
        bad = array[~ok].flat[0] if array.ndim else array
        where = "" if array.ndim == 0 else f" (element {int(np.flatnonzero(~ok.ravel())[0])})"
        raise InputError(out_of_range_message(name, float(bad), PARAMETERS) + where)
    return array


@dataclass(frozen=True)
class History:
    """Time histories of a crash, columns as in fmpy's results (``time`` first).

    Arrays have shape ``cases + times``; units are in ``HISTORY_UNITS``.
    """

    time: FloatArray
    a: FloatArray
    v: FloatArray
    x: FloatArray
    crush: FloatArray
    F: FloatArray
    phase: NDArray[np.int8]

    def to_records(self) -> np.ndarray:
        """One case as a structured array like ``fmpy.simulate_fmu`` returns."""
        if self.a.ndim != 1:
            raise InputError("to_records needs a single case (one-dimensional history)")
        names = list(HISTORY_UNITS)
        dtype = [(n, np.int32 if n == "phase" else np.float64) for n in names]
        out = np.empty(self.time.shape[-1], dtype=dtype)
        for n in names:
            out[n] = getattr(self, n)
        return out


def unrepresentable(mass: ArrayLike, speed: ArrayLike, x_max: ArrayLike,
                    e: ArrayLike) -> NDArray[np.bool_]:
    """Which cases have values each allowed but together out of float range (the
    stiffnesses k, k_unload or a frequency overflow or vanish): the cases ``Inversion``
    refuses, found for many at once (``check_representable`` says why, for one)."""
    with np.errstate(all="ignore"):
        m, v, x, e = (np.asarray(a, dtype=float) for a in (mass, speed, x_max, e))
        k_unload = m * (v / x) ** 2 / e ** 2
        k = m * (v / x) ** 2
        return np.asarray(~(np.isfinite(k_unload) & (k > 0) & (v / x / e > 0)))


class Inversion(DerivedQuantities):
    """Closed-form crash course of a free frontal impact (g = 0), for one or many cases.

    The derived quantities (``omega``, ``k``, ``t_max``, ``C``, ``impulse``, ... see
    ``DerivedQuantities``) are arrays of the cases' shape.

    Parameters
    ----------
    mass : array_like
        Vehicle mass [kg], > 0.
    speed : array_like
        Impact speed [m/s], > 0.
    x_max : array_like
        Maximum dynamic crush [m], > 0.
    e : array_like
        Coefficient of restitution [1], in (0, 1].

    The four broadcast against each other; ``shape`` is the shape of the cases.

    Raises
    ------
    ValueError
        naming the first parameter and value out of range.
    """

    def __init__(self, mass: ArrayLike, speed: ArrayLike, x_max: ArrayLike,
                 e: ArrayLike) -> None:
        arrays = [check_array(n, v) for n, v in
                  (("mass", mass), ("speed", speed), ("x_max", x_max), ("e", e))]
        self.mass, self.speed, self.x_max, self.e = np.broadcast_arrays(*arrays)
        self.shape: tuple[int, ...] = self.mass.shape
        bad = unrepresentable(self.mass, self.speed, self.x_max, self.e)
        if np.any(bad):
            i = int(np.flatnonzero(bad.ravel())[0])
            check_representable(*(float(a.ravel()[i]) for a in
                                  (self.mass, self.speed, self.x_max, self.e)))

    @classmethod
    def from_rebound(cls, mass: ArrayLike, speed: ArrayLike, x_max: ArrayLike,
                     rebound_speed: ArrayLike) -> Inversion:
        """Build from the measured rebound speed |v'| [m/s] instead of e (Eq 2)."""
        v = check_array("speed", speed)
        rebound = np.asarray(rebound_speed, dtype=float)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(rebound) & (rebound > 0) & (rebound < v)
        if not np.all(ok):
            bad = rebound[~ok].flat[0] if rebound.ndim else rebound
            raise InputError(
                f"rebound_speed = {float(bad)!r} m/s is not allowed: the rebound speed "
                f"(magnitude of the velocity at separation) must be a finite number above "
                f"0 and below the impact speed ({np.max(v):g} m/s)")
        return cls(mass, v, x_max, rebound / v)

    @classmethod
    def from_parameters(cls, params: CrashParameters) -> Inversion:
        """The closed form of one validated parameter set (its g is not used)."""
        return cls(params.mass, params.speed, params.x_max, params.e)

    def summary(self) -> list[tuple[str, Any, str, str]]:
        """Every input and derived quantity as (name, value, unit, meaning) rows."""
        rows: list[tuple[str, Any, str, str]] = [
            ("mass", self.mass, "kg", "mass"),
            ("speed", self.speed, "m/s", "impact speed"),
            ("x_max", self.x_max, "m", "maximum dynamic crush"),
            ("e", self.e, "1", "coefficient of restitution"),
        ]
        for name, unit, meaning in _DERIVED:
            rows.append((name, getattr(self, name), unit, meaning))
        rows.append(("peak_deceleration_g", self.peak_deceleration / G_STANDARD, "g",
                     f"peak deceleration in g ({G_STANDARD} m/s2)"))
        return rows

    # ------------------------------------------------------------------ histories
    def history(self, time: ArrayLike) -> History:
        """Acceleration, velocity, crush, force and phase at the given times [s].

        ``time`` (any shape, seconds from first contact, >= 0) is shared by every case;
        each result has shape ``self.shape + time.shape``.
        """
        t, columns = self._evaluate(time, derived=True)
        shape = columns["a"].shape
        return History(np.broadcast_to(t, shape), columns["a"], columns["v"], columns["x"],
                       columns["crush"], columns["F"], columns["phase"])

    def kinematics(self, time: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Only acceleration [m/s^2], velocity [m/s] and displacement [m] at ``time``.

        The same equations as ``history`` without the derived columns (crush, force,
        phase), for sweeps that need only these three.
        """
        _, columns = self._evaluate(time, derived=False)
        return columns["a"], columns["v"], columns["x"]

    def _evaluate(self, time: ArrayLike, derived: bool) -> tuple[FloatArray, dict[str, Any]]:
        t = np.asarray(time, dtype=float)
        if not np.all(np.isfinite(t)) or np.any(t < 0):
            raise InputError("time must be finite and >= 0 s (seconds since first contact)")
        shape = self.shape + t.shape
        names = ("a", "v", "x", "crush", "F") if derived else ("a", "v", "x")
        out: dict[str, Any] = {name: np.empty(shape) for name in names}
        if derived:
            out["phase"] = np.empty(shape, dtype=np.int8)
        samples = max(1, t.size)
        row_t = t.reshape(1, -1)
        cases = [c.reshape(-1, 1) for c in (self.mass, self.speed, self.x_max, self.e)]
        rows = {name: array.reshape(-1, t.size) for name, array in out.items()}
        # Work through the cases in blocks of about 2**15 samples, so that every
        # intermediate array stays in the processor's cache.
        per_block = max(1, 2 ** 15 // samples)
        for start in range(0, cases[0].shape[0], per_block):
            block = slice(start, start + per_block)
            _history_block(row_t, *(c[block] for c in cases),
                           **{name: rows[name][block] for name in rows})
        return t, out


def loading_travel_time(speed: float, x_max: float, travel: float) -> float | None:
    """The time [s] at which an unrestrained occupant, still at ``speed`` [m/s], is
    ``travel`` [m] ahead of the vehicle, if that happens during loading; else None.

    During loading the relative displacement is v t - (v / w) sin(w t) with w = v / x_max
    (Eq 6), so with theta = w t the crossing solves theta - sin(theta) = travel / x_max on
    [0, pi/2]. That function is increasing and convex there, so Newton's method from
    pi/2 (where it is >= 0) descends monotonically to the root: a handful of scalar steps
    instead of a bracketing search over the vectorised history. None when the occupant
    is still short of ``travel`` at t_m (x_max (pi/2 - 1) < travel): the crossing is in
    unloading or later, for a search over the whole course.
    """
    if not (speed > 0.0 and x_max > 0.0 and travel > 0.0):
        return None
    target = travel / x_max
    theta = 0.5 * math.pi
    if theta - math.sin(theta) < target:
        return None
    for _ in range(100):
        step = (theta - math.sin(theta) - target) / (1.0 - math.cos(theta))
        theta -= step
        if abs(step) <= 1e-16 * theta:
            break
    return theta * x_max / speed


def _history_block(t: FloatArray, mass: FloatArray, speed: FloatArray, x_max: FloatArray,
                   e: FloatArray, *, a: FloatArray, v: FloatArray, x: FloatArray,
                   crush: FloatArray | None = None, F: FloatArray | None = None,
                   phase: NDArray[np.int8] | None = None) -> None:
    """Eqs 6-7 and free flight for a block of cases (columns) at times t (one row).

    Written with in-place ufuncs (``out=``, ``where=``): the arithmetic is trivial, so the
    number of passes over the block sets the speed. ``crush``, ``F`` and ``phase`` are
    filled only when given.
    """
    acc, vel = a, v
    v = speed  # from here on v is the impact speed, as in the paper's equations
    w = v / x_max
    t_m = (np.pi / 2) / w
    w_u = w / e
    t_end = t_m + (np.pi / 2) / w_u
    residual = x_max * (1.0 - e * e)
    ev = e * v
    loading = t < t_m
    contact = t < t_end
    not_loading = ~loading
    # Each contact phase turns through a quarter period, so its angle lies in [0, pi/2]
    # (w t when loading, w' (t - t_m) when unloading). The half-angle tangent gives sine
    # and cosine from one tan call, well conditioned on that interval and several times
    # faster than separate sin and cos.
    half = np.multiply(0.5 * w, t)
    np.multiply(0.5 * w_u, t - t_m, out=half, where=not_loading)
    np.minimum(half, np.pi / 4, out=half)
    q = np.tan(half, out=half)
    # After separation q = 1 exactly, so that sin = 1 and cos = 0 exactly and the
    # unloading expressions continue into free flight with no branch of their own.
    np.copyto(q, 1.0, where=~contact)
    q2 = q * q
    d = np.add(q2, 1.0)
    np.reciprocal(d, out=d)
    sin_a = np.multiply(q, d)
    sin_a *= 2.0
    cos_a = np.subtract(1.0, q2, out=q2)
    cos_a *= d
    # loading: a = -v w sin, v = v cos, x = x_max sin                (Eq 6, v / w = x_max)
    # unloading: a = -v w cos, v = -e v sin, x = C + x_max e^2 cos    (Eq 7, w / w' = e)
    # separated (sin = 1, cos = 0): a = 0, v = -e v, x = C - e v (t - t_end)
    np.multiply(-v * w, sin_a, out=acc)
    np.multiply(-v * w, cos_a, out=acc, where=not_loading)
    np.multiply(v, cos_a, out=vel)
    np.multiply(-ev, sin_a, out=vel, where=not_loading)
    np.multiply(x_max, sin_a, out=x)
    drift = np.subtract(t, t_end, out=d)
    np.maximum(drift, 0.0, out=drift)
    drift *= -ev
    np.multiply(x_max * e * e, cos_a, out=cos_a)
    cos_a += residual
    np.add(cos_a, drift, out=x, where=not_loading)
    if crush is not None:
        np.copyto(crush, x)
        np.copyto(crush, residual, where=~contact)
    if F is not None:
        np.multiply(-mass, acc, out=F)
    if phase is not None:  # 1 loading, 2 unloading, 0 separated
        np.subtract(2 * contact.view(np.int8), loading.view(np.int8), out=phase)


_DERIVED = (
    ("omega", "rad/s", "loading frequency v / x_max"),
    ("k", "N/m", "loading stiffness m v^2 / x_max^2"),
    ("omega_unload", "rad/s", "unloading frequency omega / e"),
    ("k_unload", "N/m", "unloading stiffness k / e^2"),
    ("t_max", "s", "time of maximum crush (v = 0)"),
    ("t_end", "s", "time of separation"),
    ("C", "m", "residual crush x_max (1 - e^2)"),
    ("v_rebound", "m/s", "velocity at separation -e v"),
    ("delta_v", "m/s", "velocity change v (1 + e)"),
    ("impulse", "N s", "impulse m (v' - v)"),
    ("energy", "J", "impact energy m v^2 / 2"),
    ("energy_lost", "J", "energy dissipated E (1 - e^2)"),
    ("energy_rebound", "J", "kinetic energy at separation"),
    ("peak_force", "N", "peak contact force k x_max"),
    ("peak_deceleration", "m/s2", "peak deceleration v omega"),
)
