"""The belted-occupant system, with or without an airbag, as one ODE integrated by
solve_ivp: what nobody co-simulated.

The same equations as the FMUs (vehicle contact, belt, airbag, occupant), written out again
here on purpose, without the FMUs' code: a check that shared it would only agree with
itself. The vehicle's hysteretic contact (loading, unloading, free), the belt's modes (slack,
taut, load limiting), the pretensioner, the airbag's modes (out of contact, on its law, at
the vent force) and the ends of its fill each change the right-hand side; every change is
an event located by solve_ivp (DOP853), or a time the integration stops at, and each mode
integrates its own smooth law.

The airbag, with penetration ``p = x_o - x_v - gap`` and ``fill(t)`` rising linearly from
0 at its fire time to 1 a fill time later, pushes with ``fill (k p + c p')`` on its law and
``fill vent_force`` at the vents, and not at all out of contact (``p <= 0``) or when its law
would pull. The occupant takes the sum of belt and airbag; two way, so does the vehicle.

The belt's webbing (spring k and damper c in parallel) is in series with its load limiter.
In load limiting the tension is held at the limit, and the payout is a fifth state of the
ODE, ``payout' = d' - (limit - k s) / c`` with ``s = d - L0 - payout``; the limiter lets go
when ``k s + c d'`` falls back through the limit (``payout'`` through zero), and the payout
is then frozen. Without a damper (c = 0) the payout follows algebraically, ``payout = d -
L0 - limit / k``, and lets go when ``d'`` falls through zero.

The first time the belt pulls and the first time the airbag pushes are events too: the
record carries them as ``belt_engage_time`` and ``airbag_contact_time`` (-1 before), as the
FMUs output them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ..errors import InputError, IntegrationFailed
from ..model.airbag import AirbagParameters
from ..model.belt import BeltParameters
from ..model.occupant import OccupantParameters
from ..model.parameters import CrashParameters

#: The columns of the record, as the belted-occupant systems name them (their TOML's
#: ``[record]``), so that a co-simulation and this model compare column by column.
COLUMNS = ("time", "x_vehicle", "v_vehicle", "a_vehicle", "crush", "x_occupant",
           "v_occupant", "a_occupant", "belt_force", "excursion", "payout", "belt_engage_time")
#: The columns a run with an airbag records besides (the belt-and-airbag systems' names).
AIRBAG_COLUMNS = ("airbag_force", "penetration", "fill", "airbag_contact_time")

__all__ = ["AIRBAG_COLUMNS", "COLUMNS", "integrate_system"]

_FREE, _LOADING, _UNLOADING = 0, 1, 2
_SLACK, _TAUT, _LIMIT = "slack", "taut", "limit"
_OUT, _ON, _VENT = "out", "on", "vent"  # the airbag's modes


def integrate_system(vehicle: CrashParameters, occupant: OccupantParameters,
                     belt: BeltParameters, time: ArrayLike, *, two_way: bool,
                     airbag: AirbagParameters | None = None,
                     rtol: float = 1e-11) -> np.ndarray:
    """Integrate vehicle, belt, airbag (if given) and occupant together; sample at
    ``time`` [s] (from 0).

    ``two_way``: the restraints' forces also push the vehicle forward (its F_ext).
    Returns a record with the columns ``COLUMNS`` (and ``AIRBAG_COLUMNS`` with an airbag).
    """
    t_eval = np.asarray(time, dtype=float)
    if t_eval.ndim != 1 or t_eval[0] != 0 or np.any(np.diff(t_eval) <= 0):
        raise InputError("time must be one-dimensional, increasing and start at 0 s")
    mv, k, ku, g = vehicle.mass, vehicle.k, vehicle.k_unload, vehicle.g
    e2 = vehicle.e ** 2
    mo = occupant.mass
    kb, cb, limit = belt.stiffness, belt.damping, belt.load_limit
    columns = COLUMNS + (AIRBAG_COLUMNS if airbag is not None else ())
    out = np.zeros(t_eval.size, dtype=[(c, np.float64) for c in columns])
    out["time"] = t_eval
    bag = airbag if airbag is not None else AirbagParameters()
    has_bag = airbag is not None
    k_bag, c_bag, vent = bag.stiffness, bag.damping, bag.vent_force
    bag_law = _law(k_bag, c_bag, bag.gap)  # k p + c p', p = d - gap
    depth = _stretch(bag.gap)  # the penetration p

    def fill(t: float) -> float:
        share = (t - bag.fire_time) / bag.fill_time
        return min(1.0, max(0.0, share))

    # The discrete state: vehicle phase and peak crush, belt mode, payout, airbag mode.
    # The continuous state: x_v, v_v, x_o, v_o and the payout (moving only while limiting).
    y = np.array([0.0, vehicle.speed, 0.0, occupant.speed, 0.0])
    phase, x_peak, mode, payout, bag_mode = _LOADING, 0.0, _SLACK, 0.0, _OUT
    engaged: float | None = None  # the first time the belt pulls
    contact: float | None = None  # the first time the airbag pushes
    t0, t_stop, done = 0.0, float(t_eval[-1]), 0
    # Times the right-hand side changes at by the clock alone: the pretensioner fires, the
    # airbag starts and ends its fill.
    breaks = sorted({belt.fire_time} | ({bag.fire_time, bag.fire_time + bag.fill_time}
                                        if has_bag else set()))

    def free_length(t: float, p: float) -> float:
        return belt.slack - (belt.pretension if t >= belt.fire_time else 0.0) + p

    def spring(x: float, ph: int, xp: float) -> float:  # the phase's own smooth law
        if ph == _LOADING:
            return k * x
        if ph == _UNLOADING:
            return ku * (x - xp * (1.0 - e2))
        return 0.0

    for _ in range(100_000):
        if t0 >= t_stop:
            break
        fired = t0 >= belt.fire_time
        length0 = belt.slack - (belt.pretension if fired else 0.0)

        stretch = _stretch(length0 + payout)
        law = _law(kb, cb, length0 + payout)

        def tension(t: float, s: np.ndarray, md: str = mode, taut: Event = law) -> float:
            if md == _SLACK:
                return 0.0
            if md == _LIMIT:
                return limit
            return taut(t, s)

        def push(t: float, s: np.ndarray, md: str = bag_mode) -> float:
            if md == _OUT:
                return 0.0
            return fill(t) * (vent if md == _VENT else bag_law(t, s))

        def paying(t: float, s: np.ndarray, md: str = mode, l0: float = length0) -> float:
            """payout' [m/s]: the limiter yields at d' - (limit - k s) / c, else 0."""
            if md != _LIMIT or cb == 0.0:
                return 0.0
            return float((s[3] - s[1]) - (limit - kb * (s[2] - s[0] - l0 - s[4])) / cb)

        def rhs(t: float, s: np.ndarray, ph: int = phase, xp: float = x_peak,
                tension: Callable[..., float] = tension,
                push: Callable[..., float] = push,
                paying: Callable[..., float] = paying) -> list[float]:
            f = tension(t, s) + push(t, s)
            av = g + ((f if two_way else 0.0) - spring(s[0], ph, xp)) / mv
            return [s[1], av, s[3], -f / mo, paying(t, s)]

        s_set = x_peak * (1.0 - e2)
        found: list[tuple[Event, str]]
        if phase == _LOADING:
            found = [(_event(_component(1, 0.0), -1), "turn")]
        elif phase == _UNLOADING:
            found = [(_event(_component(0, x_peak), +1), "virgin"),
                     (_event(_component(0, s_set), -1), "separate")]
        else:
            found = [(_event(_component(0, s_set), +1), "contact")]
        if mode == _SLACK:
            # Taut once stretched and pulling, whichever comes last: both above zero.
            found.append((_event(_smaller(_scaled(stretch, kb), law), +1), "engage"))
        elif mode == _TAUT:
            found += [(_event(law, -1), "slacken"),
                      (_event(_shifted(law, -limit), +1), "limit")]
        elif cb == 0.0:
            found.append((_event(_limiter_rate(kb, cb, rhs), -1), "release"))
        else:  # yielding: k s + c d' (with s of the moving payout) back down to the limit
            found.append((_event(_yield_excess(kb, cb, length0, limit), -1), "release"))
        if has_bag:
            # In contact and pushing, whichever comes last: both above zero.
            in_bag = _smaller(_scaled(depth, max(k_bag, 1.0)), bag_law)
            if bag_mode == _OUT:
                found.append((_event(in_bag, +1), "meet"))
            elif bag_mode == _ON:
                found += [(_event(in_bag, -1), "leave"),
                          (_event(_shifted(bag_law, -vent), +1), "vent")]
            else:  # at the vents the law is above the vent force, so p > 0 too
                found.append((_event(_shifted(bag_law, -vent), -1), "unvent"))
        events = [event for event, _ in found]
        effects = [effect for _, effect in found]
        w = max(vehicle.omega / vehicle.e, math.sqrt(kb / mo),
                math.sqrt(k_bag / mo) if has_bag else 0.0)
        max_step = 0.05 / w  # dense output at the steps' accuracy (see reference.py)
        t_next = next((b for b in breaks if t0 < b < t_stop), t_stop)
        sol = solve_ivp(rhs, (t0, t_next), y, method="DOP853", rtol=rtol,
                        atol=rtol * np.array([vehicle.x_max, vehicle.speed,
                                              vehicle.x_max, vehicle.speed, vehicle.x_max]),
                        events=events, dense_output=True, max_step=max_step,
                        first_step=min(max_step, 1e-6 * vehicle.x_max / vehicle.speed,
                                       t_next - t0))
        if not sol.success:
            raise IntegrationFailed(f"solve_ivp failed at t = {t0:g} s: {sol.message}")
        t_end = float(sol.t[-1])
        stop = int(np.searchsorted(t_eval, t_end, side="left" if sol.status == 1 else "right"))
        if stop > done:
            ts = t_eval[done:stop]
            s = sol.sol(ts)
            for i, ti in enumerate(ts):
                si = s[:, i]
                f = max(tension(float(ti), si), 0.0)
                d2 = rhs(float(ti), si)
                if has_bag:
                    out["airbag_force"][done + i] = max(push(float(ti), si), 0.0)
                    out["penetration"][done + i] = si[2] - si[0] - bag.gap
                    out["fill"][done + i] = fill(float(ti))
                row = done + i
                out["x_vehicle"][row], out["v_vehicle"][row] = si[0], si[1]
                out["x_occupant"][row], out["v_occupant"][row] = si[2], si[3]
                out["a_vehicle"][row], out["a_occupant"][row] = d2[1], d2[3]
                out["crush"][row] = si[0] if phase != _FREE else s_set
                out["belt_force"][row] = f
                out["excursion"][row] = si[2] - si[0]
                out["payout"][row] = _payout(si, mode, payout, length0, belt)
            done = stop
        if sol.status != 1:  # reached a time of the clock (firing, fill), or the end
            t0, y = t_next, np.array(sol.y[:, -1])
            if phase == _LOADING:
                x_peak = max(x_peak, float(y[0]))
            if t0 == belt.fire_time:  # the airbag's times change none of the belt's modes
                payout = _payout(y, mode, payout, length0, belt)
                y[4] = payout
                mode = _after_fire(y, free_length(t0, payout), belt)
                if engaged is None and mode != _SLACK:  # pulled in by the pretensioner
                    engaged = t0
            if has_bag and t0 == bag.fire_time and contact is None and bag_mode != _OUT:
                contact = t0  # the occupant was in the bag's place when it fired
            continue
        which = next(i for i, te in enumerate(sol.t_events) if te.size)
        t0 = float(sol.t_events[which][0])
        y = np.array(sol.y_events[which][0], dtype=float)
        effect = effects[which]
        if effect == "turn":
            y[1] = 0.0
            x_peak = max(x_peak, float(y[0]))
            phase = _UNLOADING
        elif effect == "virgin":
            phase = _LOADING
        elif effect == "separate":
            y[0] = s_set
            phase = _FREE
        elif effect == "contact":
            phase = _UNLOADING if x_peak > s_set else _LOADING
        elif effect == "engage":
            mode = _TAUT
            if engaged is None:
                engaged = t0
        elif effect == "slacken":
            mode = _SLACK
        elif effect == "limit":
            mode = _LIMIT
        elif effect == "meet":  # met at speed, the law may start above the vent force
            bag_mode = _VENT if bag_law(t0, y) > vent else _ON
            if contact is None and t0 > bag.fire_time:
                contact = t0
        elif effect == "leave":
            bag_mode = _OUT
        elif effect == "vent":
            bag_mode = _VENT
        elif effect == "unvent":
            bag_mode = _ON
        else:  # release: the payout stays where the limiter left it
            payout = _payout(y, mode, payout, length0, belt)
            y[4] = payout
            mode = _TAUT
    else:
        raise IntegrationFailed("more than 100000 events: the monolithic reference gives up")
    if done < t_eval.size:
        raise IntegrationFailed(f"the monolithic integration stopped at t = {t0:g} s")
    for column, when in (("belt_engage_time", engaged), ("airbag_contact_time", contact)):
        if column in columns:
            out[column] = -1.0 if when is None else np.where(t_eval >= when, when, -1.0)
    return out


def _payout(s: np.ndarray, mode: str, payout: float, length0: float,
            belt: BeltParameters) -> float:
    """The payout [m] in state ``s``: the fifth state while yielding with a damper, the
    limiter's relation ``k s = limit`` without one, the frozen value otherwise."""
    if mode != _LIMIT:
        return payout
    if belt.damping > 0.0:
        return float(s[4])
    return float(s[2] - s[0] - length0 - belt.load_limit / belt.stiffness)


