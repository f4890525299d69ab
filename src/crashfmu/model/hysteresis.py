"""What the two vehicles that are stepped exactly share (CrashPulse, ``dynamics``, and
LawCrash, ``law_crash``): one mass against a structure that loads along a law of its own,
unloads and reloads along a straight line of stiffness ``k_unload`` below its largest crush
``x_peak``, and lets go at its permanent set. Standard library only: bundled into the FMUs.

The mass obeys ``m x'' = m g + F_ext - F`` with ``f = m g + F_ext`` held over a
communication step. A subclass gives the loading law and its stepping (``loading_force``,
``_load``), the unloading line's depth below ``x_peak`` (``depth``) and the contact force
of its state; this class steps the unloading line, free flight and the phase changes
between them, and makes each step atomic. The unloading line is the same oscillator for
both vehicles, so its events are found here once, from the state's distance to each
boundary (``_angle_to_crossing``).
"""

from __future__ import annotations

import math
from typing import ClassVar, Protocol

from .errors import InputError
from .spec import check_finite

__all__ = ["FREE", "LOADING", "PHASE_NAMES", "UNLOADING", "HystereticMass"]

FREE, LOADING, UNLOADING = 0, 1, 2
PHASE_NAMES = {FREE: "free (separated)", LOADING: "loading",
               UNLOADING: "unloading / reloading"}

_TWO_PI = 2.0 * math.pi


class _Impact(Protocol):
    """What the stepping reads of a vehicle's parameters."""

    @property
    def speed(self) -> float:
        """The impact speed [m/s]."""
        ...


class HystereticMass:
    """State and exact stepping of one mass against a hysteretic structure (the shared
    part; see the module). A subclass sets ``params`` (with ``speed``), ``mass``,
    ``k_unload``, ``omega_unload`` = sqrt(k_unload / mass) and ``weight`` = m g before
    calling ``reset``.

    Attributes
    ----------
    time : float
        Time since first contact [s].
    x, v : float
        Displacement from first contact [m] and velocity [m/s], both toward the barrier.
    x_peak : float
        Largest crush so far [m]; the unloading line starts there.
    phase : int
        ``FREE``, ``LOADING`` or ``UNLOADING`` (unloading or reloading).
    a, F, crush : float
        Acceleration [m/s^2], contact force [N] and structural deformation [m] at ``time``,
        for the applied force of the last step.
    """

    #: A step with more events than this is refused: only a force that chatters the mass
    #: against the structure makes so many, and smaller steps pass.
    max_events: ClassVar[int]
    #: What the refusal of too many events counts.
    events_counted: ClassVar[str] = "contact phase changes"

    params: _Impact
    mass: float
    k_unload: float
    omega_unload: float
    weight: float

    def reset(self) -> None:
        """Go back to first contact: x = 0, v = impact speed, nothing crushed yet."""
        self.time = 0.0
        self.x = 0.0
        self.v = self.params.speed
        self.x_peak = 0.0
        self.phase = LOADING
        self.f_ext = 0.0
        self.update_outputs()

    # ------------------------------------------------------------------ the laws
    def loading_force(self, x: float) -> float:
        """The loading law at the crush ``x`` [N]."""
        raise NotImplementedError

    def depth(self) -> float:
        """How far below ``x_peak`` the unloading line reaches zero force [m]."""
        raise NotImplementedError

    def contact_force(self) -> float:
        """Contact force of the present state [N], >= 0."""
        raise NotImplementedError

    def permanent_set(self) -> float:
        """The crush the structure keeps once unloaded from ``x_peak`` [m]."""
        return self.x_peak - self.depth()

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
            for a step that is not a finite number > 0, a non-finite force, a state driven
            beyond floating-point range, and more than ``max_events`` events (phase
            changes, and a fitted law's piece ends) in one step.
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

    def _fast(self, h: float, f: float) -> bool:
        """Take the whole step at once where no event can fall inside it, committing
        nothing and returning False otherwise (here: always the exact path)."""
        return False

    def _exact(self, h: float, f: float) -> None:
        """The step through every event in it, each located in closed form."""
        remaining = h
        for _ in range(self.max_events):
            self._settle(f)
            if self.phase == LOADING:
                used = self._load(f, remaining)
            elif self.phase == UNLOADING:
                used = self._unload(f, remaining)
            else:
                used = self._fly(f, remaining)
            remaining -= used
            if remaining <= 0.0:
                return
        raise InputError(
            f"more than {self.max_events} {self.events_counted} within one step "
            f"of {h:g} s at t = {self.time:g} s: take smaller communication steps")

    def _settle(self, f: float) -> None:
        """Put the phase in line with where the mass is and where it is heading.

        After an event, or after the applied force changed, the mass can sit exactly on a
        boundary; the direction of motion (or, at rest, of the net force) decides the side.
        """
        for _ in range(3):
            x, v = self.x, self.v
            if self.phase == LOADING:
                if v < 0.0 or (v == 0.0 and f <= self.loading_force(x)):
                    self.x_peak = max(self.x_peak, x)
                    self.phase = UNLOADING
                    continue
            elif self.phase == UNLOADING:
                if x >= self.x_peak and (v > 0.0 or (v == 0.0 and f > self.loading_force(x))):
                    self.phase = LOADING
                    continue
                if ((x - self.x_peak) + self.depth() <= 0.0
                        and (v < 0.0 or (v == 0.0 and f <= 0.0))):
                    self.phase = FREE
                    continue
            else:
                s = self.permanent_set()
                if x >= s and (v > 0.0 or (v == 0.0 and f > 0.0)):
                    self.phase = UNLOADING if self.x_peak > s else LOADING
                    continue
            return

    def _load(self, f: float, remaining: float) -> float:
        """Advance on the loading law to the end of the step or its next event; return the
        time used (``remaining`` if no event)."""
        raise NotImplementedError

    def _unload(self, f: float, remaining: float) -> float:
        """Advance on the unloading line to the end of the step, separation (y down
        through the permanent set, then free flight) or back onto the loading law (up
        through x_peak); return the time used (``remaining`` if no event).

        Under the constant load ``f`` the line is an oscillator about its equilibrium.
        With ``y`` the offset from it and ``u = v / w``, the point (y, u) turns clockwise
        through the angle ``w t``.
        """
        x, v, x_peak = self.x, self.v, self.x_peak
        w = self.omega_unload
        depth = self.depth()      # x_peak minus the permanent set, without cancelling
        rebound = x - x_peak      # <= 0 on the line; exact near x_peak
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
            return remaining
        # Land exactly on the event's boundary, so that the next phase starts there.
        if event == FREE:
            self.x = x_peak - depth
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
