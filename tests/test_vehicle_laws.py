"""The vehicle laws of issue 32 (paper, bilinear, table): their closed form piece by piece
against the paper's closed form and against an independent integration (scipy solve_ivp
with event location, at rtol 1e-12), and their refusals.

The integration knows nothing of the pieces: it integrates ``m x'' = -F(x)`` with the
loading curve evaluated by ``numpy.interp`` until the velocity is zero, then the straight
unloading until the force is zero, then free flight.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from crashfmu import Inversion
from crashfmu.errors import InputError
from crashfmu.model.vehicle_laws import (
    Impact,
    LoadingCurve,
    VehicleLaw,
    bilinear_law,
    paper_law,
    table_law,
)

MASS, V0 = 1500.0, 50 / 3.6


def _integrate(law: VehicleLaw, mass: float, v0: float, t: np.ndarray) -> np.ndarray:
    """x [m], v [m/s] at ``t`` by solve_ivp, phase by phase with event location."""
    curve = law.loading
    knots = np.asarray(curve.crush)
    forces = np.asarray(curve.force)

    def loading_force(x: float) -> float:
        if x >= knots[-1]:
            return float(forces[-1] + curve.final_stiffness * (x - knots[-1]))
        return float(np.interp(x, knots, forces))

    tight = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-14, "dense_output": True}

    def stop(_t: float, y: np.ndarray) -> float:
        return float(y[1])
    stop.terminal, stop.direction = True, -1  # type: ignore[attr-defined]
    # The curve's kinks are not events: steps of at most 20 us (the shortest piece here
    # takes some 3.5 ms) keep the error a kink costs the integrator small.
    horizon = 1.0
    first = solve_ivp(lambda _t, y: [y[1], -loading_force(y[0]) / mass], (0.0, horizon),
                      [0.0, v0], events=stop, max_step=2e-5, **tight)
    t_m = float(first.t_events[0][0])
    x_peak = float(first.y_events[0][0][0])
    f_u = loading_force(x_peak) if law.unloading_force is None else law.unloading_force
    k_u = law.unloading_stiffness

    def released(_t: float, y: np.ndarray) -> float:
        return float(f_u + k_u * (y[0] - x_peak))
    released.terminal, released.direction = True, -1  # type: ignore[attr-defined]
    second = solve_ivp(lambda _t, y: [y[1], -(f_u + k_u * (y[0] - x_peak)) / mass],
                       (t_m, t_m + horizon), [x_peak, 0.0], events=released, **tight)
    t_end = float(second.t_events[0][0])
    x_end, v_end = second.y_events[0][0]
    out = np.empty((t.size, 2))
    for i, ti in enumerate(t):
        if ti <= t_m:
            out[i] = first.sol(ti)
        elif ti <= t_end:
            out[i] = second.sol(ti)
        else:
            out[i] = (x_end + v_end * (ti - t_end), v_end)
    return out


def _closed(impact: Impact, t: np.ndarray) -> np.ndarray:
    return np.array([impact.state(float(ti))[:2] for ti in t])


def test_the_paper_law_is_the_paper_s_closed_form() -> None:
    inv = Inversion(MASS, V0, 0.636, 0.157)
    impact = Impact(paper_law(float(inv.k), float(inv.e)), MASS, V0)
    t = np.linspace(0.0, 1.5 * float(inv.t_end), 997)
    h = inv.history(t)
    ours = np.array([impact.state(float(ti)) for ti in t])
    # Two closed forms of one motion: they differ only by rounding, a few ulps of their
    # scale (0.64 m, 14 m/s, 300 m/s^2): 1e-12 of scale is some 5000 ulps.
    assert np.max(np.abs(ours[:, 0] - h.x)) < 1e-12 * 0.636
    assert np.max(np.abs(ours[:, 1] - h.v)) < 1e-12 * V0
    assert np.max(np.abs(ours[:, 2] - h.a)) < 1e-12 * float(inv.peak_deceleration)
    assert impact.t_max == pytest.approx(float(inv.t_max), rel=1e-14)
    assert impact.t_end == pytest.approx(float(inv.t_end), rel=1e-14)
    assert impact.x_peak == pytest.approx(0.636, rel=1e-14)
    assert impact.crush_at_separation == pytest.approx(float(inv.C), rel=1e-13)
    assert impact.v_rebound == pytest.approx(0.157 * V0, rel=1e-13)


BILINEAR = bilinear_law(4.0e5, 1.2e6, 0.25, 3.0e7)
#: A measured curve's features: a rise, a fall (negative stiffness: hyperbolic pieces),
#: a flat stretch (a parabola) and the force held beyond the last point.
TABLE = table_law((0.0, 0.05, 0.15, 0.25, 0.30, 0.40, 0.55),
                  (0.0, 1.5e5, 2.5e5, 1.2e5, 1.2e5, 3.0e5, 2.6e5), 2.0e7)
DROPPED = table_law(TABLE.loading.crush, TABLE.loading.force, 2.0e7, unloading_force=1.5e5)
#: Stops inside a falling piece (the turn of a hyperbolic piece).
FALLING = table_law((0.0, 0.1, 0.5), (0.0, 6.0e5, 2.0e5), 4.0e7)


@pytest.mark.parametrize("law", [BILINEAR, TABLE, DROPPED, FALLING],
                         ids=["bilinear", "table", "table-force-drop", "table-falling"])
def test_each_law_s_closed_form_against_solve_ivp(law: VehicleLaw) -> None:
    impact = Impact(law, MASS, V0)
    t = np.linspace(0.0, 1.3 * impact.t_end, 1301)
    closed = _closed(impact, t)
    reference = _integrate(law, MASS, V0, t)
    # The integration's own error (rtol 1e-12 over some 5000 steps, kinks stepped over,
    # events located): measured here 1.2e-11 m and 2.7e-10 m/s at most. 1e-9 m (as
    # CrashPulse is held) and 1e-8 m/s leave it 37-80x; a wrong piece (a slope or a
    # crossing time off) shows as millimetres.
    assert np.max(np.abs(closed[:, 0] - reference[:, 0])) < 1e-9
    assert np.max(np.abs(closed[:, 1] - reference[:, 1])) < 1e-8


def test_energy_and_rebound_of_a_table_impact() -> None:
    impact = Impact(TABLE, MASS, V0)
    # The work of the loading curve up to the peak is the kinetic energy at impact.
    curve = TABLE.loading
    xs = np.linspace(0.0, impact.x_peak, 200001)
    work = np.trapezoid([curve(float(x)) for x in xs], xs)
    assert work == pytest.approx(0.5 * MASS * V0 * V0, rel=1e-9)  # trapezoid on kinks
    # The quarter sinusoid of the unloading: F_u / sqrt(k_u m), in F_u / k_u of crush.
    f_u = curve(impact.x_peak)
    assert impact.v_rebound == pytest.approx(f_u / math.sqrt(2.0e7 * MASS), rel=1e-14)
    assert impact.crush_at_separation == pytest.approx(impact.x_peak - f_u / 2.0e7,
                                                       rel=1e-14)
    x, v, a, force = impact.state(impact.t_end + 0.01)
    assert (v, a, force) == (-impact.v_rebound, 0.0, 0.0)
    assert x == pytest.approx(impact.crush_at_separation - 0.01 * impact.v_rebound,
                              rel=1e-14)


@pytest.mark.parametrize(("build", "words"), [
    (lambda: LoadingCurve((0.0, 0.1, 0.1), (0.0, 1.0, 2.0), 0.0), "must increase"),
    (lambda: LoadingCurve((0.01,), (0.0,), 1.0), "starts at crush 0"),
    (lambda: LoadingCurve((0.0, 0.1), (0.0, -1.0), 1.0), ">= 0 N"),
    (lambda: LoadingCurve((0.0, 0.1), (0.0, math.nan), 1.0), "finite"),
    (lambda: LoadingCurve((0.0,), (0.0,), -1.0), ">= 0 N/m"),
    (lambda: bilinear_law(1e5, 1e5, 0.0, 1e6), "x_knee"),
    (lambda: paper_law(1e5, 0.0), "(0, 1]"),
    (lambda: table_law((0.0, 0.1), (0.0, 1e5), 0.0), "unloading stiffness"),
    (lambda: VehicleLaw("cubic", BILINEAR.loading, 1e6), "paper, bilinear, table"),
    (lambda: Impact(BILINEAR, -1.0, V0), "mass"),
    (lambda: Impact(table_law((0.0, 0.1), (0.0, 0.0), 1e6), MASS, V0), "never stops"),
])
def test_refusals_name_what_is_wrong(build: object, words: str) -> None:
    with pytest.raises(InputError) as refused:
        build()  # type: ignore[operator]
    assert words in str(refused.value)
