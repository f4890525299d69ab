"""Pulse metrics, SAE J211 filters and inversion from a measurement.

Metrics are checked on closed-form pulses whose values are known analytically, and
against the independent ``crashmetrics`` package (a test-only dependency).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crashfmu import Inversion
from crashfmu.pulse import cfc_filter, clip_3ms, pulse_metrics
from crashfmu.pulse.inversion import invert_pulse
from crashfmu.pulse.metrics import tesw

crashmetrics_pulse = pytest.importorskip("crashmetrics.pulse")
crashmetrics_accel = pytest.importorskip("crashmetrics.acceleration")
crashmetrics_signals = pytest.importorskip("crashmetrics.signals")

G = 9.80665
VEHICLE = (1500.0, 50 / 3.6, 0.636, 0.157)


def pulse(v0: float, x_max: float, e: float, dt: float = 1e-5, stop: float | None = None
          ) -> tuple[np.ndarray, np.ndarray, Inversion]:
    inv = Inversion(1500.0, v0, x_max, e)
    t = np.arange(0.0, stop or 1.6 * float(inv.t_end), dt)
    return t, inv.history(t).a, inv


@pytest.mark.parametrize(("v0", "x_max", "e"), [
    (50 / 3.6, 0.636, 0.157), (1.11, 11.6e-3, 0.3486), (15.6, 0.55, 0.05), (8.0, 0.3, 0.6)])
def test_closed_form_pulses_give_their_analytic_metrics(v0: float, x_max: float,
                                                        e: float) -> None:
    dt = 1e-5
    t, a, inv = pulse(v0, x_max, e, dt)
    m = pulse_metrics(t, a, v0)
    # Integration of the sampled pulse (trapezoid, dt = 10 us against a pulse of tens of
    # ms) is good to ~1e-7 of scale; 1e-5 relative leaves margin and no room for a wrong
    # definition.
    assert m.t_zero_velocity == pytest.approx(float(inv.t_max), rel=1e-5)
    assert m.dynamic_crush == pytest.approx(x_max, rel=1e-5)
    assert m.delta_v == pytest.approx(v0 * (1 + e), rel=1e-5)
    assert m.rebound_velocity == pytest.approx(-e * v0, rel=1e-4)
    assert m.restitution == pytest.approx(e, rel=1e-4)
    assert m.peak_deceleration == pytest.approx(float(inv.peak_deceleration), rel=1e-6)
    assert m.t_peak == pytest.approx(float(inv.t_max), abs=dt)
    assert m.average_square_wave == pytest.approx(v0 / float(inv.t_max), rel=1e-5)
    assert m.equivalent_square_wave == pytest.approx(v0 ** 2 / (2 * x_max), rel=1e-5)
    # Separation is found, and the static crush is the residual crush C = x_max (1 - e^2),
    # to within the drift e v dt of one sample after t_end.
    assert m.t_separation == pytest.approx(float(inv.t_end), abs=2 * dt)
    assert m.static_crush == pytest.approx(float(inv.C), abs=2 * e * v0 * dt + 1e-6 * x_max)


def _second_touch(v0: float, x_max: float, e: float, lull: float, bump: float,
                  peak_g: float, dt: float = 1e-5) -> dict[str, float | np.ndarray]:
    """The closed-form pulse, a lull of ``lull`` [s] after t_end, then a half-sine
    deceleration of ``peak_g`` [g] over ``bump`` [s] (the front touching the barrier
    again), then nothing: contact ends at the bump's end, and the closed form gives the
    velocity and the displacement there."""
    inv = Inversion(1500.0, v0, x_max, e)
    t_end = float(inv.t_end)
    n_start = math.ceil((t_end + lull) / dt)  # the bump starts and ends on samples
    t1, n_bump = n_start * dt, round(bump / dt)
    t = np.arange(n_start + n_bump + round(0.060 / dt)) * dt
    a = inv.history(t).a
    tau = t - t1
    inside = (tau > 0) & (tau < bump - 0.5 * dt)  # zero at both ends (sin(pi) is not)
    a = np.where(inside, -peak_g * G * np.sin(np.pi * np.clip(tau, 0, bump) / bump), a)
    amplitude = peak_g * G
    v_r = -e * v0
    x1 = float(inv.C) + v_r * (t1 - t_end)
    return {"t": t, "a": a, "t_sep": t1 + bump,
            "v_sep": v_r - 2 * amplitude * bump / np.pi,
            "x_sep": x1 + v_r * bump - amplitude * bump ** 2 / np.pi,
            "t_end": t_end, "v_r": v_r, "C": float(inv.C)}


def test_separation_is_the_end_of_contact_after_a_lull() -> None:
    """NHTSA 10146 touches the barrier again after a lull of 14 ms; a window of
    [t_m, t_m + 2 (t_e - t_m)] cut such a second touch off, and read the rebound before
    it. Here the paper's pulse (t_end - t_m = 11 ms) has a lull of 15 ms and a second
    touch of 1.8 g over 6 ms (the lull shorter than the hold, a quarter of t_m: 18 ms):
    contact ends at the end of the touch, where the closed form gives the velocity and
    the crush."""
    v0, x_max, e = VEHICLE[1:]
    case = _second_touch(v0, x_max, e, lull=0.015, bump=0.006, peak_g=1.8)
    m = pulse_metrics(case["t"], case["a"], v0)
    dt = 1e-5
    # The touch ends on a sample, and a is zero after it: the crossing is exact to
    # rounding (1e-12 s); the rebound and the crush carry the trapezoid's error over the
    # pulse, as in the test above (1e-4 of the rebound speed; the drift e v0 dt of one
    # sample at the kink at t_end plus 1e-6 of the crush).
    assert m.t_separation == pytest.approx(case["t_sep"], abs=1e-12)
    assert m.rebound_velocity == pytest.approx(case["v_sep"], rel=1e-4)
    assert m.static_crush == pytest.approx(case["x_sep"], abs=2 * e * v0 * dt + 1e-6 * x_max)
    # The touch is worth 2 A D / pi = 0.067 m/s: more than the tolerance, many times.
    v_sep, v_r = float(case["v_sep"]), float(case["v_r"])
    assert abs(v_sep - v_r) > 100 * 1e-4 * abs(v_r)


def test_separation_of_the_closed_form_with_braking_after_it() -> None:
    """The closed form, then the car rolling back and braking at +0.5 g from 3 ms after
    t_end: contact ends at t_end, with the rebound -e v0 and the crush C = x_max (1 - e^2);
    the braking that slows the rebound after it is no part of it."""
    v0, x_max, e = VEHICLE[1:]
    dt = 1e-5
    t, a, inv = pulse(v0, x_max, e, dt, stop=float(Inversion(1500.0, v0, x_max, e).t_end)
                      + 0.1)
    a = np.where(t > float(inv.t_end) + 0.003, 0.5 * G, a)
    m = pulse_metrics(t, a, v0)
    # a is zero from the first sample after t_end: separation is there (one sample), with
    # the tolerances of test_closed_form_pulses_give_their_analytic_metrics.
    assert m.t_separation == pytest.approx(float(inv.t_end), abs=dt)
    assert m.rebound_velocity == pytest.approx(-e * v0, rel=1e-4)
    assert m.static_crush == pytest.approx(float(inv.C), abs=2 * e * v0 * dt + 1e-6 * x_max)


def test_no_separation_when_the_record_ends_in_the_hold() -> None:
    """Contact has ended only once the deceleration has stayed low for a quarter of t_m
    (``CONTACT_END_HOLD``), 18 ms for the paper's pulse: a record that stops 10 ms after
    t_end says nothing of a separation, and its rebound is its lowest velocity, -e v0."""
    from crashfmu.pulse.metrics import CONTACT_END_HOLD

    v0, x_max, e = VEHICLE[1:]
    inv = Inversion(1500.0, v0, x_max, e)
    assert CONTACT_END_HOLD * float(inv.t_max) > 0.010
    t, a, _ = pulse(v0, x_max, e, 1e-5, stop=float(inv.t_end) + 0.010)
    m = pulse_metrics(t, a, v0)
    assert m.t_separation is None
    assert m.static_crush is None
    assert m.rebound_velocity == pytest.approx(-e * v0, rel=1e-4)


def test_tesw_is_the_linear_pulse_with_the_same_stop() -> None:
    v0, t_m, crush = 13.89, 0.072, 0.636
    start, end = tesw(v0, t_m, crush)
    t = np.linspace(0.0, t_m, 20001)
    decel = start + (end - start) * t / t_m
    v = v0 - np.concatenate([[0], np.cumsum(0.5 * (decel[1:] + decel[:-1]) * np.diff(t))])
    x = np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert v[-1] == pytest.approx(0.0, abs=1e-6)    # stops at t_m ...
    assert x[-1] == pytest.approx(crush, rel=1e-6)  # ... over the dynamic crush
    assert end > start  # a pulse that builds up, as the spring's does


def test_against_crashmetrics_on_the_paper_vehicle() -> None:
    t, a, _ = pulse(50 / 3.6, 0.636, 2.18 / (50 / 3.6), dt=1e-5, stop=0.15)
    m = pulse_metrics(t, a, 50 / 3.6)
    theirs = crashmetrics_pulse.olc(t, a, 50 / 3.6)
    # Both solve the Euro NCAP definition to floating-point precision on the same
    # interpolation of the record; 1e-6 is far above that and far below any definitional
    # difference (65 vs 60 mm moves the OLC by ~0.5 g).
    assert m.olc is not None
    assert m.olc / 9.81 == pytest.approx(theirs.value, rel=1e-6)
    assert m.olc / 9.81 == pytest.approx(28.07, abs=0.005)  # the figure
    assert m.olc_t1 == pytest.approx(theirs.t1, rel=1e-6)
    assert m.olc_t2 == pytest.approx(theirs.t2, rel=1e-6)
    summary = crashmetrics_pulse.pulse_summary(t, a, 50 / 3.6)
    assert m.delta_v == pytest.approx(summary.delta_v, rel=1e-9)
    assert m.t_zero_velocity == pytest.approx(summary.time_to_zero_velocity, rel=1e-6)
    # crashmetrics integrates displacement by the trapezoid, we integrate the linear
    # acceleration exactly: ~3e-9 m apart here.
    assert m.dynamic_crush == pytest.approx(summary.max_displacement, rel=1e-6)
    assert m.restitution == pytest.approx(summary.restitution, rel=1e-6)
    assert m.peak_deceleration == pytest.approx(summary.peak_deceleration, rel=1e-12)


@pytest.mark.parametrize("mode", ["cumulative", "continuous"])
def test_3ms_clip_against_crashmetrics_and_by_hand(mode: str) -> None:
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 0.12, 1e-4)
    decel = 25 * np.sin(np.pi * t / 0.12) + rng.normal(0, 2, t.size)
    ours = clip_3ms(t, decel, mode=mode)  # type: ignore[arg-type]
    theirs = crashmetrics_accel.clip_3ms(t, decel, mode=mode)
    assert ours == pytest.approx(theirs, rel=1e-9)
    # A flat-topped pulse, 40 g for exactly 5 ms: the clip is 40 g either way.
    flat = np.where((t >= 0.02) & (t <= 0.025), 40.0, 0.0)
    assert clip_3ms(t, flat, mode=mode) == pytest.approx(40.0, rel=1e-9)  # type: ignore[arg-type]
    if mode == "cumulative":  # two separate 2 ms plateaus count together
        two = np.where(((t >= 0.02) & (t <= 0.022)) | ((t >= 0.05) & (t <= 0.052)), 40., 0.)
        assert clip_3ms(t, two) == pytest.approx(40.0, rel=1e-9)
        assert clip_3ms(t, two, mode="continuous") < 40.0


def _gain_db(cfc: int, f: float, rate: float = 20_000.0) -> float:
    t = np.arange(0.0, 2.0, 1.0 / rate)
    x = np.sin(2 * np.pi * f * t)
    y = cfc_filter(t, x, cfc)
    middle = slice(t.size // 4, 3 * t.size // 4)  # away from the ends
    return 20 * math.log10(np.max(np.abs(y[middle])) / np.max(np.abs(x[middle])))


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_filter_response_lies_in_the_j211_corridor(cfc: int) -> None:
    # SAE J211-1 Table 1 / Figure 1: at F_L = CFC the response must lie within
    # +0.5 / -1 dB; at F_H = 1.667 CFC, the class's -3 dB frequency, within +0.5 / -4 dB.
    at_cfc = _gain_db(cfc, cfc)
    assert -1.0 < at_cfc < 0.5
    at_fh = _gain_db(cfc, 1.667 * cfc)
    assert -4.0 < at_fh < 0.5
    # The phaseless 4-pole design puts -3 dB at F_H (the ideal: -3.01 dB; the digital
    # filter's frequency warping moves it by less than 0.3 dB at 20 kHz sampling).
    assert at_fh == pytest.approx(-3.0, abs=0.3)
    assert _gain_db(cfc, 0.1 * cfc) == pytest.approx(0.0, abs=0.01)  # flat pass band


def test_filter_matches_crashmetrics() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 0.15, 1e-4)
    x = 300 * np.sin(np.pi * t / 0.08) + rng.normal(0, 20, t.size)
    for cfc in (60, 180, 600):
        # Same coefficients, same odd-reflection padding of 10 ms at each end.
        ours = cfc_filter(t, x, cfc)
        theirs = crashmetrics_signals.cfc_filter(t, x, cfc)
        assert np.max(np.abs(ours - theirs)) < 1e-9 * np.max(np.abs(x))


@pytest.mark.parametrize(("make", "message"), [
    (lambda t, x: (np.concatenate([t[:50], t[50:] + 3e-5]), x), "not uniformly sampled"),
    (lambda t, x: (t, np.where(np.arange(t.size) == 7, np.nan, x)), "at sample 7"),
    (lambda t, x: (t[:12], x[:12]), "too short to filter"),
    (lambda t, x: (t[::40], x[::40]), "sample rate of 250 Hz is too low"),
])
def test_filter_refuses_what_it_cannot_filter(make: object, message: str) -> None:
    t = np.arange(0.0, 0.1, 1e-4)
    x = np.sin(t)
    tt, xx = make(t, x)  # type: ignore[operator]
    with pytest.raises(ValueError, match=message):
        cfc_filter(tt, xx, 60)
    with pytest.raises(ValueError, match="not a J211 channel frequency class"):
        cfc_filter(t, x, 100)


def test_noisy_pulse_filtered_at_cfc60_inverts_back() -> None:
    v0, x_max, e = 50 / 3.6, 0.636, 0.157
    dt = 1e-4
    t, a, inv = pulse(v0, x_max, e, dt, stop=0.15)
    sigma = 0.02 * float(inv.peak_deceleration)  # white noise, 2 % of the peak
    noisy = a + np.random.default_rng(11).normal(0.0, sigma, t.size)
    result = invert_pulse(t, cfc_filter(t, noisy, 60), 1500.0, v0)
    # Filtering leaves the pulse's low frequencies alone; what remains is integrated
    # noise, a random walk: sigma_v = sigma sqrt(t dt) at t_end and sigma_x =
    # sigma sqrt(dt t^3 / 3) at t_m. Four of those standard deviations are the tolerance.
    sigma_e = sigma * math.sqrt(float(inv.t_end) * dt) / v0
    sigma_x = sigma * math.sqrt(dt * float(inv.t_max) ** 3 / 3)
    assert float(result.read_off.e) == pytest.approx(e, abs=4 * sigma_e)
    assert float(result.read_off.x_max) == pytest.approx(x_max, abs=4 * sigma_x)
    assert result.fitted is not None
    assert float(result.fitted.model.e) == pytest.approx(e, abs=4 * sigma_e)
    assert result.r2_velocity > 0.9999
    assert result.r2_displacement > 0.9999


def test_inversion_of_a_pulse_that_does_not_stop_the_car() -> None:
    t, a, _ = pulse(*VEHICLE[1:], stop=0.05)  # cut off before t_m
    with pytest.raises(ValueError, match="never brings the vehicle to rest"):
        invert_pulse(t, a, 1500.0, VEHICLE[1])
    t, a, _ = pulse(*VEHICLE[1:], stop=0.15)
    with pytest.raises(ValueError, match="never brings the vehicle to rest"):
        invert_pulse(t, -a, 1500.0, VEHICLE[1])  # deceleration-positive file