def _after_fire(y: np.ndarray, length: float, belt: BeltParameters) -> str:
    """The belt's mode once the pretensioner has shortened its free length to ``length``."""
    stretch = y[2] - y[0] - length
    law = belt.stiffness * stretch + belt.damping * (y[3] - y[1])
    if stretch <= 0.0 or law <= 0.0:
        return _SLACK
    if law > belt.load_limit:  # pays out at once what keeps it at the limit
        return _LIMIT
    return _TAUT


Event = Callable[[float, np.ndarray], float]


def _component(index: int, level: float) -> Event:
    """State component ``index`` (x_vehicle 0, v_vehicle 1, ...) minus ``level``."""
    return lambda _t, s: float(s[index] - level)


def _stretch(length: float) -> Event:
    """Excursion beyond the belt's free length [m]."""
    return lambda _t, s: float(s[2] - s[0] - length)


def _law(stiffness: float, damping: float, length: float) -> Event:
    """The taut belt's law [N], k (d - L) + c d'."""
    return lambda _t, s: float(stiffness * (s[2] - s[0] - length) + damping * (s[3] - s[1]))


def _scaled(f: Event, factor: float) -> Event:
    return lambda t, s: factor * f(t, s)


def _shifted(f: Event, offset: float) -> Event:
    return lambda t, s: f(t, s) + offset


def _smaller(f: Event, g: Event) -> Event:
    return lambda t, s: min(f(t, s), g(t, s))


def _limiter_rate(stiffness: float, damping: float,
                  rhs: Callable[[float, np.ndarray], list[float]]) -> Event:
    """k d' + c d'': the rate the law would grow at; the limiter lets go below zero."""
    def rate(t: float, s: np.ndarray) -> float:
        d2 = rhs(t, s)
        return float(stiffness * (s[3] - s[1]) + damping * (d2[3] - d2[1]))
    return rate


def _yield_excess(stiffness: float, damping: float, length0: float, limit: float) -> Event:
    """k s + c d' - limit [N] with the moving payout s[4]: c payout', zero at release."""
    return lambda _t, s: float(stiffness * (s[2] - s[0] - length0 - s[4])
                               + damping * (s[3] - s[1]) - limit)


def _event(function: Event, direction: int) -> Event:
    def event(t: float, s: np.ndarray) -> float:
        return function(t, s)

    event.terminal = True  # type: ignore[attr-defined]
    event.direction = direction  # type: ignore[attr-defined]
    return event
