"""The paper's helpers (crashfmu.paper): the e(v) relation, comparison metrics, drop-test
design and reconstruction."""

from __future__ import annotations

import numpy as np
import pytest

from crashfmu import (
    Inversion,
    drop_energy,
    drop_height,
    drop_speed,
    equal_energy_height,
    fit_restitution,
    max_abs_error,
    max_rel_error,
    nrmse,
    paper_restitution,
    r_squared,
    reconstruct_impact,
)
from crashfmu.paper.restitution import PAPER_FIT_RANGE_KMH


def test_paper_fit_at_50_kmh_is_16_9_percent() -> None:
    # The printed fit has no units: e in percent, v in km/h. The text rounds 16.9 % to
    # "about 15 %"; the vehicle example's own e is 2.18 / 13.89 = 15.7 %.
    assert float(paper_restitution(50.0)) * 100 == pytest.approx(16.9, abs=0.05)


def test_paper_fit_outside_its_range() -> None:
    with pytest.raises(ValueError, match=r"speed = 60 km/h is outside the paper's e\(v\)"):
        paper_restitution([30.0, 60.0])
    clamped = paper_restitution([5.0, 60.0], outside="clamp")
    np.testing.assert_allclose(clamped, paper_restitution(list(PAPER_FIT_RANGE_KMH)))


def test_fit_recovers_a_known_quadratic() -> None:
    v = np.linspace(10, 50, 9)
    e = 0.6242 - 0.0189 * v + 0.000196 * v * v
    fit = fit_restitution(v, e)
    np.testing.assert_allclose(fit.coefficients, (0.6242, -0.0189, 0.000196), rtol=1e-9)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    assert float(fit(50.0)) == pytest.approx(0.169, abs=5e-4)


def test_fit_of_noisy_data_reports_r2_below_one() -> None:
    rng = np.random.default_rng(3)
    v = np.linspace(10, 50, 40)
    e = 0.5 - 0.006 * v + rng.normal(0, 0.02, v.size)
    fit = fit_restitution(v, e, degree=1)
    assert 0.5 < fit.r_squared < 0.999
    with pytest.raises(ValueError, match="degree-2 fit needs more than 2 points"):
        fit_restitution([1, 2], [0.1, 0.2])


def test_r_squared_is_eq_10() -> None:
    y = np.array([1.0, 2.0, 3.0, 4.0])
    y_hat = np.array([1.1, 1.9, 3.2, 3.8])
    # 1 - (0.01 + 0.01 + 0.04 + 0.04) / 5 = 0.98, by hand.
    assert r_squared(y, y_hat) == pytest.approx(0.98, abs=1e-12)
    assert max_abs_error(y, y_hat) == pytest.approx(0.2, abs=1e-12)
    assert max_rel_error(y, y_hat) == pytest.approx(0.05, abs=1e-12)
    assert nrmse(y, y_hat) == pytest.approx(np.sqrt(0.1 / 4) / 3, rel=1e-12)
    with pytest.raises(ValueError, match="differ in shape"):
        r_squared(y, y_hat[:3])


def test_table_2_drop_tests() -> None:
    # Table 2 with g = 9.8; row 2's height is 2.128 m (printed 1.128 m; 2.128 m in §2.2,
    # and only 2.128 m gives 350.35 J and 23.25 km/h).
    for mass, height, kmh in ((14.3, 2.500, 25.20), (16.8, 2.128, 23.25),
                              (19.2, 1.862, 21.75)):
        assert drop_energy(mass, height, g=9.8) == pytest.approx(350.35, abs=0.05)
        assert drop_speed(height, g=9.8) * 3.6 == pytest.approx(kmh, abs=0.01)
        assert drop_height(drop_speed(height, g=9.8), g=9.8) == pytest.approx(height)
    assert equal_energy_height(14.3, 2.5, 16.8) == pytest.approx(2.128, abs=5e-4)
    assert equal_energy_height(14.3, 2.5, 19.2) == pytest.approx(1.862, abs=5e-4)
    with pytest.raises(ValueError, match=r"height = -1 m is not allowed"):
        drop_energy(14.3, -1)


def test_reconstruction_inverts_the_forward_model() -> None:
    inv = Inversion.from_rebound(1500.0, 50 / 3.6, 0.636, 2.18)
    by_omega = reconstruct_impact(float(inv.C), float(inv.e), omega=float(inv.omega))
    by_k = reconstruct_impact(float(inv.C), float(inv.e), k=float(inv.k), mass=1500.0)
    for rec in (by_omega, by_k):
        assert rec.speed == pytest.approx(50 / 3.6, rel=1e-12)
        assert rec.x_max == pytest.approx(0.636, rel=1e-12)
    with pytest.raises(ValueError, match="e = 1 leaves no permanent crush"):
        reconstruct_impact(0.5, 1.0, omega=20.0)
    with pytest.raises(ValueError, match="either as omega"):
        reconstruct_impact(0.5, 0.2)
