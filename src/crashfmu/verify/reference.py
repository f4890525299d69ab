"""Independent integrations of the equation of motion, to check the other two computations.

``integrate`` solves m x'' = m g + F_ext(t) - F_contact with scipy's ``solve_ivp`` (DOP853)
and event location at every change of contact phase. It writes the hysteretic contact law
out again on purpose, without the FMU's stepper: a check that shared the stepper's code
would only agree with itself.

``linear_phase_response`` integrates one linear phase (a spring about its origin under a
constant load) with python-control's state-space simulation, a third route to the same
numbers for the loading and unloading phases.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ..errors import InputError, IntegrationFailed
from ..model.parameters import CrashParameters

__all__ = ["REFERENCE_COLUMNS", "integrate", "linear_phase_response"]

REFERENCE_COLUMNS = ("time", "x", "v", "a", "crush", "F", "phase")
_FREE, _LOADING, _UNLOADING = 0, 1, 2


def integrate(params: CrashParameters, time: ArrayLike,
              f_ext: float | Callable[[float], float] = 0.0,
              rtol: float = 1e-12, breaks: ArrayLike = ()) -> np.ndarray:
    """Integrate the crash from first contact and sample it at ``time`` [s].

    Parameters
    ----------
    params : CrashParameters
        Includes gravity ``g`` [m/s^2] along the impact axis.
    time : array_like
        Increasing sample times [s], starting at 0.
    f_ext : float or callable
        External force [N] toward the barrier, constant or a function of time.
    rtol : float
        Relative tolerance of the integrator; the absolute tolerance is scaled from it
        by x_max and the impact speed.
    breaks : array_like
        Times [s] where ``f_ext`` jumps. The integration stops and restarts there, so
        that no integrator step straddles a discontinuity.

    Returns
    -------
    numpy structured array with the columns ``REFERENCE_COLUMNS``.
    """
    t_eval = np.asarray(time, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or t_eval[0] != 0 or np.any(np.diff(t_eval) <= 0):
        raise InputError("time must be one-dimensional, increasing and start at 0 s")
    force_ext = f_ext if callable(f_ext) else (lambda _t, f=float(f_ext): f)
    m, k, k_u, g = params.mass, params.k, params.k_unload, params.g
    set_ratio = 1.0 - params.e ** 2
    scale = np.array([params.x_max, params.speed])

    def spring(x: float, x_peak: float, phase: int) -> float:
        # Each phase's own linear law, not clamped at its boundary: the events end the
        # phase there, and a kink inside the right-hand side (seen at a re-contact that
        # DOP853's stages probed a hair outside) costs an order-8 method its accuracy.
        if phase == _LOADING:
            return k * x
        if phase == _UNLOADING:
            return k_u * (x - x_peak * set_ratio)
        return 0.0

    def contact(x: float, x_peak: float, phase: int) -> float:
        return max(spring(x, x_peak, phase), 0.0)

    out = np.zeros(t_eval.size, dtype=[(c, np.int32 if c == "phase" else np.float64)
                                        for c in REFERENCE_COLUMNS])
    out["time"] = t_eval
    t0, state, x_peak, phase = 0.0, np.array([0.0, params.speed]), 0.0, _LOADING
    t_stop = float(t_eval[-1])
    restarts = sorted(float(b) for b in np.atleast_1d(np.asarray(breaks, dtype=float))
                      if 0.0 < b < t_stop)
    done = 0  # samples written so far
    for _ in range(10_000):
        if t0 >= t_stop:
            break

        def rhs(t: float, y: np.ndarray, x_peak: float = x_peak, phase: int = phase
                ) -> list[float]:
            return [y[1], g + (force_ext(t) - spring(y[0], x_peak, phase)) / m]

        s = x_peak * set_ratio
        events: list[Callable[..., float]] = []
        targets: list[int] = []
        if phase == _LOADING:
            events.append(_event(1, 0.0, -1))  # velocity down through zero: the turn
            targets.append(_UNLOADING)
        elif phase == _UNLOADING:
            events.append(_event(0, x_peak, +1))  # back on the virgin curve
            targets.append(_LOADING)
            events.append(_event(0, s, -1))  # down to the permanent set: separation
            targets.append(_FREE)
        else:
            events.append(_event(0, s, +1))  # back at the structure: re-contact
            targets.append(_UNLOADING if x_peak > s else _LOADING)
        # Samples and event states come from DOP853's dense output, an order less
        # accurate than its steps. Over 150 random pushed and dropped crashes at rtol
        # 1e-12, steps of at most 0.05 rad of the phase's oscillation took the worst
        # error against the exact stepper from 3.3e-10 to 2.2e-13 of scale.
        w = params.omega if phase == _LOADING else params.omega_unload
        max_step = math.inf if phase == _FREE else 0.05 / w
        # A phase starts on the boundary it leaves (event function 0). solve_ivp takes
        # a zero at a step's start for a crossing when the step's end is already past
        # the next one, and would find that event again at t0: a short first step
        # leaves the boundary before any step can reach the next crossing.
        first_step = min(max_step, 1e-6 * params.x_max / params.speed)
        t_next = next((b for b in restarts if b > t0), t_stop)
        sol = solve_ivp(rhs, (t0, t_next), state, method="DOP853", rtol=rtol,
                        atol=rtol * scale, events=events, dense_output=True,
                        max_step=max_step, first_step=min(first_step, t_next - t0))
        if not sol.success:
            raise IntegrationFailed(f"solve_ivp failed at t = {t0:g} s: {sol.message}")
        t_end = float(sol.t[-1])
        # Samples in this segment; the event time itself belongs to the next phase.
        stop = int(np.searchsorted(t_eval, t_end, side="left" if sol.status == 1 else "right"))
        if stop > done:
            y = sol.sol(t_eval[done:stop])
            for i, ti in enumerate(t_eval[done:stop]):
                f_c = contact(y[0, i], x_peak if phase != _LOADING else max(x_peak, y[0, i]),
                              phase)
                out["F"][done + i] = f_c
                out["a"][done + i] = g + (force_ext(float(ti)) - f_c) / m
            out["x"][done:stop] = y[0]
            out["v"][done:stop] = y[1]
            out["phase"][done:stop] = phase
            out["crush"][done:stop] = y[0] if phase != _FREE else s
            done = stop
        if sol.status != 1:  # reached a break, or t_stop
            t0, state = t_next, np.array(sol.y[:, -1], dtype=float)
            if phase == _LOADING:
                x_peak = max(x_peak, float(state[0]))
            continue
        which = next(i for i, te in enumerate(sol.t_events) if te.size)
        t0 = float(sol.t_events[which][0])
        state = np.array(sol.y_events[which][0], dtype=float)
        if phase == _LOADING:
            state[1] = 0.0
            x_peak = max(x_peak, float(state[0]))
        phase = targets[which]
        if phase == _FREE:
            state[0] = s  # land exactly on the boundary the event found
    else:
        raise IntegrationFailed("more than 10000 phase changes: the reference gives up")
    if done < t_eval.size:
        raise IntegrationFailed(f"reference integration stopped at t = {t0:g} s")
    return out


def _event(index: int, level: float, direction: int) -> Callable[[float, np.ndarray], float]:
    """A terminal solve_ivp event: state component ``index`` crossing ``level``."""

    def event(_t: float, y: np.ndarray) -> float:
        return float(y[index] - level)

    event.terminal = True  # type: ignore[attr-defined]
    event.direction = direction  # type: ignore[attr-defined]
    return event


def linear_phase_response(mass: float, stiffness: float, origin: float, x0: float,
                          v0: float, time: ArrayLike, load: float = 0.0
                          ) -> tuple[np.ndarray, np.ndarray]:
    """x(t) [m] and v(t) [m/s] of m x'' = -stiffness (x - origin) + load, by python-control.

    The phase is a linear time-invariant system with state (x - origin, v); its response
    from (x0, v0) is simulated with ``control.forced_response`` at ``time`` (from 0).
    """
    import control  # python-control; imported here so that the module loads fast

    t = np.asarray(time, dtype=float)
    w2 = stiffness / mass
    system = control.ss([[0.0, 1.0], [-w2, 0.0]], [[0.0], [1.0 / mass]], np.eye(2),
                        np.zeros((2, 1)))
    response = control.forced_response(system, T=t, U=np.full(t.size, load),
                                       X0=[x0 - origin, v0])
    y = np.asarray(response.outputs)
    if not math.isfinite(float(np.sum(y))):
        raise IntegrationFailed("python-control returned a non-finite response")
    return y[0] + origin, y[1]
