"""The crash model's own dynamics: a hysteretic contact spring stepped exactly.

The mass obeys ``m x'' = m g + F_ext - F_contact`` (x toward the barrier, from first
contact). The contact law is the paper's bilinear spring (Luo et al. 2023, Eqs 4-8) made
hysteretic, so that any motion, not only one free impact, is defined:

* virgin loading, ``F = k x``, while the crush grows past the largest crush so far
  (``x_peak``);
* unloading and reloading along ``k' = k / e**2`` from that peak,
  ``F = k' (x - s)`` with the permanent set ``s = x_peak (1 - e**2)``;
* no force while ``x <= s`` (the mass has separated); it re-contacts when it comes back.

With the applied force ``f = m g + F_ext`` held constant over a communication step, each
phase is a linear oscillator (or free flight) with an exact solution. ``advance`` therefore
steps exactly and finds every phase change inside the step in closed form, so results do
not depend on the step size. Standard library only: this module is bundled into the FMU.
This module gives the linear law, its turn and the fast path of a step with no event;
the unloading branch, free flight, the phase changes and the atomic step are
``hysteresis.HystereticMass``'s, which LawCrash's fitted law shares.

Three numerical choices keep "exact" true at the edges (issue [events]):

* Every event is found from the state's distance to the boundary and its direction of
  motion (``_angle_to_crossing``), never from a phase-angle threshold. A state a hair
  inside a region and heading out takes its event a hair later; one heading in finds the
  next crossing a turn later. No state can skip the boundary it is about to cross.
* The unloading branch is written relative to ``x_peak`` with its depth
  ``x_peak e**2`` computed directly, so a small e does not cancel away the rebound.
* A step adds increments to x and v (``1 - cos`` as ``2 sin**2`` of the half angle),
  so millions of tiny steps add rounding at random, not a bias per step.
"""

from __future__ import annotations

import math
from typing import ClassVar

from .hysteresis import FREE, LOADING, PHASE_NAMES, UNLOADING, HystereticMass, _angle_to_crossing
from .parameters import CrashParameters

__all__ = [
    "FREE",
    "LOADING",
    "MAX_EVENTS_PER_STEP",
    "PHASE_NAMES",
    "UNLOADING",
    "CrashPulseModel",
]

#: A step with more phase changes than this is refused: it can only come from a force that
#: chatters the mass against the structure, and the caller should take smaller steps.
MAX_EVENTS_PER_STEP = 1000


