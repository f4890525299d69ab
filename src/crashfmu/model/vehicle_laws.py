"""Vehicle laws for one free frontal impact: a loading force-crush curve made of straight
pieces, and a straight unloading from the peak. Standard library only.

The mass obeys ``m x'' = -F(x)`` (x toward the barrier, from first contact, v0 > 0 at
t = 0). Three laws share one description:

* ``paper``: ``F = k x`` while loading, unloading along ``k' = k / e**2`` from the
  peak (Luo et al. 2023, Eqs 4-8);
* ``bilinear``: ``F = k1 x`` up to the knee ``x_knee``, then ``F = k1 x_knee +
  k2 (x - x_knee)``;
* ``table``: the force-crush points of a test, joined by straight lines.

Beyond its last point a curve goes on with ``final_stiffness`` [N/m]. The unloading
starts at the peak crush ``x_peak`` (where the velocity falls to zero, time ``t_m``)
with the force ``F_u`` and goes down along its own stiffness ``k_u``:
``F = F_u + k_u (x - x_peak)`` until the force is zero, at the crush
``x_peak - F_u / k_u``, where the mass separates and flies off at constant velocity.
``F_u`` is the loading curve's force at ``x_peak`` unless the law gives its own (the
force drops at ``t_m``).

Each straight piece of force is a linear oscillator, so the motion is known exactly
piece by piece (closed form): on a piece with stiffness ``s`` (the slope dF/dx) it is a
sinusoid (s > 0), a hyperbolic sine and cosine (s < 0) or a parabola (s = 0); the
unloading is a quarter of a sinusoid. The bilinear law is two sinusoids, then the
unloading's; the paper's law is one, then the unloading's. During loading the mass moves
toward the barrier (v > 0), so it crosses each piece once, at a time found in closed form
from the energy it has left.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

from .errors import InputError

__all__ = ["LAWS", "Impact", "LoadingCurve", "VehicleLaw", "bilinear_law", "paper_law",
           "table_law"]

#: The laws by name, in the order the command line offers them.
LAWS = ("paper", "bilinear", "table")


@dataclass(frozen=True)
class LoadingCurve:
    """A loading force-crush curve of straight pieces.

    Parameters
    ----------
    crush : tuple of float
        The points' crush [m], from 0, strictly increasing.
    force : tuple of float
        The force at each point [N], >= 0.
    final_stiffness : float
        The slope beyond the last point [N/m] (>= 0: the curve never falls below zero
        there).
    """

    crush: tuple[float, ...]
    force: tuple[float, ...]
    final_stiffness: float

    def __post_init__(self) -> None:
        if len(self.crush) != len(self.force) or not self.crush:
            raise InputError(f"a loading curve needs as many forces as crush points, at "
                             f"least one: {len(self.crush)} crush, {len(self.force)} force")
        if self.crush[0] != 0.0:
            raise InputError(f"a loading curve starts at crush 0 m, not {self.crush[0]!r}")
        for a, b in itertools.pairwise(self.crush):
            if not b > a:
                raise InputError(f"the crush of a loading curve must increase from point "
                                 f"to point: {b!r} m follows {a!r} m")
        for value in (*self.crush, *self.force, self.final_stiffness):
            if not math.isfinite(value):
                raise InputError(f"a loading curve holds {value!r}: every crush [m], "
                                 f"force [N] and stiffness [N/m] must be finite")
        if min(self.force) < 0.0:
            raise InputError(f"a loading curve's force must be >= 0 N, not "
                             f"{min(self.force)!r}")
        if self.final_stiffness < 0.0:
            raise InputError(f"the stiffness beyond a loading curve's last point must be "
                             f">= 0 N/m, not {self.final_stiffness!r}")

    def slope(self, piece: int) -> float:
        """The stiffness dF/dx [N/m] of piece ``piece`` (the last goes on for ever)."""
        if piece >= len(self.crush) - 1:
            return self.final_stiffness
        return ((self.force[piece + 1] - self.force[piece])
                / (self.crush[piece + 1] - self.crush[piece]))

    def __call__(self, x: float) -> float:
        """The loading force [N] at crush ``x`` [m] >= 0."""
        piece = max(bisect.bisect_right(self.crush, x) - 1, 0)
        return self.force[piece] + self.slope(piece) * (x - self.crush[piece])


@dataclass(frozen=True)
class VehicleLaw:
    """A vehicle law: its name, its loading curve and its unloading.

    Parameters
    ----------
    name : str
        ``paper``, ``bilinear`` or ``table``.
    loading : LoadingCurve
        The force while the crush grows.
    unloading_stiffness : float
        ``k_u`` [N/m] > 0, the slope of the unloading from the peak.
    unloading_force : float or None
        ``F_u`` [N] > 0, the force at the start of the unloading; None: the loading force
        at the peak.
    """

    name: str
    loading: LoadingCurve
    unloading_stiffness: float
    unloading_force: float | None = None

    def __post_init__(self) -> None:
        if self.name not in LAWS:
            raise InputError(f"no vehicle law {self.name!r}: the laws are "
                             f"{', '.join(LAWS)}")
        if not (self.unloading_stiffness > 0.0 and math.isfinite(self.unloading_stiffness)):
            raise InputError(f"the unloading stiffness must be a finite number > 0 N/m, "
                             f"not {self.unloading_stiffness!r}")
        if self.unloading_force is not None and not (
                self.unloading_force > 0.0 and math.isfinite(self.unloading_force)):
            raise InputError(f"the force at the start of the unloading must be a finite "
                             f"number > 0 N, not {self.unloading_force!r}")


def paper_law(k: float, e: float) -> VehicleLaw:
    """The paper's law: loading ``k`` [N/m], unloading ``k / e**2`` (0 < e <= 1)."""
    if not 0.0 < e <= 1.0:
        raise InputError(f"e = {e!r} is not allowed: the restitution is in (0, 1]")
    return VehicleLaw("paper", LoadingCurve((0.0,), (0.0,), k), k / (e * e))


