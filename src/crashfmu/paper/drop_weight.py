"""The drop-weight variant: the same spring-mass impact with gravity along the impact axis.

Two solutions are kept side by side, because they differ (see docs/paper-notes.md):

* ``paper_drop_weight`` evaluates the paper's Eqs 11-12 as printed: the g = 0 solution with
  free-fall terms (g t, g t^2 / 2) added on, over the paper's window 0 <= t <= t_end. That
  superposition is not a solution of m x'' = -k x + m g: at t_m its velocity is g t_m,
  not zero.
* ``exact_drop_weight`` solves m x'' = -k x + m g through loading, m x'' = -k'(x - s) + m g
  through unloading, and free flight until the weight comes back to the structure (the
  paper's "secondary collision"), in closed form.

``compare_gravity_solutions`` reports how far apart the two are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.parameters import CrashParameters
from .closed_form import History

__all__ = [
    "ExactDropWeight",
    "GravityComparison",
    "compare_gravity_solutions",
    "exact_drop_weight",
    "paper_drop_weight",
]


def _times(time: ArrayLike) -> np.ndarray:
    t = np.asarray(time, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise InputError("time must be finite and >= 0 s (seconds since first contact)")
    return t


def paper_drop_weight(params: CrashParameters, time: ArrayLike) -> History:
    """The paper's Eqs 11-12 as printed (with ERRATA: w' > 0), NaN outside [0, t_end].

    ``params.g`` [m/s^2] is the gravity toward the structure; t_m and t_end are those of
    the g = 0 solution, as in the paper.
    """
    t = _times(time)
    v, g, m = params.speed, params.g, params.mass
    w, w_u = params.omega, params.omega_unload
    t_m, t_end = params.t_max, params.t_end
    loading = t <= t_m
    inside = t <= t_end
    tau = t - t_m
    acc = np.where(loading, -v * w * np.sin(w * t), -v * w * np.cos(w_u * tau)) + g
    vel = np.where(loading, v * np.cos(w * t), -(v * w / w_u) * np.sin(w_u * tau)) + g * t
    x = np.where(loading, (v / w) * np.sin(w * t),
                 (v * w / w_u ** 2) * (np.cos(w_u * tau) - 1.0) + v / w) + 0.5 * g * t * t
    nan = np.nan
    acc, vel, x = (np.where(inside, s, nan) for s in (acc, vel, x))
    force = m * (g - acc)
    phase = np.where(loading, 1, np.where(inside, 2, 0)).astype(np.int8)
    return History(t, acc, vel, x, x.copy(), force, phase)


@dataclass(frozen=True)
class ExactDropWeight:
    """Key events of the exact solution with gravity (all times since first contact)."""

    t_turn: float        #: end of loading, velocity zero [s]
    x_peak: float        #: largest crush [m]
    permanent_set: float  #: crush left after unloading, x_peak (1 - e^2) [m]
    t_separation: float  #: the weight leaves the structure [s] (inf if it never does)
    v_separation: float  #: velocity at separation [m/s] (negative: upward)
    t_second_contact: float  #: it comes back to the structure [s] (inf if never)


def _exact_events(params: CrashParameters) -> ExactDropWeight:
    v, g, e = params.speed, params.g, params.e
    w, w_u = params.omega, params.omega_unload
    y0, u0 = -g / w ** 2, v / w  # loading oscillator about x = g / w^2
    t_turn = math.atan2(u0, y0) / w
    x_peak = g / w ** 2 + math.hypot(y0, u0)
    s = x_peak * (1.0 - e * e)
    amplitude = x_peak - (s + g / w_u ** 2)  # unloading oscillator about s + g / w'^2
    cos_sep = (-g / w_u ** 2) / amplitude if amplitude > 0 else -2.0
    if -1.0 <= cos_sep <= 1.0:
        t_sep = t_turn + math.acos(cos_sep) / w_u
        v_sep = -w_u * math.sqrt(max(amplitude ** 2 - (g / w_u ** 2) ** 2, 0.0))
        t_back = t_sep + (-2.0 * v_sep / g if g > 0 else math.inf)
    else:  # gravity holds it on the structure: it never separates
        t_sep, v_sep, t_back = math.inf, 0.0, math.inf
    return ExactDropWeight(t_turn, x_peak, s, t_sep, v_sep, t_back)


def exact_drop_weight(params: CrashParameters,
                      time: ArrayLike) -> tuple[History, ExactDropWeight]:
    """Exact solution with gravity, from first contact until the second contact.

    Returns the history (NaN after the second contact, which this closed form does not
    follow; the FMU's stepper does) and the key events.
    """
    t = _times(time)
    ev = _exact_events(params)
    v, g, m = params.speed, params.g, params.mass
    w, w_u = params.omega, params.omega_unload
    y0, u0 = -g / w ** 2, v / w
    amplitude = ev.x_peak - (ev.permanent_set + g / w_u ** 2)
    loading = t <= ev.t_turn
    unloading = ~loading & (t <= ev.t_separation)
    valid = t <= ev.t_second_contact
    wt = w * t
    tau = w_u * (t - ev.t_turn)
    tf = t - ev.t_separation
    x = np.where(loading, g / w ** 2 + y0 * np.cos(wt) + u0 * np.sin(wt),
                 np.where(unloading, ev.permanent_set + g / w_u ** 2 + amplitude * np.cos(tau),
                          ev.permanent_set + ev.v_separation * tf + 0.5 * g * tf * tf))
    vel = np.where(loading, w * (u0 * np.cos(wt) - y0 * np.sin(wt)),
                   np.where(unloading, -w_u * amplitude * np.sin(tau),
                            ev.v_separation + g * tf))
    acc = np.where(loading, -(w ** 2) * (x - g / w ** 2),
                   np.where(unloading, -(w_u ** 2) * (x - ev.permanent_set - g / w_u ** 2),
                            g))
    crush = np.where(loading | unloading, x, ev.permanent_set)
    acc, vel, x, crush = (np.where(valid, s, np.nan) for s in (acc, vel, x, crush))
    force = m * (g - acc)
    phase = np.where(loading, 1, np.where(unloading, 2, 0)).astype(np.int8)
    return History(t, acc, vel, x, crush, force, phase), ev


@dataclass(frozen=True)
class GravityComparison:
    """How far the paper's Eqs 11-12 are from the exact solution with gravity."""

    peak_crush_paper: float   #: x at the paper's t_m [m]
    peak_crush_exact: float   #: largest crush of the exact solution [m]
    t_turn_paper: float       #: the paper's t_m = pi / (2 w) [s]
    t_turn_exact: float       #: when the exact velocity is zero [s]
    velocity_at_t_turn_paper: float  #: the printed velocity at its own t_m (g t_m) [m/s]
    max_abs_dx: float         #: max |x_paper - x_exact| over [0, t_end] [m]
    max_abs_dv: float         #: max |v_paper - v_exact| over [0, t_end] [m/s]


def compare_gravity_solutions(params: CrashParameters, samples: int = 2001) -> GravityComparison:
    """Evaluate both solutions over the paper's window [0, t_end] and report the gaps."""
    t = np.linspace(0.0, params.t_end, samples)
    paper = paper_drop_weight(params, t)
    exact, ev = exact_drop_weight(params, t)
    x_at_tm = paper_drop_weight(params, [params.t_max]).x[0]
    v_at_tm = paper_drop_weight(params, [params.t_max]).v[0]
    return GravityComparison(
        peak_crush_paper=float(x_at_tm), peak_crush_exact=ev.x_peak,
        t_turn_paper=params.t_max, t_turn_exact=ev.t_turn,
        velocity_at_t_turn_paper=float(v_at_tm),
        max_abs_dx=float(np.nanmax(np.abs(paper.x - exact.x))),
        max_abs_dv=float(np.nanmax(np.abs(paper.v - exact.v))),
    )
