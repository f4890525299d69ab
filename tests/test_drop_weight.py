"""Drop-weight variant: the paper's Eqs 11-12 as printed, and the exact solution with g."""

from __future__ import annotations

import numpy as np
import pytest

from crashfmu import (
    CrashParameters,
    compare_gravity_solutions,
    exact_drop_weight,
    paper_drop_weight,
)
from crashfmu.verify.reference import integrate

G = 9.81
BUMPER = CrashParameters.from_rebound(1500.0, 1.11, 11.6e-3, 0.387, g=G)


def test_paper_equations_as_printed() -> None:
    t_m = BUMPER.t_max
    h = paper_drop_weight(BUMPER, [0.0, t_m, BUMPER.t_end, BUMPER.t_end * 1.01])
    # Eq 11 at t = 0: v, and at t_m the printed velocity is g t_m, not zero: the
    # superposition of free fall on the g = 0 solution (see docs/paper-notes.md).
    assert h.v[0] == pytest.approx(1.11, rel=1e-15)
    assert h.v[1] == pytest.approx(G * t_m, rel=1e-12)
    assert h.x[1] == pytest.approx(11.6e-3 + 0.5 * G * t_m ** 2, rel=1e-12)
    assert np.isnan(h.x[3])  # outside the paper's window


def test_exact_solution_turns_at_zero_velocity_past_x_max() -> None:
    _, ev = exact_drop_weight(BUMPER, [0.0])
    w = BUMPER.omega
    # Energy: m v^2/2 + m g x_peak = k x_peak^2 / 2 gives the peak crush directly.
    x_peak = G / w ** 2 + np.sqrt((G / w ** 2) ** 2 + (1.11 / w) ** 2)
    assert ev.x_peak == pytest.approx(x_peak, rel=1e-12)
    assert ev.x_peak > 11.6e-3  # gravity adds crush (about 1.1 mm here)
    at = exact_drop_weight(BUMPER, [ev.t_turn, ev.t_separation])[0]
    assert at.v[0] == pytest.approx(0.0, abs=1e-12)
    assert at.x[0] == pytest.approx(ev.x_peak, rel=1e-12)
    assert at.x[1] == pytest.approx(ev.permanent_set, rel=1e-9)
    # Unloading under gravity starts and ends at the same spring energy level: it leaves
    # at exactly the speed it would have without gravity's work on the unloading branch.
    assert ev.v_separation < 0


def test_exact_solution_agrees_with_solve_ivp_until_second_contact() -> None:
    _, ev = exact_drop_weight(BUMPER, [0.0])
    t = np.linspace(0.0, ev.t_second_contact * 0.999, 4001)
    exact, _ = exact_drop_weight(BUMPER, t)
    ref = integrate(BUMPER, t, rtol=1e-12)
    # Integration error at rtol 1e-12 is ~1e-11 of scale; 1e-9 leaves margin only.
    assert np.max(np.abs(exact.x - ref["x"])) / BUMPER.x_max < 1e-9
    assert np.max(np.abs(exact.v - ref["v"])) / BUMPER.speed < 1e-9
    assert np.all(np.isnan(exact_drop_weight(BUMPER, [ev.t_second_contact * 1.01])[0].x))


def test_difference_between_the_two_is_reported() -> None:
    gap = compare_gravity_solutions(BUMPER)
    assert gap.t_turn_exact > gap.t_turn_paper
    assert gap.velocity_at_t_turn_paper == pytest.approx(G * BUMPER.t_max, rel=1e-12)
    # Each peak by hand: Eq 11 at t_m, and the energy balance of the exact motion.
    w, t_m = BUMPER.omega, BUMPER.t_max
    assert gap.peak_crush_paper == pytest.approx(11.6e-3 + 0.5 * G * t_m ** 2, rel=1e-12)
    assert gap.peak_crush_exact == pytest.approx(
        G / w ** 2 + np.hypot(G / w ** 2, 1.11 / w), rel=1e-12)
    # The printed equations leave the exact path by about 0.9 mm over the window (the
    # paper-notes figure): large against a 12 mm bumper crush.
    assert 0.8e-3 < gap.max_abs_dx < 1.0e-3
    no_gravity = compare_gravity_solutions(
        CrashParameters(BUMPER.mass, BUMPER.speed, BUMPER.x_max, BUMPER.e, g=0.0))
    assert no_gravity.max_abs_dx < 1e-15
    assert no_gravity.max_abs_dv < 1e-15