def bilinear_law(k1: float, k2: float, x_knee: float, k_unload: float,
                 unloading_force: float | None = None) -> VehicleLaw:
    """Loading ``k1`` [N/m] up to ``x_knee`` [m], then ``k2`` [N/m]; unloading ``k_unload``
    [N/m] from the peak (from ``unloading_force`` [N] if given)."""
    if not (x_knee > 0.0 and math.isfinite(x_knee)):
        raise InputError(f"x_knee = {x_knee!r} m is not allowed: the knee is a finite "
                         f"crush > 0 m")
    if not (k1 > 0.0 and math.isfinite(k1)):
        raise InputError(f"k1 = {k1!r} N/m is not allowed: the first loading stiffness is "
                         f"a finite number > 0 N/m")
    return VehicleLaw("bilinear", LoadingCurve((0.0, x_knee), (0.0, k1 * x_knee), k2),
                      k_unload, unloading_force)


def table_law(crush: tuple[float, ...], force: tuple[float, ...], k_unload: float,
              unloading_force: float | None = None,
              final_stiffness: float = 0.0) -> VehicleLaw:
    """The force-crush points ``crush`` [m], ``force`` [N] joined by straight lines, the
    force held beyond the last (``final_stiffness`` 0 N/m unless given); unloading
    ``k_unload`` [N/m] from the peak (from ``unloading_force`` [N] if given)."""
    return VehicleLaw("table", LoadingCurve(tuple(crush), tuple(force), final_stiffness),
                      k_unload, unloading_force)


@dataclass(frozen=True)
class _Piece:
    t: float      # time the mass enters the piece [s]
    x: float      # its crush there [m]
    v: float      # its velocity there [m/s], > 0
    force: float  # the force there [N]
    slope: float  # the piece's stiffness [N/m]


