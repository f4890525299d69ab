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

from .errors import InputError
from .parameters import CrashParameters, check_finite

__all__ = [
    "FREE",
    "LOADING",
    "MAX_EVENTS_PER_STEP",
    "PHASE_NAMES",
    "UNLOADING",
    "CrashPulseModel",
]

FREE, LOADING, UNLOADING = 0, 1, 2
PHASE_NAMES = {FREE: "free (separated)", LOADING: "loading",
               UNLOADING: "unloading / reloading"}

#: A step with more phase changes than this is refused: it can only come from a force that
#: chatters the mass against the structure, and the caller should take smaller steps.
MAX_EVENTS_PER_STEP = 1000

_TWO_PI = 2.0 * math.pi


class CrashPulseModel:
    """State and exact time stepping of one mass against a crushable structure.

    Parameters
    ----------
    params : CrashParameters
        Mass, impact speed, maximum crush, restitution and gravity.

    Attributes
    ----------
    time : float
        Time since first contact [s].
    x, v : float
        Displacement from first contact [m] and velocity [m/s], both toward the barrier.
    x_peak : float
        Largest crush so far [m]; the unloading branch starts there.
    phase : int
        ``FREE``, ``LOADING`` or ``UNLOADING`` (unloading or reloading).
    a, F, crush : float
        Acceleration [m/s^2], contact force [N] and structural deformation [m] at ``time``,
        for the applied force of the last step.
    """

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

    def reset(self) -> None:
        """Go back to first contact: x = 0, v = impact speed, nothing crushed yet."""
        self.time = 0.0
        self.x = 0.0
        self.v = self.params.speed
        self.x_peak = 0.0
        self.phase = LOADING
        self.f_ext = 0.0
        self.update_outputs()

    # ------------------------------------------------------------------ outputs
    def permanent_set(self) -> float:
        """Crush the structure keeps once unloaded from ``x_peak``: x_peak (1 - e^2) [m]."""
        return self.x_peak - self.x_peak * self.e2

    def contact_force(self) -> float:
        """Contact force of the present state [N], >= 0."""
        if self.phase == LOADING:
            return self.k * self.x if self.x > 0.0 else 0.0
        if self.phase == UNLOADING:
            force = self.k_unload * ((self.x - self.x_peak) + self.x_peak * self.e2)
            return force if force > 0.0 else 0.0
        return 0.0

    def update_outputs(self) -> None:
        """Recompute ``F``, ``a`` and ``crush`` from the state (after a state change)."""
        force = self.F = self.contact_force()
        self.a = (self.weight + self.f_ext - force) / self.mass
        self.crush = self.x if self.phase != FREE else self.permanent_set()

    # ------------------------------------------------------------------ stepping
    def advance(self, h: float, f_ext: float = 0.0) -> None:
        """Step the state exactly by ``h`` seconds with ``F_ext`` held at ``f_ext``.

        The step is atomic: if it raises, the state is what it was before the call.

        Raises
        ------
        InputError (a ValueError)
            for a step that is not a positive finite number, or a non-finite force, and
            when more than ``MAX_EVENTS_PER_STEP`` phase changes fall into one step (a
            step too long for the contact: smaller steps pass).
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise InputError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        if not math.isfinite(f_ext):
            check_finite("F_ext", f_ext, "N")
        f = self.weight + f_ext
        # A failed step leaves the state as it was: nothing computed so far is lost.
        start = self.x, self.v, self.x_peak, self.phase, self.f_ext
        if not self._fast(h, f):
            self.f_ext = f_ext
            try:
                self._exact(h, f)
            except BaseException:
                self.x, self.v, self.x_peak, self.phase, self.f_ext = start
                raise
        self.f_ext = f_ext
        self.update_outputs()
        if not math.isfinite(self.x + self.v + self.a + self.F):
            # The state may still be finite while its force is not (k x past 1e308).
            self.x, self.v, self.x_peak, self.phase, self.f_ext = start
            self.update_outputs()
            raise InputError(
                f"F_ext = {f_ext!r} N over a step of {h:g} s drives the state beyond "
                f"floating-point range; the model cannot represent it")
        self.time += h

    def _exact(self, h: float, f: float) -> None:
        """The step through every phase change in it, each located in closed form."""
        remaining = h
        for _ in range(MAX_EVENTS_PER_STEP):
            self._settle(f)
            remaining -= (self._fly(f, remaining) if self.phase == FREE
                          else self._oscillate(f, remaining))
            if remaining <= 0.0:
                return
        raise InputError(
            f"more than {MAX_EVENTS_PER_STEP} contact phase changes within one step "
            f"of {h:g} s at t = {self.time:g} s: take smaller communication steps")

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

    def _settle(self, f: float) -> None:
        """Put the phase in line with where the mass is and where it is heading.

        After an event, or after the applied force changed, the mass can sit exactly on a
        boundary; the direction of motion (or, at rest, of the net force) decides the side.
        """
        for _ in range(3):
            x, v = self.x, self.v
            if self.phase == LOADING:
                if v < 0.0 or (v == 0.0 and f <= self.k * x):
                    self.x_peak = max(self.x_peak, x)
                    self.phase = UNLOADING
                    continue
            elif self.phase == UNLOADING:
                if x >= self.x_peak and (v > 0.0 or (v == 0.0 and f > self.k * x)):
                    self.phase = LOADING
                    continue
                if ((x - self.x_peak) + self.x_peak * self.e2 <= 0.0
                        and (v < 0.0 or (v == 0.0 and f <= 0.0))):
                    self.phase = FREE
                    continue
            else:
                s = self.permanent_set()
                if x >= s and (v > 0.0 or (v == 0.0 and f > 0.0)):
                    self.phase = UNLOADING if self.x_peak > s else LOADING
                    continue
            return

    def _oscillate(self, f: float, remaining: float) -> float:
        """Advance exactly in a spring phase to the end of the step or to its next event;
        return the time used (``remaining`` if no event).

        A spring phase under the constant load ``f`` is an oscillator about its
        equilibrium ``xe``. With ``y = x - xe`` and ``u = v / w``, the point (y, u) turns
        clockwise through the angle ``w t``. Its events:

        * loading: the turn, where u falls through 0 (x_peak is reached, then unloading);
        * unloading: separation, y down through the permanent set (then free flight), or
          back onto the virgin curve, y up through x_peak (then loading again).
        """
        x, v, x_peak = self.x, self.v, self.x_peak
        if self.phase == LOADING:
            w = self.omega
            y0 = x - f / self.k
            u0 = v / w
            # The turn, in the frame (u, -y) that turns the same way: u reaches 0 moving
            # down, where y = +R. Every other exit from loading is ruled out by _settle.
            angle, _ = _angle_to_crossing(u0, -y0, -u0, 0.0, -1.0)
            event = UNLOADING
        else:
            w = self.omega_unload
            depth = x_peak * self.e2  # x_peak minus the permanent set, without cancelling
            rebound = x - x_peak      # <= 0 on the branch; exact near x_peak
            load = f / self.k_unload  # the equilibrium's offset above the permanent set
            y0 = rebound + (depth - load)
            u0 = v / w
            angle, root = _angle_to_crossing(y0, u0, -(rebound + depth), -load, -1.0)
            event = FREE
            back, root_back = _angle_to_crossing(y0, u0, -rebound, depth - load, 1.0)
            if back < angle:
                angle, root, event = back, root_back, LOADING

        used = angle / w
        if used >= remaining:
            wt = w * remaining
            sn, cm = math.sin(wt), 2.0 * math.sin(0.5 * wt) ** 2
            self.x = x + (u0 * sn - y0 * cm)
            self.v = v - w * (y0 * sn + u0 * cm)
            if self.phase == LOADING:
                self.x_peak = max(x_peak, self.x)
            return remaining
        # Land exactly on the event's boundary, so that the next phase starts there.
        if event == UNLOADING:
            radius = math.hypot(y0, u0)
            # x_peak = xe + R, as an increment on x: R - y0 without cancelling when y0 > 0.
            self.x = self.x_peak = x + (u0 * u0 / (radius + y0) if y0 > 0.0 else radius - y0)
            self.v = 0.0
        elif event == FREE:
            self.x = self.permanent_set()
            self.v = -w * root
        else:
            self.x = x_peak
            self.v = w * root
        self.phase = event
        return used

    def _fly(self, f: float, remaining: float) -> float:
        """Advance in free flight; return the time used (``remaining`` if no re-contact)."""
        accel = f / self.mass
        s = self.permanent_set()
        gap = s - self.x  # >= 0 while free
        v = self.v
        disc = v * v + 2.0 * accel * gap
        used = math.inf
        if v > 0.0 and disc >= 0.0:  # heading for the structure: the near root, no
            used = 2.0 * gap / (v + math.sqrt(disc))  # cancellation, >= 0 for gap >= 0
        elif v <= 0.0 and accel > 0.0:  # moving away, and pulled back
            used = (math.sqrt(max(disc, 0.0)) - v) / accel
        if used >= remaining:
            self.x += remaining * (v + 0.5 * accel * remaining)
            self.v = v + accel * remaining
            return remaining
        self.x = s
        self.v = math.sqrt(max(disc, 0.0))
        self.phase = UNLOADING if self.x_peak > s else LOADING
        return max(used, 0.0)


def _angle_to_crossing(y0: float, u0: float, gap: float, target: float,
                       direction: float) -> tuple[float, float]:
    """How far an oscillator turns before it crosses a level in a given direction.

    The point ``(y, u)`` starts at ``(y0, u0)`` and turns clockwise through ``phi``:
    ``y = y0 cos(phi) + u0 sin(phi)``, ``u = u0 cos(phi) - y0 sin(phi)``. Returns
    ``(phi, root)`` for the first ``phi`` in [0, 2 pi) where ``y = target`` with ``u``
    of the sign of ``direction`` (+1 or -1); there ``|u| = root``. ``phi`` is inf when
    the level is never crossed (the circle misses it or only touches it).

    ``gap = target - y0`` is passed in, taken by the caller straight from the state, so
    that a state a hair from the boundary gets a hair of angle.
    """
    # Work in units of the state's size: a restitution of 1e-100 makes the unloading
    # branch 1e-200 m deep, whose square would underflow to 0.
    scale = max(abs(y0), abs(u0))
    if not scale > 0.0:
        return math.inf, 0.0
    y0, u0, gap, target = y0 / scale, u0 / scale, gap / scale, target / scale
    # u^2 at the crossing: R^2 - target^2, written with the gap so as not to cancel.
    d = u0 * u0 - gap * (target + y0)
    if not d > 0.0:
        return math.inf, 0.0
    root = math.sqrt(d)
    signed = root if direction > 0.0 else -root
    if u0 * direction > 0.0:
        # Heading for the crossing: tan(phi / 2) = gap / (u0 + u) has no cancellation,
        # and its sign is the gap's, >= 0 inside the region; a state already past the
        # boundary (only rounding puts one there) crosses now.
        t = gap / (u0 + signed)
        return (2.0 * math.atan(t) if t > 0.0 else 0.0), root * scale
    # Heading away: the crossing is on the far side, tan(phi / 2) = (u0 - u) / (target + y0).
    phi = 2.0 * math.atan2(u0 - signed, target + y0)
    return (phi + _TWO_PI if phi < 0.0 else phi), root * scale