class CrashPulseModel(HystereticMass):
    """State and exact time stepping of one mass against a crushable structure.

    Parameters
    ----------
    params : CrashParameters
        Mass, impact speed, maximum crush, restitution and gravity.

    The state and outputs (``time``, ``x``, ``v``, ``x_peak``, ``phase``, ``a``, ``F``,
    ``crush``) are ``HystereticMass``'s.
    """

    max_events: ClassVar[int] = MAX_EVENTS_PER_STEP

    def __init__(self, params: CrashParameters) -> None:
        self.params = params
        self.mass = params.mass
        self.k = params.k
        self.k_unload = params.k_unload
        self.omega = params.omega
        self.omega_unload = params.omega_unload
        # The unloading branch spans x_peak e^2; kept as e^2, never as 1 - e^2, which
        # loses e^2 entirely below e ~ 1e-8.
        self.e2 = params.e * params.e
        self.weight = params.mass * params.g
        # (h, sin(w h), 1 - cos(w h)) of the last step in each spring phase
        self._trig_loading = (math.nan, 0.0, 0.0)
        self._trig_unloading = (math.nan, 0.0, 0.0)
        self.reset()

    # ------------------------------------------------------------------ outputs
    def loading_force(self, x: float) -> float:
        """The virgin loading law k x [N]."""
        return self.k * x

    def depth(self) -> float:
        """The unloading branch's depth below ``x_peak``, x_peak e^2 [m] (so that the
        permanent set is x_peak (1 - e^2))."""
        return self.x_peak * self.e2

    def contact_force(self) -> float:
        """Contact force of the present state [N], >= 0."""
        if self.phase == LOADING:
            return self.k * self.x if self.x > 0.0 else 0.0
        if self.phase == UNLOADING:
            force = self.k_unload * ((self.x - self.x_peak) + self.x_peak * self.e2)
            return force if force > 0.0 else 0.0
        return 0.0

    # ------------------------------------------------------------------ stepping
    def _fast(self, h: float, f: float) -> bool:
        """Take the step at once if no phase change can fall inside it (the common case).

        Commits nothing and returns False when a boundary may be crossed; the exact path
        then finds the events. Over at most half a turn (w h <= pi) an oscillator moves
        monotonically while its velocity keeps its sign, so an end point inside the
        phase's region means the whole step stayed inside.
        """
        phase = self.phase
        x, v = self.x, self.v
        if phase == FREE:
            s = self.permanent_set()
            if not x < s:
                return False
            accel = f / self.mass
            v1 = v + accel * h
            x1 = x + h * (v + 0.5 * accel * h)
            # Highest point of the parabola over the step: an end, or its apex.
            top = x - v * v / (2.0 * accel) if v > 0.0 > v1 else (x1 if v1 >= 0.0 else x)
            if not (top < s and math.isfinite(x1 + v1)):
                return False
            self.x, self.v = x1, v1
            return True
        if phase == LOADING:
            if not v > 0.0:
                return False
            w, y0, cache = self.omega, x - f / self.k, self._trig_loading
        else:
            w = self.omega_unload
            y0 = (x - self.x_peak) + (self.x_peak * self.e2 - f / self.k_unload)
            cache = self._trig_unloading
        if cache[0] != h:  # the communication step is usually constant: reuse sin, 1 - cos
            if w * h > math.pi:
                return False
            cache = (h, math.sin(w * h), 2.0 * math.sin(0.5 * w * h) ** 2)
            if phase == LOADING:
                self._trig_loading = cache
            else:
                self._trig_unloading = cache
        _, sn, cm = cache
        u0 = v / w
        x1 = x + (u0 * sn - y0 * cm)
        v1 = v - w * (y0 * sn + u0 * cm)
        if phase == LOADING:
            if not (v1 > 0.0 and math.isfinite(x1)):
                return False
            self.x = self.x_peak = x1
        else:
            rebound = x1 - self.x_peak  # < 0 inside the branch, > -depth while in contact
            if not (v * v1 > 0.0 and -self.x_peak * self.e2 < rebound < 0.0):
                return False
            self.x = x1
        self.v = v1
        return True

    def _load(self, f: float, remaining: float) -> float:
        """Advance on the virgin spring to the end of the step or to the turn, where the
        velocity falls through 0 at x_peak (then unloading); return the time used
        (``remaining`` if it does not turn).

        Under the constant load ``f`` the spring is an oscillator about its equilibrium
        ``xe``. With ``y = x - xe`` and ``u = v / w``, the point (y, u) turns clockwise
        through the angle ``w t``.
        """
        x, v, x_peak = self.x, self.v, self.x_peak
        w = self.omega
        y0 = x - f / self.k
        u0 = v / w
        # The turn, in the frame (u, -y) that turns the same way: u reaches 0 moving
        # down, where y = +R. Every other exit from loading is ruled out by _settle.
        angle, _ = _angle_to_crossing(u0, -y0, -u0, 0.0, -1.0)
        used = angle / w
        if used >= remaining:
            wt = w * remaining
            sn, cm = math.sin(wt), 2.0 * math.sin(0.5 * wt) ** 2
            self.x = x + (u0 * sn - y0 * cm)
            self.v = v - w * (y0 * sn + u0 * cm)
            self.x_peak = max(x_peak, self.x)
            return remaining
        # Land exactly on the turn, so that unloading starts there.
        radius = math.hypot(y0, u0)
        # x_peak = xe + R, as an increment on x: R - y0 without cancelling when y0 > 0.
        self.x = self.x_peak = x + (u0 * u0 / (radius + y0) if y0 > 0.0 else radius - y0)
        self.v = 0.0
        self.phase = UNLOADING
        return used
