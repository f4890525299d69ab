"""The stepper's events (crashfmu.model.dynamics) a hair after a communication point.

A host's communication point can land within rounding of a phase change: at t_end / n,
at the end of a bisection that brackets the separation, or by chance. Each test here puts
one there and checks the motion that follows against a computation that shares no code
with the stepper: the closed form (one free impact) or solve_ivp with event location
(constant or jumping force, gravity). Every check is scaled to x_max and the impact speed
and held to the FMU's contract, 1e-9; the old stepper missed these events by 25-60 % of
the rebound speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from crashfmu import CrashParameters, CrashPulseModel, Inversion
from crashfmu.fmu import simulate_crashpulse
from crashfmu.fmu.host import FmuInstance
from crashfmu.model.dynamics import FREE, LOADING, UNLOADING
from crashfmu.model.hysteresis import _angle_to_crossing
from crashfmu.verify.reference import integrate

VEHICLE = CrashParameters()  # the FMU's defaults: the paper's vehicle
OUT = ("x", "v", "a", "crush", "F", "phase")
CONTRACT = 1e-9  # the FMU's accuracy contract, of x_max, impact speed and peak values


def scaled_errors(params: CrashParameters, got: Any,
                  want: dict[str, np.ndarray] | np.ndarray) -> dict[str, float]:
    """Largest error of x, v and F, each over its scale (x_max, speed, peak force)."""
    scales = {"x": params.x_max, "v": params.speed, "F": params.peak_force}
    return {name: float(np.max(np.abs(np.asarray(got[name]) - np.asarray(want[name]))))
            / scale for name, scale in scales.items()}


# ---------------------------------------------------------------- the crossing finder
@settings(max_examples=300, deadline=None)
@given(y0=st.floats(-1.0, 1.0), u0=st.floats(-1.0, 1.0), target=st.floats(-1.2, 1.2),
       direction=st.sampled_from([1.0, -1.0]))
def test_crossing_angle_is_the_first_crossing_in_that_direction(
        y0: float, u0: float, target: float, direction: float) -> None:
    # Against brute force: the turning point sampled at 2 pi / 200,000 and every sign
    # change of y - target with u of the right sign.
    phi, root = _angle_to_crossing(y0, u0, target - y0, target, direction)
    if u0 * direction > 0.0 and (target - y0) * direction <= 0.0:
        # On the level or already past it, moving on: it crosses now. (The stepper's
        # _settle moves such a state on first; only rounding could leave one here.)
        assert phi == 0.0 or math.isinf(phi)
        return
    if abs(math.hypot(y0, u0) - abs(target)) < 1e-9:
        return  # grazing: whether it crosses is a matter of rounding, either way is right
    grid = np.linspace(0.0, 2.0 * math.pi, 200_001)
    y = y0 * np.cos(grid) + u0 * np.sin(grid)
    u = u0 * np.cos(grid) - y0 * np.sin(grid)
    above = y > target
    crossings = [i for i in np.flatnonzero(above[1:] != above[:-1])
                 if np.sign(u[i]) == direction]
    if not crossings:
        assert math.isinf(phi)
        return
    assert phi == pytest.approx(grid[crossings[0]], abs=4e-5)  # the grid's spacing, 3e-5
    # At phi the point is on the level, moving at |u| = root (to rounding).
    assert y0 * math.cos(phi) + u0 * math.sin(phi) == pytest.approx(target, abs=1e-12)
    assert abs(u0 * math.cos(phi) - y0 * math.sin(phi)) == pytest.approx(root, abs=1e-9)


# ---------------------------------------------------------------- defect 1, through fmpy
@pytest.mark.parametrize("offset", [-1e-15, -1e-14, -3e-13, 1e-15])
def test_separation_right_after_a_communication_point(any_crashpulse: Path,
                                                      offset: float) -> None:
    # The reproduction: doStep(0, t_end - 1e-15), then doStep(., 1e-3). The old
    # stepper ran the whole second step on the unloading spring in tension (v = -2.1597
    # instead of -2.18073 m/s).
    t1 = VEHICLE.t_end + offset
    with FmuInstance(any_crashpulse, "hair") as fmu:
        fmu.initialize()
        fmu.step(t1)
        fmu.step(1e-3)
        got = fmu.get(*OUT)
    want = Inversion.from_parameters(VEHICLE).history([t1 + 1e-3])
    assert got["phase"] == FREE
    assert abs(got["v"] - VEHICLE.v_rebound) / VEHICLE.speed < CONTRACT
    assert abs(got["crush"] - VEHICLE.C) / VEHICLE.x_max < CONTRACT
    assert abs(got["x"] - float(want.x[0])) / VEHICLE.x_max < CONTRACT
    assert got["F"] == 0.0


@pytest.mark.parametrize(("event", "n_max"), [("t_end", 200), ("t_max", 200)])
def test_communication_points_at_fractions_of_the_event_time(
        any_crashpulse: Path, event: str, n_max: int) -> None:
    # A host that places its points at the FMU's own t_end / n (or t_max / n) puts one
    # within rounding of the event for a third to a half of all n.
    inv = Inversion.from_parameters(VEHICLE)
    worst = 0.0
    with FmuInstance(any_crashpulse, "fractions") as fmu:
        for n in range(1, n_max + 1):
            fmu.reset()
            fmu.initialize()
            h = getattr(VEHICLE, event) / n
            steps = n + math.ceil(0.02 / h)  # on, 20 ms past the event
            rows = []
            for _ in range(steps):
                fmu.step(h)
                rows.append(fmu.get(*OUT))
            got = {name: np.array([r[name] for r in rows]) for name in OUT}
            want = inv.history(h * np.arange(1, steps + 1))
            errors = scaled_errors(VEHICLE, got, {"x": want.x, "v": want.v, "F": want.F})
            worst = max(worst, *errors.values())
            assert max(errors.values()) < CONTRACT, (n, errors)
    assert worst < CONTRACT


def test_simulate_fmu_with_output_interval_at_a_tenth_of_t_end(any_crashpulse: Path) -> None:
    # fmpy's own driver at t_end / 10: the old stepper gave v = -0.876 m/s at the end.
    r = simulate_crashpulse(any_crashpulse, VEHICLE, stop_time=0.12, step=VEHICLE.t_end / 10)
    want = Inversion.from_parameters(VEHICLE).history(r["time"])
    errors = scaled_errors(VEHICLE, r, {"x": want.x, "v": want.v, "F": want.F})
    assert max(errors.values()) < CONTRACT, errors


# ---------------------------------------------------------------- an event-locating master
def _locate_events(fmu: FmuInstance, h: float, stop: float, tolerance: float
                   ) -> tuple[list[float], list[dict[str, float]]]:
    """Step by h; whenever the phase changes within a step, go back (get/setFMUstate) and
    bisect the step until the change is bracketed to ``tolerance`` seconds, then carry on
    from the point just before it, as event-locating masters do: the next step of h
    crosses the event."""
    times, rows = [], []
    located = False
    while fmu.time < stop - 1e-12:
        before = fmu.get_state()
        phase = fmu.get("phase")["phase"]
        fmu.step(h)
        if fmu.get("phase")["phase"] != phase and not located:
            lo, hi = 0.0, h
            while hi - lo > tolerance:
                mid = 0.5 * (lo + hi)
                fmu.set_state(before)
                fmu.step(mid)
                if fmu.get("phase")["phase"] == phase:
                    lo = mid
                else:
                    hi = mid
            fmu.set_state(before)
            if lo > 0.0:
                fmu.step(lo)  # the last point before the event
            located = True
        else:
            located = False
        times.append(fmu.time)
        rows.append(fmu.get(*OUT))
    return times, rows


@pytest.mark.slow
def test_master_that_bisects_each_event_with_fmu_state(any_crashpulse: Path) -> None:
    # Bisection to 1e-15 s leaves the master a hair before the turn and before the
    # separation; it then steps on at h. The old stepper went wrong in 38 of 40 runs.
    inv = Inversion.from_parameters(VEHICLE)
    for j in range(40):
        h = 1e-3 * (1.0 + j / 40.0)
        with FmuInstance(any_crashpulse, "bisecting") as fmu:
            fmu.initialize()
            times, rows = _locate_events(fmu, h, 0.12, 1e-15)
        got = {name: np.array([r[name] for r in rows]) for name in OUT}
        assert np.count_nonzero(np.diff(got["phase"])) == 2  # the turn, the separation
        want = inv.history(np.array(times))
        errors = scaled_errors(VEHICLE, got, {"x": want.x, "v": want.v, "F": want.F})
        assert max(errors.values()) < CONTRACT, (h, errors)


def test_master_that_bisects_the_bounces_of_a_drop_weight(any_crashpulse: Path) -> None:
    # Gravity brings the weight back again and again: re-contact and separation, each
    # bracketed to 1e-15 s; checked against solve_ivp.
    params = CrashParameters.from_rebound(16.8, 6.46, 0.07, 1.3, g=9.8)
    with FmuInstance(any_crashpulse, "bisecting-drop") as fmu:
        fmu.initialize(mass=params.mass, speed=params.speed, x_max=params.x_max,
                       e=params.e, g=params.g)
        assert fmu.get("g")["g"] == params.g  # the binding took
        times, rows = _locate_events(fmu, 2e-3, 0.8, 1e-15)
    got = {name: np.array([r[name] for r in rows]) for name in OUT}
    assert np.count_nonzero(np.diff(got["phase"])) >= 6  # three hits or more
    ref = integrate(params, np.concatenate([[0.0], times]))[1:]
    errors = scaled_errors(params, got, ref)
    assert max(errors.values()) < CONTRACT, errors


# ---------------------------------------------------------------- defect 2, through fmpy
def _reload_time(params: CrashParameters, t_push: float, push: float) -> float:
    """When the vehicle, free after its impact and pushed back toward the barrier by a
    constant force from t_push on, reaches its peak crush again (closed form)."""
    m, e = params.mass, params.e
    t_end, c, v_sep = params.t_end, params.C, params.v_rebound
    x0 = c + v_sep * (t_push - t_end)  # flying away since t_end
    a = push / m
    # Free flight back to the permanent set C: x0 + v_sep t + a t^2 / 2 = C.
    v_contact = math.sqrt(v_sep ** 2 + 2.0 * a * (c - x0))
    t_contact = (v_contact - v_sep) / a
    # Then along k' about its shifted equilibrium, y = x - (C + push / k'), up to x_max.
    w = params.omega_unload
    y0, u0 = -push / params.k_unload, v_contact / w
    y_peak = params.x_max * e ** 2 - push / params.k_unload
    radius, alpha = math.hypot(y0, u0), math.atan2(u0, y0)  # y = R cos(w t - alpha)
    assert y_peak < radius, "the push is too weak to reach the peak crush again"
    return t_push + t_contact + (alpha - math.acos(y_peak / radius)) / w


@pytest.mark.parametrize("before", [1e-16, 1e-15, 1e-13])
def test_reloading_onto_the_virgin_curve_right_after_a_communication_point(
        any_crashpulse: Path, before: float) -> None:
    # The reproduction: default vehicle, 1 ms steps, F_ext = 2e5 N from 0.09 s,
    # one communication point a hair before x reaches the peak crush again. The old
    # stepper stayed on k' past it (20 ms later v = -3.098 instead of -0.573 m/s).
    push, t_push, h = 2e5, 0.09, 1e-3
    t_reload = _reload_time(VEHICLE, t_push, push)
    times, rows = [], []
    with FmuInstance(any_crashpulse, "reload") as fmu:
        fmu.initialize()
        for _ in range(90):
            fmu.step(h)
        t_switch = fmu.time  # the time the push starts, as the steps added up
        fmu.set(F_ext=push)
        while fmu.time + h < t_reload - before:
            fmu.step(h)
        fmu.step(t_reload - before - fmu.time)
        for _ in range(21):
            times.append(fmu.time)
            rows.append(fmu.get(*OUT))
            fmu.step(h)
    got = {name: np.array([r[name] for r in rows]) for name in OUT}
    ref = integrate(VEHICLE, np.concatenate([[0.0], times]),
                    f_ext=lambda t: push if t >= t_switch else 0.0, breaks=[t_switch])[1:]
    assert np.max(ref["x"]) > VEHICLE.x_max * 1.02  # it does crush further than before
    assert LOADING in got["phase"]  # back on the virgin curve, then a new turn
    errors = scaled_errors(VEHICLE, got, ref)
    assert max(errors.values()) < CONTRACT, errors


# ---------------------------------------------------------------- every event, anywhere
KINDS = {"turn": (LOADING, UNLOADING), "separation": (UNLOADING, FREE),
         "re-contact": (FREE, UNLOADING), "reload": (UNLOADING, LOADING)}


class Scenario:
    """A crash under a force that is constant, or jumps once (at ``t_push``)."""

    def __init__(self, params: CrashParameters, f_before: float, f_after: float,
                 t_push: float) -> None:
        self.params, self.f_before, self.f_after, self.t_push = (
            params, f_before, f_after, t_push)

    def force(self, t: float) -> float:
        return self.f_after if t >= self.t_push else self.f_before

    def run(self, steps: list[float]) -> tuple[CrashPulseModel, float]:
        """The stepper after these steps (each step starts a new F_ext, as a host does)."""
        model, t = CrashPulseModel(self.params), 0.0
        for h in steps:
            model.advance(h, self.force(t))
            t += h
        return model, t

    def to(self, t: float) -> list[float]:
        """The fewest steps that reach t and start one at t_push."""
        if t <= self.t_push:
            return [t]
        return [self.t_push, t - self.t_push]

    def event_time(self, kind: str, t_stop: float) -> float:
        """The first event of this kind: bracketed by steps of t_end / 400 (a contact
        lasts longer than that), then bisected to 1 ulp by runs from the start."""
        old, new = KINDS[kind]
        dt = self.params.t_end / 400.0
        model, t, phase = CrashPulseModel(self.params), 0.0, LOADING
        for h in [*self.to(min(self.t_push, dt)), *[dt] * math.ceil(t_stop / dt)]:
            model.advance(h, self.force(t))
            t += h
            if phase == old and model.phase == new:
                lo, hi = t - h, t
                break
            phase = model.phase
        else:
            raise AssertionError(f"no {kind} before {t_stop} s")
        while hi - lo > math.ulp(hi):
            mid = 0.5 * (lo + hi)
            if self.run(self.to(mid))[0].phase == old:
                lo = mid
            else:
                hi = mid
        return hi


@st.composite
def scenarios(draw: Callable[..., Any], kind: str) -> Scenario:
    params = CrashParameters(
        mass=draw(st.floats(1.0, 3000.0)), speed=draw(st.floats(1.0, 30.0)),
        x_max=draw(st.floats(0.01, 1.0)), e=draw(st.floats(0.05, 1.0)),
        g=draw(st.sampled_from([0.0, 9.81, -9.81])))
    peak, weight = params.peak_force, params.mass * params.g
    # The load m g + F_ext as a share of the peak force decides what can happen: below
    # +-0.4 the mass still separates, above 0 it comes back, above 1 a push after the
    # impact drives it onto the virgin curve again.
    low, high = {"turn": (-0.4, 0.4), "separation": (-0.4, 0.4),
                 "re-contact": (0.02, 0.4), "reload": (-0.4, 0.4)}[kind]
    if draw(st.booleans()):  # gravity alone, where it lies in range
        f_ext = 0.0
        assume(low <= weight / peak <= high)
    else:
        f_ext = draw(st.floats(low, high)) * peak - weight
    if kind != "reload":
        return Scenario(params, f_ext, f_ext, math.inf)
    push = draw(st.floats(1.05, 3.0)) * peak - weight
    # The push starts during unloading or free flight, after the turn.
    t_turn = Scenario(params, f_ext, f_ext, math.inf).event_time("turn", 3.0 * params.t_max)
    return Scenario(params, f_ext, push, t_turn * draw(st.floats(1.01, 1.6)))


def _check_hair_after(kind: str, scenario: Scenario, k: int, n_before: int,
                      after: float) -> float:
    params = scenario.params
    window = 3.0 * params.t_end
    if kind == "re-contact":  # flying off at about e v0 against the constant load
        load = scenario.f_before + params.mass * params.g
        window += 4.0 * params.e * params.speed * params.mass / load
    t_event = scenario.event_time(kind, window)
    t1 = t_event + k * math.ulp(t_event)
    # Reach t1 in n_before equal steps (after the push's start, for a reload), then go on.
    head = [] if scenario.t_push == math.inf else [scenario.t_push]
    start = head[0] if head else 0.0
    assert t1 > start
    steps = head + [(t1 - start) / n_before] * n_before
    h2 = after * params.t_end
    steps += [h2] * 3
    model = CrashPulseModel(params)
    t, times, rows = 0.0, [], []
    for h in steps:
        model.advance(h, scenario.force(t))
        t += h
        times.append(t)
        rows.append({name: getattr(model, name) for name in OUT})
    got = {name: np.array([r[name] for r in rows[-4:]]) for name in OUT}
    ref = integrate(params, np.concatenate([[0.0], times]), f_ext=scenario.force,
                    breaks=[] if scenario.t_push == math.inf else [scenario.t_push])
    errors = scaled_errors(params, got, ref[-4:])
    # solve_ivp at rtol 1e-12 agrees with the stepper to ~1e-12 of scale on such runs.
    assert max(errors.values()) < CONTRACT, (kind, k, errors)
    return max(errors.values())


_HAIR = st.one_of(st.integers(-10, 10), st.integers(-10_000, 10_000))
_SETTINGS = settings(max_examples=25, deadline=None,
                     suppress_health_check=[HealthCheck.too_slow,
                                            HealthCheck.filter_too_much])


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_communication_point_within_ulps_of_any_event(kind: str) -> None:
    @_SETTINGS
    @given(scenario=scenarios(kind), k=_HAIR, n_before=st.sampled_from([1, 7, 40]),
           after=st.floats(1e-3, 0.5))
    def check(scenario: Scenario, k: int, n_before: int, after: float) -> None:
        _check_hair_after(kind, scenario, k, n_before, after)

    check()


# ---------------------------------------------------------------- defects 3 and 4
@pytest.mark.parametrize("e", [1e-4, 1e-6, 1e-8, 1e-9, 1e-12, 1e-50, 1e-100])
def test_a_small_restitution_keeps_its_rebound(e: float) -> None:
    # The unloading branch is x_max e^2 deep; as x_max - x_max (1 - e^2) it cancelled
    # (rebound 75 % off at e = 1e-8, none below 3e-9). The rebound speed is e v0 to a
    # few roundings: 1e-12 relative leaves a margin of ~1000 ulp.
    params = CrashParameters(e=e)
    for steps in ([0.1], [1e-4] * 1000):
        model = CrashPulseModel(params)
        for h in steps:
            model.advance(h)
        assert model.phase == FREE
        assert model.v == pytest.approx(params.v_rebound, rel=1e-12, abs=0.0)
        assert model.crush == pytest.approx(params.C, rel=1e-15, abs=0.0)
        want = Inversion.from_parameters(params).history([sum(steps)])
        assert abs(model.x - float(want.x[0])) / params.x_max < CONTRACT


@pytest.mark.slow
def test_tiny_steps_do_not_drift() -> None:
    # 4.2 million steps of 2e-8 s through loading, unloading and into free flight. The
    # old stepper gained ~4e-17 x_max a spring step (1.7e-10 at 1e-8 s steps). Adding
    # increments leaves rounding that grows like sqrt(n) ulp in the spring phases, ~1e-13
    # here: 1e-12 of x_max would still catch a bias of 2.5e-19 x_max a step. In free
    # flight the increment v h is the same every step, so each addition can round the
    # same way: up to half an ulp of x a step, the bound docs/fmu.md states.
    inv = Inversion.from_parameters(VEHICLE)
    model = CrashPulseModel(VEHICLE)
    h, per_check = 2e-8, 200_000
    n = free_steps = 0
    while n * h < VEHICLE.t_end:
        for _ in range(per_check):
            model.advance(h)
            free_steps += model.phase == FREE
        n += per_check
        want = inv.history([n * h])
        bound = 1e-12 + free_steps * 0.5 * math.ulp(VEHICLE.C) / VEHICLE.x_max
        assert abs(model.x - float(want.x[0])) / VEHICLE.x_max < bound, (n, free_steps)
        assert abs(model.v - float(want.v[0])) / VEHICLE.speed < 1e-12, n
    assert model.phase == FREE
    assert free_steps > 10_000  # the bound above was put to the test
