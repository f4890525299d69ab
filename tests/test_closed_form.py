"""The paper's closed form: worked examples, analytic truths, and an independent integration.

Worked-example values are the corrected ones (docs/paper-notes.md lists the paper's
misprints); each assertion names the misprint it must not be "fixed" back to.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crashfmu import CrashParameters, Inversion
from crashfmu.verify.reference import integrate, linear_phase_response

KMH = 1 / 3.6
VEHICLE = {"mass": 1500.0, "speed": 50 * KMH, "x_max": 0.636, "rebound_speed": 2.18}
BUMPER = {"mass": 1500.0, "speed": 1.11, "x_max": 11.6e-3, "rebound_speed": 0.387}


def test_vehicle_example_matches_corrected_values() -> None:
    inv = Inversion.from_rebound(**VEHICLE)
    # Values as printed to the paper's precision, with its slips corrected:
    # x_max is 0.636 m (printed "0.636 mm"); w' is +139.13 rad/s (printed -139.15, sign
    # and rounding); t_m is 71.93 ms (printed "0.072 s").
    assert float(inv.omega) == pytest.approx(21.838, abs=5e-4)
    assert float(inv.omega_unload) == pytest.approx(139.13, abs=5e-3)
    assert float(inv.t_max) * 1e3 == pytest.approx(71.93, abs=5e-3)
    assert float(inv.t_end) * 1e3 == pytest.approx(83.22, abs=5e-3)
    assert float(inv.C) == pytest.approx(0.6203, abs=5e-5)
    assert float(inv.e) == pytest.approx(0.1570, abs=5e-5)
    assert float(inv.k) == pytest.approx(715.3e3, abs=50.0)
    assert float(inv.k_unload) == pytest.approx(29.04e6, abs=5e3)
    assert float(inv.peak_deceleration) == pytest.approx(303.3, abs=0.05)
    assert float(inv.peak_deceleration) / 9.80665 == pytest.approx(30.9, abs=0.05)
    assert float(inv.v_rebound) == pytest.approx(-2.18, abs=1e-12)


def test_bumper_example_matches_corrected_values() -> None:
    inv = Inversion.from_rebound(**BUMPER)
    assert float(inv.omega) == pytest.approx(95.69, abs=5e-3)
    # Printed -274.707 rad/s mixed v = 4/3.6 and v = 1.11; with 1.11 throughout: 274.46.
    assert float(inv.omega_unload) == pytest.approx(274.46, abs=5e-3)
    assert float(inv.t_max) * 1e3 == pytest.approx(16.42, abs=5e-3)  # printed "0.016 s"
    assert float(inv.e) == pytest.approx(0.3486, abs=5e-5)
    assert float(inv.C) * 1e3 == pytest.approx(10.19, abs=5e-3)


def test_energy_and_impulse_of_vehicle_example() -> None:
    inv = Inversion.from_rebound(**VEHICLE)
    m, v, vr = VEHICLE["mass"], VEHICLE["speed"], VEHICLE["rebound_speed"]
    assert float(inv.energy) == pytest.approx(0.5 * m * v * v, rel=1e-15)
    # Eq 3: E_D = E - m v'^2 / 2 = E (1 - e^2).
    assert float(inv.energy_lost) == pytest.approx(0.5 * m * (v * v - vr * vr), rel=1e-12)
    # Eq 1 and Eq 9: P = m (v' - v) with v' signed (-2.18 m/s).
    assert float(inv.impulse) == pytest.approx(m * (-vr - v), rel=1e-12)


@st.composite
def crashes(draw: st.DrawFn) -> Inversion:
    return Inversion(mass=draw(st.floats(1.0, 5000.0)), speed=draw(st.floats(0.5, 40.0)),
                     x_max=draw(st.floats(0.005, 1.5)), e=draw(st.floats(0.02, 1.0)))


@settings(max_examples=60, deadline=None)
@given(crashes())
def test_analytic_truths(inv: Inversion) -> None:
    t_m, t_end = float(inv.t_max), float(inv.t_end)
    at = inv.history(np.array([t_m, t_end]))
    # Crush reaches x_max at t_m with v = 0, and the mass leaves at -e v.
    assert at.x[0] == pytest.approx(float(inv.x_max), rel=1e-12)
    assert at.v[0] == pytest.approx(0.0, abs=1e-12 * float(inv.speed))
    assert at.v[1] == pytest.approx(float(inv.v_rebound), rel=1e-9)
    assert at.x[1] == pytest.approx(float(inv.C), rel=1e-9, abs=1e-15)
    # Force is continuous at t_m: k x_max on loading = k' (x_max - C) on unloading,
    # checked both in closed form and in the histories a hair either side of t_m.
    assert float(inv.k * inv.x_max) == pytest.approx(
        float(inv.k_unload * (inv.x_max - inv.C)), rel=1e-12)
    side = inv.history(np.array([t_m * (1 - 1e-9), t_m * (1 + 1e-9)]))
    assert side.F[0] == pytest.approx(side.F[1], rel=1e-6)
    # Energy is conserved during loading: m v^2/2 + k x^2/2 = m v0^2/2.
    t = np.linspace(0.0, t_m, 101)
    h = inv.history(t)
    total = 0.5 * inv.mass * h.v ** 2 + 0.5 * inv.k * h.x ** 2
    np.testing.assert_allclose(total, float(inv.energy), rtol=1e-12)
    # Impulse: the time integral of the contact force is m (v - v') in magnitude.
    # Simpson's rule on 4001 points per phase has an error far below 1e-8 relative.
    from scipy.integrate import simpson

    t_load = np.linspace(0.0, t_m, 4001)
    t_unload = np.linspace(t_m, t_end, 4001)
    impulse = simpson(inv.history(t_load).F, x=t_load) + simpson(
        inv.history(t_unload).F, x=t_unload)
    assert -impulse == pytest.approx(float(inv.impulse), rel=1e-8)


def test_many_cases_in_one_call() -> None:
    rng = np.random.default_rng(7)
    cases = 1000
    inv = Inversion(mass=rng.uniform(800, 2500, cases), speed=rng.uniform(5, 20, cases),
                    x_max=rng.uniform(0.3, 0.9, cases), e=rng.uniform(0.05, 0.5, cases))
    t = np.linspace(0.0, 0.2, 50)
    h = inv.history(t)
    assert h.a.shape == (cases, 50)
    # Each row equals that case evaluated on its own.
    for i in (0, 499, 999):
        one = Inversion(inv.mass[i], inv.speed[i], inv.x_max[i], inv.e[i]).history(t)
        np.testing.assert_array_equal(h.x[i], one.x)
        np.testing.assert_array_equal(h.a[i], one.a)


@pytest.mark.parametrize("case", [VEHICLE, BUMPER], ids=["vehicle", "bumper"])
def test_agrees_with_solve_ivp(case: dict[str, float]) -> None:
    inv = Inversion.from_rebound(**case)
    params = CrashParameters.from_rebound(**case)
    t = np.linspace(0.0, 1.5 * float(inv.t_end), 3001)
    ref = integrate(params, t, rtol=1e-12)
    h = inv.history(t)
    # DOP853 at rtol 1e-12 with event location; 1e-9 of each signal's scale leaves room
    # for the accumulated integration error (seen: ~1e-11) and nothing for a wrong formula.
    assert np.max(np.abs(ref["x"] - h.x)) / case["x_max"] < 1e-9
    assert np.max(np.abs(ref["v"] - h.v)) / case["speed"] < 1e-9
    assert np.max(np.abs(ref["a"] - h.a)) / float(inv.peak_deceleration) < 1e-9
    # Phases agree except on a sample that falls on t_m or t_end itself, where which
    # side it is counted on is a convention (this grid has one exactly at t_end).
    boundary = np.minimum(np.abs(t - float(inv.t_max)), np.abs(t - float(inv.t_end)))
    away = boundary > 1e-9 * float(inv.t_end)
    np.testing.assert_array_equal(ref["phase"][away], h.phase[away])


def test_linear_phases_agree_with_python_control() -> None:
    inv = Inversion.from_rebound(**VEHICLE)
    m = VEHICLE["mass"]
    t = np.linspace(0.0, float(inv.t_max), 400)
    x, v = linear_phase_response(m, float(inv.k), 0.0, 0.0, VEHICLE["speed"], t)
    h = inv.history(t)
    # control.forced_response uses the matrix exponential of the LTI system: exact up to
    # rounding, so 1e-12 of the scale.
    assert np.max(np.abs(x - h.x)) < 1e-12 * VEHICLE["x_max"]
    assert np.max(np.abs(v - h.v)) < 1e-12 * VEHICLE["speed"]
    tau = np.linspace(0.0, float(inv.t_end - inv.t_max), 400)
    x, v = linear_phase_response(m, float(inv.k_unload), float(inv.C),
                                 VEHICLE["x_max"], 0.0, tau)
    h = inv.history(float(inv.t_max) + tau)
    assert np.max(np.abs(x - h.x)) < 1e-12 * VEHICLE["x_max"]
    assert np.max(np.abs(v - h.v)) < 1e-11 * VEHICLE["speed"]


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [({"mass": 0}, "mass"), ({"speed": -1}, "speed"), ({"x_max": 0.0}, "x_max"),
     ({"e": 0.0}, "e"), ({"e": 1.01}, "e"), ({"mass": math.nan}, "mass"),
     ({"speed": math.inf}, "speed")])
def test_bad_parameters_are_refused_by_name(kwargs: dict[str, float], named: str) -> None:
    values = {"mass": 1500.0, "speed": 13.89, "x_max": 0.636, "e": 0.157, **kwargs}
    with pytest.raises(ValueError, match=rf"^{named} = .* must be a finite number in"):
        Inversion(**values)
    with pytest.raises(ValueError, match=rf"^{named} = "):
        CrashParameters(**values)


def test_bad_element_in_an_array_is_located() -> None:
    with pytest.raises(ValueError, match=r"e = 1\.5 is not allowed.*\(element 2\)"):
        Inversion(1500.0, 10.0, 0.5, [0.1, 0.2, 1.5])


@pytest.mark.parametrize("rebound", [13.89, 20.0, 0.0, -2.18, math.nan])
def test_rebound_speed_must_be_below_impact_speed(rebound: float) -> None:
    with pytest.raises(ValueError, match=r"rebound_speed = .* below the impact speed"):
        Inversion.from_rebound(1500.0, 13.89, 0.636, rebound)
    with pytest.raises(ValueError, match=r"rebound_speed = .* below the impact speed"):
        CrashParameters.from_rebound(1500.0, 13.89, 0.636, rebound)


def test_negative_time_is_refused() -> None:
    with pytest.raises(ValueError, match="time must be finite and >= 0"):
        Inversion(1500.0, 10.0, 0.5, 0.2).history([-0.001, 0.01])


def test_kinematics_is_history_without_the_derived_columns() -> None:
    inv = Inversion([1500.0, 900.0], [13.89, 8.0], [0.636, 0.4], [0.157, 0.6])
    t = np.linspace(0.0, 0.15, 777)
    h = inv.history(t)
    a, v, x = inv.kinematics(t)
    np.testing.assert_array_equal(a, h.a)
    np.testing.assert_array_equal(v, h.v)
    np.testing.assert_array_equal(x, h.x)
    # After separation the acceleration is exactly zero and the velocity exactly -e v.
    after = t > float(inv.t_end[1])
    assert np.all(h.a[1, after] == 0.0)
    assert np.all(h.v[1, after] == -0.6 * 8.0)


def test_values_allowed_alone_but_not_together_are_refused() -> None:
    # 5e-324 m/s is > 0, but k = m v^2 / x_max^2 underflows to 0 and k / e^2 is 0 / 0.
    with pytest.raises(ValueError, match=r"together give .* outside floating-point range"):
        CrashParameters(mass=1500.0, speed=5e-324, x_max=0.636, e=5e-324)
    with pytest.raises(ValueError, match=r"together give a weight m g = inf N"):
        CrashParameters(mass=1500.0, g=1e308)
    with pytest.raises(ValueError, match=r"together give omega_unload = inf"):
        Inversion([1500.0, 1500.0], [13.89, 1e200], [0.636, 1e-100], [0.157, 1e-100])
