"""The FMU's physics on its own: the exact stepper against closed form and solve_ivp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crashfmu import CrashParameters, CrashPulseModel, Inversion
from crashfmu.model.dynamics import FREE, LOADING, UNLOADING
from crashfmu.verify.reference import integrate


def run(params: CrashParameters, h: float, t_stop: float, f_ext: float = 0.0
        ) -> dict[str, np.ndarray]:
    model = CrashPulseModel(params)
    n = round(t_stop / h)
    out: dict[str, np.ndarray] = {k: np.empty(n + 1) for k in ("x", "v", "a", "F", "crush",
                                                               "phase")}
    for i in range(n + 1):
        if i:
            model.advance(h, f_ext)
        for name, column in out.items():
            column[i] = getattr(model, name)
    out["time"] = np.arange(n + 1) * h
    return out


@pytest.mark.parametrize("h", [1e-5, 1e-4, 1e-3, 1e-2])
def test_one_impact_reproduces_closed_form(h: float) -> None:
    params = CrashParameters.from_rebound(1500.0, 50 / 3.6, 0.636, 2.18)
    inv = Inversion.from_parameters(params)
    r = run(params, h, 0.12)
    c = inv.history(r["time"])
    # Exact stepping: only rounding separates the two (seen ~1e-13); the FMU contract is
    # 1e-9 of x_max, speed and peak deceleration.
    assert np.max(np.abs(r["x"] - c.x)) / params.x_max < 1e-9
    assert np.max(np.abs(r["v"] - c.v)) / params.speed < 1e-9
    assert np.max(np.abs(r["a"] - c.a)) / float(inv.peak_deceleration) < 1e-9
    assert np.max(np.abs(r["crush"] - c.crush)) / params.x_max < 1e-9


@settings(max_examples=25, deadline=None)
@given(e=st.floats(0.05, 1.0), g=st.sampled_from([0.0, 9.81, -9.81]),
       f_ext=st.floats(-5e4, 5e4), h=st.sampled_from([1e-4, 7e-4, 3e-3]))
def test_agrees_with_solve_ivp_with_gravity_and_force(e: float, g: float, f_ext: float,
                                                      h: float) -> None:
    params = CrashParameters(mass=1200.0, speed=10.0, x_max=0.5, e=e, g=g)
    t_stop = 0.3
    r = run(params, h, t_stop, f_ext)
    ref = integrate(params, r["time"], f_ext=f_ext, rtol=1e-12)
    # The stepper is exact; the reference at rtol 1e-12 was seen within 2.2e-13 of
    # scale over 150 random cases like these. 1e-9 is the FMU's contract.
    assert np.max(np.abs(r["x"] - ref["x"])) / params.x_max < 1e-9
    assert np.max(np.abs(r["v"] - ref["v"])) / params.speed < 1e-9


def test_drop_weight_hits_again() -> None:
    params = CrashParameters.from_rebound(16.8, 6.46, 0.07, 1.3, g=9.8)
    r = run(params, 1e-3, 0.6)
    phases = r["phase"]
    # loading -> unloading -> free -> reloading (unloading branch) -> free -> ...
    changes = phases[np.flatnonzero(np.diff(phases)) + 1]
    assert list(changes[:4]) == [UNLOADING, FREE, UNLOADING, FREE]
    # With the structure elastic on its unloading branch, the second hit does not crush
    # further: the permanent set stays.
    assert np.max(r["crush"][phases == FREE]) == pytest.approx(
        np.min(r["crush"][phases == FREE]), rel=1e-9)


def test_motion_after_the_first_turn_is_elastic_under_a_constant_push() -> None:
    # Pushed on by a constant 100 kN, the mass separates, is driven back, re-contacts and
    # reloads along k' again and again. All of that happens on the elastic unloading
    # branch, so m v^2/2 + k'(x - s)^2/2 (in contact) - f x must stay constant through
    # every event.
    params = CrashParameters(1500.0, 5.0, 0.3, 0.3)
    f = 1e5
    r = run(params, 1e-4, 0.5, f_ext=f)
    assert np.count_nonzero(np.diff(r["phase"])) >= 6  # several separations and hits
    assert np.all(r["F"] >= 0)
    after = np.flatnonzero(r["phase"] != LOADING)[0]
    x, v, crush = r["x"][after:], r["v"][after:], r["crush"][after:]
    s = crush[r["phase"][after:] == FREE][0]
    spring = np.where(x > s, 0.5 * params.k_unload * (x - s) ** 2, 0.0)
    energy = 0.5 * params.mass * v ** 2 + spring - f * x
    scale = 0.5 * params.mass * params.speed ** 2
    # Exact stepping: rounding only (~1e-13 of the impact energy); 1e-9 for margin.
    assert np.ptp(energy) / scale < 1e-9


def test_refuses_bad_steps_and_forces() -> None:
    model = CrashPulseModel(CrashParameters())
    for h in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match="communication step must be a finite number"):
            model.advance(h)
    with pytest.raises(ValueError, match="F_ext = nan N is not allowed"):
        model.advance(1e-3, math.nan)
    # A force that drives the state out of floating-point range is refused, too.
    feather = CrashPulseModel(CrashParameters(mass=1e-10, speed=1.0, x_max=1.0, e=0.5))
    with pytest.raises(ValueError, match="beyond floating-point range"):
        feather.advance(1e-3, 1e300)
    assert feather.x == 0.0
    # A state still finite whose force is not (k x past 1e308): refused as well, found by
    # the hostile FMU test (F_ext = 1e308 N over a 1 s step).
    vehicle = CrashPulseModel(CrashParameters())
    with pytest.raises(ValueError, match="beyond floating-point range"):
        vehicle.advance(1.0, 1e308)
    assert (vehicle.x, vehicle.v, vehicle.a, vehicle.F) == (0.0, 13.89, 0.0, 0.0)
    # Nothing was advanced by the refused calls.
    assert model.time == 0.0
    assert model.x == 0.0
