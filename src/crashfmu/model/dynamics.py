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
"""

from __future__ import annotations

import math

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
# A crossing less than this phase angle [rad] ahead is the boundary the mass is leaving
# right now (the state sits on it after the previous event), not a new one.
_LEAVING = 1e-12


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
        self.set_ratio = 1.0 - params.e * params.e
        self.weight = params.mass * params.g
        # (h, cos(w h), sin(w h)) of the last step in each spring phase
        self._trig_loading = (math.nan, 1.0, 0.0)
        self._trig_unloading = (math.nan, 1.0, 0.0)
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
    def contact_force(self) -> float:
        """Contact force of the present state [N], >= 0."""
        if self.phase == LOADING:
            return self.k * self.x if self.x > 0.0 else 0.0
        if self.phase == UNLOADING:
            force = self.k_unload * (self.x - self.x_peak * self.set_ratio)
            return force if force > 0.0 else 0.0
        return 0.0

    def update_outputs(self) -> None:
        """Recompute ``F``, ``a`` and ``crush`` from the state (after a state change)."""
        force = self.F = self.contact_force()
        self.a = (self.weight + self.f_ext - force) / self.mass
        self.crush = self.x if self.phase != FREE else self.x_peak * self.set_ratio

    # ------------------------------------------------------------------ stepping
    def advance(self, h: float, f_ext: float = 0.0) -> None:
        """Step the state exactly by ``h`` seconds with ``F_ext`` held at ``f_ext``.

        The step is atomic: if it raises, the state is what it was before the call.

        Raises
        ------
        ValueError
            for a step that is not a positive finite number, or a non-finite force.
        RuntimeError
            when more than ``MAX_EVENTS_PER_STEP`` phase changes fall into one step.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        if not math.isfinite(f_ext):
            check_finite("F_ext", f_ext, "N")
        f = self.weight + f_ext
        if self._fast(h, f):
            self.f_ext = f_ext
            self.time += h
            self.update_outputs()
            return
        # A failed step leaves the state as it was: nothing computed so far is lost.
        start = self.x, self.v, self.x_peak, self.phase, self.f_ext
        self.f_ext = f_ext
        remaining = h
        try:
            for _ in range(MAX_EVENTS_PER_STEP):
                self._settle(f)
                if self.phase == LOADING:
                    used = self._oscillate(self.k, 0.0, self.omega, f, remaining)
                elif self.phase == UNLOADING:
                    used = self._oscillate(self.k_unload, self.x_peak * self.set_ratio,
                                           self.omega_unload, f, remaining)
                else:
                    used = self._fly(f, remaining)
                remaining -= used
                if remaining <= 0.0:
                    break
            else:
                raise RuntimeError(
                    f"more than {MAX_EVENTS_PER_STEP} contact phase changes within one step "
                    f"of {h:g} s at t = {self.time:g} s: take smaller communication steps")
            if not math.isfinite(self.x + self.v):
                raise ValueError(
                    f"F_ext = {f_ext!r} N over a step of {h:g} s drives the state beyond "
                    f"floating-point range; the model cannot represent it")
        except BaseException:
            self.x, self.v, self.x_peak, self.phase, self.f_ext = start
            raise
        self.time += h
        self.update_outputs()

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
            s = self.x_peak * self.set_ratio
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
            w, xe, cache = self.omega, f / self.k, self._trig_loading
        else:
            w = self.omega_unload
            xe = self.x_peak * self.set_ratio + f / self.k_unload
            cache = self._trig_unloading
        if cache[0] != h:  # the communication step is usually constant: reuse cos, sin
            if w * h > math.pi:
                return False
            cache = (h, math.cos(w * h), math.sin(w * h))
            if phase == LOADING:
                self._trig_loading = cache
            else:
                self._trig_unloading = cache
        _, c, s_ = cache
        y0 = x - xe
        u0 = v / w
        v1 = w * (u0 * c - y0 * s_)
        x1 = xe + y0 * c + u0 * s_
        if phase == LOADING:
            if not (v1 > 0.0 and math.isfinite(x1)):
                return False
            self.x = self.x_peak = x1
        else:
            if not (v * v1 > 0.0 and self.x_peak * self.set_ratio < x1 < self.x_peak):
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
                s = self.x_peak * self.set_ratio
                if x >= self.x_peak and (v > 0.0 or (v == 0.0 and f > self.k * x)):
                    self.phase = LOADING
                    continue
                if x <= s and (v < 0.0 or (v == 0.0 and f <= 0.0)):
                    self.phase = FREE
                    continue
            else:
                s = self.x_peak * self.set_ratio
                if x >= s and (v > 0.0 or (v == 0.0 and f > 0.0)):
                    self.phase = UNLOADING if self.x_peak > s else LOADING
                    continue
            return

    def _oscillate(self, stiffness: float, origin: float, w: float, f: float,
                   remaining: float) -> float:
        """Advance exactly in a spring phase to the end of the step or to its next event;
        return the time used (``remaining`` if no event).

        The spring ``F = stiffness (x - origin)`` with the constant load ``f`` is an
        oscillator about ``xe = origin + f / stiffness``: ``y = x - xe`` turns as
        ``y = R cos(theta)``, ``v = -R w sin(theta)``, ``theta = theta0 + w t``.
        """
        xe = origin + f / stiffness
        y0 = self.x - xe
        u0 = self.v / w
        wt = w * remaining
        loading = self.phase == LOADING
        radius = math.hypot(y0, u0)
        theta0 = math.atan2(-u0, y0)
        if loading:
            # The only way out of virgin loading is to turn (v = 0, theta = 0 mod 2 pi).
            ahead = (-theta0) % _TWO_PI
            event_y, event = radius, UNLOADING
        else:
            ahead = math.inf
            event_y, event = 0.0, FREE
            if radius > 0.0:
                # Back onto the virgin curve at x_peak, moving in (theta = -acos).
                cos_hi = (self.x_peak - xe) / radius
                if cos_hi <= 1.0:
                    ahead = _angle_to(-math.acos(max(cos_hi, -1.0)), theta0)
                    event_y, event = self.x_peak - xe, LOADING
                # Down to the permanent set, moving out (theta = +acos): separation.
                y_lo = self.x_peak * self.set_ratio - xe
                cos_lo = y_lo / radius
                if cos_lo >= -1.0:
                    ahead_lo = _angle_to(math.acos(min(cos_lo, 1.0)), theta0)
                    if ahead_lo < ahead:
                        ahead, event_y, event = ahead_lo, y_lo, FREE

        used = ahead / w
        if used >= remaining:
            c, s = math.cos(wt), math.sin(wt)
            self.x = xe + y0 * c + u0 * s
            self.v = w * (u0 * c - y0 * s)
            if loading:
                self.x_peak = max(self.x_peak, self.x)
            return remaining
        # Land exactly on the event, so that the next phase starts on its boundary.
        theta = theta0 + ahead
        self.x = xe + event_y
        self.v = 0.0 if event == UNLOADING else -radius * w * math.sin(theta)
        if loading:
            self.x_peak = self.x
        self.phase = event
        return used

    def _fly(self, f: float, remaining: float) -> float:
        """Advance in free flight; return the time used (``remaining`` if no re-contact)."""
        accel = f / self.mass
        s = self.x_peak * self.set_ratio
        gap = self.x - s  # <= 0 while free
        v = self.v
        disc = v * v - 2.0 * accel * gap
        used = math.inf
        if v > 0.0 and disc >= 0.0:
            used = -2.0 * gap / (v + math.sqrt(disc))  # root form without cancellation
        elif v <= 0.0 and accel > 0.0:
            used = (math.sqrt(disc) - v) / accel
        if used >= remaining:
            self.x += remaining * (v + 0.5 * accel * remaining)
            self.v = v + accel * remaining
            return remaining
        self.x = s
        self.v = math.sqrt(disc)
        self.phase = UNLOADING if self.x_peak > s else LOADING
        return used


def _angle_to(target: float, theta0: float) -> float:
    """Phase angle from ``theta0`` forward to the next ``target`` (mod 2 pi), in (0, 2 pi]."""
    ahead = (target - theta0) % _TWO_PI
    return ahead + _TWO_PI if ahead < _LEAVING else ahead