class Impact:
    """One free impact of ``mass`` [kg] at ``v0`` [m/s] > 0 on a vehicle law, solved piece
    by piece in closed form.

    Attributes
    ----------
    t_max : float
        Time of the peak crush [s] (the velocity is zero there).
    x_peak : float
        The peak (dynamic) crush [m].
    unloading_force : float
        ``F_u`` [N], the force as the unloading starts.
    t_end : float
        Time of separation [s] (the force reaches zero).
    crush_at_separation : float
        ``x_peak - F_u / k_u`` [m].
    v_rebound : float
        The speed away from the barrier after separation [m/s], > 0.
    """

    def __init__(self, law: VehicleLaw, mass: float, v0: float) -> None:
        if not (mass > 0.0 and math.isfinite(mass)):
            raise InputError(f"mass = {mass!r} kg is not allowed: a finite number > 0 kg")
        if not (v0 > 0.0 and math.isfinite(v0)):
            raise InputError(f"v0 = {v0!r} m/s is not allowed: the impact speed is a "
                             f"finite number > 0 m/s")
        self.law, self.mass, self.v0 = law, mass, v0
        curve = law.loading
        pieces: list[_Piece] = []
        t, x, v, force = 0.0, 0.0, v0, curve.force[0]
        for index in range(len(curve.crush)):
            slope = curve.slope(index)
            pieces.append(_Piece(t, x, v, force, slope))
            length = curve.crush[index + 1] - x if index + 1 < len(curve.crush) else math.inf
            crossed = self._cross(force, slope, v, length)
            if crossed is None:
                break
            t += crossed[0]
            x, v = curve.crush[index + 1], crossed[1]
            force = curve.force[index + 1]
        else:  # the last piece goes on for ever, so _cross found its turn
            raise AssertionError("unreachable")
        self._pieces = pieces
        self._starts = [p.t for p in pieces]
        last = pieces[-1]
        dt, dx = self._turn(last.force, last.slope, last.v)
        self.t_max = last.t + dt
        self.x_peak = last.x + dx
        f_peak = last.force + last.slope * dx
        self.unloading_force = f_peak if law.unloading_force is None else law.unloading_force
        if not self.unloading_force > 0.0:
            raise InputError(f"the loading force at the peak crush is "
                             f"{self.unloading_force!r} N: the law never stops the mass")
        self._w_unload = math.sqrt(law.unloading_stiffness / mass)
        self._depth = self.unloading_force / law.unloading_stiffness
        self.t_end = self.t_max + 0.5 * math.pi / self._w_unload
        self.crush_at_separation = self.x_peak - self._depth
        self.v_rebound = self._w_unload * self._depth

    def _cross(self, force: float, slope: float, v: float, length: float
               ) -> tuple[float, float] | None:
        """(time [s], velocity [m/s]) to cross a piece of ``length`` [m] entered at ``v``
        with ``force``; None if the mass stops inside it."""
        if math.isinf(length):
            return None
        work = force * length + 0.5 * slope * length * length  # J per kg times m
        left = v * v - 2.0 * work / self.mass
        if not left > 0.0:
            return None
        v1 = math.sqrt(left)
        m = self.mass
        if slope == 0.0:
            return 2.0 * length / (v + v1), v1
        w = math.sqrt(abs(slope) / m)
        y0 = force / slope  # offset from the piece's equilibrium (F = s y) [m]
        y1 = y0 + length
        u0, u1 = v / w, v1 / w
        if slope > 0.0:
            return (math.atan2(y1, u1) - math.atan2(y0, u0)) / w, v1
        # Hyperbolic: u - y decays as exp(-w t). A falling piece starts with a force > 0
        # (the next point's is >= 0), so y0 < 0 and u - y stays > 0 across it.
        return math.log((u0 - y0) / (u1 - y1)) / w, v1

    def _turn(self, force: float, slope: float, v: float) -> tuple[float, float]:
        """(time [s], crush [m]) from a piece's start to where the velocity is zero."""
        m = self.mass
        if slope == 0.0:
            if not force > 0.0:
                raise InputError("the loading curve ends with no force and no stiffness: "
                                 "the law never stops the mass")
            return m * v / force, 0.5 * m * v * v / force
        w = math.sqrt(abs(slope) / m)
        y0 = force / slope
        u0 = v / w
        if slope > 0.0:
            radius = math.hypot(y0, u0)
            return (0.5 * math.pi - math.atan2(y0, u0)) / w, radius - y0
        # s < 0 stops the mass only while the force is > 0 (y < 0), at |y| = sqrt(y^2-u^2)
        y1 = -math.sqrt(y0 * y0 - u0 * u0)
        return math.log((u0 - y0) / -y1) / w, y1 - y0

    def state(self, t: float) -> tuple[float, float, float, float]:
        """Crush [m], velocity [m/s], acceleration [m/s^2] and contact force [N] at time
        ``t`` [s] >= 0."""
        m = self.mass
        if t >= self.t_end:
            x = self.crush_at_separation - self.v_rebound * (t - self.t_end)
            return x, -self.v_rebound, 0.0, 0.0
        if t >= self.t_max:
            phase = self._w_unload * (t - self.t_max)
            # x = x_peak - depth (1 - cos), the 1 - cos as 2 sin^2 of the half angle
            x = self.x_peak - self._depth * 2.0 * math.sin(0.5 * phase) ** 2
            force = self.unloading_force * math.cos(phase)
            v = -self._w_unload * self._depth * math.sin(phase)
            return x, v, -force / m, force
        piece = self._pieces[max(bisect.bisect_right(self._starts, t) - 1, 0)]
        tau = t - piece.t
        s = piece.slope
        if s == 0.0:
            dx = piece.v * tau - 0.5 * piece.force / m * tau * tau
            v = piece.v - piece.force / m * tau
        else:
            w = math.sqrt(abs(s) / m)
            y0, u0 = piece.force / s, piece.v / w
            wt = w * tau
            if s > 0.0:
                y = y0 * math.cos(wt) + u0 * math.sin(wt)
                u = u0 * math.cos(wt) - y0 * math.sin(wt)
            else:
                y = y0 * math.cosh(wt) + u0 * math.sinh(wt)
                u = u0 * math.cosh(wt) + y0 * math.sinh(wt)
            dx, v = y - y0, w * u
        force = piece.force + s * dx
        return piece.x + dx, v, -force / m, force
