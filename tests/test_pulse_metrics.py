"""The 5-30 rule: the time an unrestrained occupant has moved 127 mm relative to the
vehicle, and the airbag's required time to fire, 30 ms before it.

Each check pairs the project's metric with a computation of its own here: scipy's brentq
on the loading phase written out from the paper's Eqs (``x = v/omega sin(omega t)``,
``omega = v / x_max``), and, for recorded pulses, scipy's cumulative trapezoid twice with a
root by linear interpolation.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import brentq

from crashfmu import CrashParameters, Inversion
from crashfmu.errors import InputError
from crashfmu.pulse.metrics import five_thirty_time, pulse_metrics
from crashfmu.pulse.readers import read_pulse

ROOT = Path(__file__).resolve().parents[1]
NHTSA_10146 = ROOT.parent / "shared" / "data" / "nhtsa" / "10146"
TRAVEL, DEPLOY = 0.127, 0.030


def _loading_phase_root(params: CrashParameters) -> float:
    """t where v t - (v / omega) sin(omega t) = 127 mm, by brentq within the loading
    phase (which must hold the root: checked)."""
    v = params.speed
    omega = v / params.x_max  # Eq 5: k = m v^2 / x_max^2, omega^2 = k / m
    t_max = math.pi / (2.0 * omega)

    def ahead(t: float) -> float:
        return v * t - (v / omega) * math.sin(omega * t) - TRAVEL
    assert ahead(t_max) > 0.0, "the root is after the loading phase: not this check"
    return float(brentq(ahead, 1e-9, t_max, xtol=1e-15, rtol=1e-15))


def _trapezoid_root(time: np.ndarray, accel: np.ndarray, v0: float) -> float:
    """The same root from a record: integrated twice from t = 0 with scipy, the first
    crossing interpolated linearly."""
    after = time >= 0.0
    t, a = time[after], accel[after]
    assert t[0] == 0.0  # the records here have a sample at time zero
    v = v0 + cumulative_trapezoid(a, t, initial=0.0)
    x = cumulative_trapezoid(v, t, initial=0.0)
    ahead = v0 * t - x - TRAVEL
    i = int(np.flatnonzero(ahead > 0.0)[0])
    return float(t[i - 1] - ahead[i - 1] * (t[i] - t[i - 1]) / (ahead[i] - ahead[i - 1]))


@pytest.mark.parametrize("params", [
    CrashParameters(),  # the paper's vehicle: 1500 kg, 50 km/h, 636 mm, e 0.157
    CrashParameters(mass=1400.0, speed=15.56, x_max=0.6, e=0.12),  # the systems' vehicle
], ids=["paper", "systems"])
def test_closed_form_time_to_fire_against_brentq(params: CrashParameters) -> None:
    want = _loading_phase_root(params)
    inversion = Inversion.from_parameters(params)
    rule = five_thirty_time(lambda t: float(inversion.kinematics(t)[2]), params.speed)
    assert rule is not None
    # Bisection to the last bits on the same closed form: 1e-12 s.
    assert rule[0] == pytest.approx(want, abs=1e-12)
    assert rule[1] == pytest.approx(want - DEPLOY, abs=1e-12)
    # The metric on the closed form sampled every 0.1 ms: its cubic between samples
    # against the true sine differs by ~ a h^2 / 8 ~ 4e-7 m, i.e. about 1e-7 s here.
    t = np.arange(0.0, 0.15, 1e-4)
    metrics = pulse_metrics(t, inversion.history(t).a, params.speed)
    assert metrics.t_5in == pytest.approx(want, abs=1e-6)
    assert metrics.time_to_fire == pytest.approx(want - DEPLOY, abs=1e-6)


def test_paper_vehicle_fires_within_the_usual_window() -> None:
    # A plausibility check, not a proof: a 50 km/h rigid-barrier pulse of 72 ms asks the
    # bag to fire some 15 to 25 ms in (brentq's root: 49.6 ms - 30 ms).
    fire = _loading_phase_root(CrashParameters()) - DEPLOY
    assert 0.015 < fire < 0.025


def test_a_pulse_too_soft_for_the_rule_says_none() -> None:
    # A vehicle that barely slows: it moves on at nearly v0 and the occupant gains only
    # 2 cm in 0.1 s, short of 127 mm within the record.
    t = np.arange(0.0, 0.1, 1e-4)
    metrics = pulse_metrics(t, np.full_like(t, -4.0), 10.0)
    assert metrics.t_5in is None
    assert metrics.time_to_fire is None


def test_synthetic_pulse_time_to_fire(capsys: pytest.CaptureFixture[str]) -> None:
    # The example's record (closed form with noise, its lead-in before time zero).
    pulse = read_pulse(ROOT / "examples" / "pulses" / "synthetic_56kmh.csv")
    v0 = 56.0 / 3.6
    metrics = pulse_metrics(pulse.time, pulse.acceleration, v0)
    want = _trapezoid_root(pulse.time, pulse.acceleration, v0)
    # Twice-trapezoidal against the metric's exact cubic between samples at 0.1 ms: the
    # displacements differ by ~ a h^2 ~ 4e-6 m, at ~5 m/s of closing speed ~ 1e-6 s.
    assert metrics.t_5in == pytest.approx(want, abs=1e-5)
    assert metrics.time_to_fire == pytest.approx(want - DEPLOY, abs=1e-5)
    # The pulse is the closed form of 1650 kg, 56 km/h, 700 mm with noise: its noise-free
    # root (brentq) lies within a sample or so.
    clean = _loading_phase_root(CrashParameters(mass=1650.0, speed=v0, x_max=0.7, e=0.12))
    assert metrics.t_5in == pytest.approx(clean, abs=5e-4)
    # And crashfmu metrics reports both, in seconds.
    from crashfmu.cli import main

    assert main(["metrics", str(ROOT / "examples" / "pulses" / "synthetic_56kmh.csv"),
                 "--speed", "56km/h", "--cfc", "none", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["metrics"]
    assert rows["t_5in"]["unit"] == "s"
    assert rows["time_to_fire"]["value"] == pytest.approx(want - DEPLOY, abs=1e-5)


@pytest.mark.needs_nhtsa
def test_measured_nhtsa_test_time_to_fire() -> None:
    pulse = read_pulse(NHTSA_10146)
    v0 = 57.09 / 3.6  # the EV5's closing speed
    metrics = pulse_metrics(pulse.time, pulse.acceleration, v0)
    want = _trapezoid_root(pulse.time, pulse.acceleration, v0)
    # As for the synthetic pulse: at 10 kHz the two integrations differ by ~1e-6 s.
    assert metrics.t_5in == pytest.approx(want, abs=1e-5)
    assert metrics.time_to_fire == pytest.approx(want - DEPLOY, abs=1e-5)
    assert metrics.time_to_fire is not None
    assert 0.010 < metrics.time_to_fire < 0.030  # a stiff 2018 sedan at 57 km/h


def test_a_closed_form_study_asks_for_the_time_to_fire() -> None:
    # The study machinery (what a Dask worker runs) on two closed-form cases: the metric
    # is a study metric like any other, with its unit, and is brentq's root.
    from crashfmu.studies.evaluate import evaluate_batch, metric_units

    assert metric_units("closed-form")["time_to_fire"] == "s"
    cases = [("a", {"mass": 1500.0, "speed": 13.89, "x_max": 0.636, "e": 0.157}),
             ("b", {"mass": 1400.0, "speed": 15.56, "x_max": 0.6, "e": 0.12})]
    rows = evaluate_batch("closed-form", "closed-form", cases, ["time_to_fire", "t_5in"],
                          1e-4, None)
    for (_, case), row in zip(cases, rows, strict=True):
        assert row["status"] == "ok", row
        want = _loading_phase_root(CrashParameters(**case))
        # The study samples the closed form (its own grid): the metric's cubic between
        # samples against the sine, as above, within 1e-5 s.
        assert row["t_5in"] == pytest.approx(want, abs=1e-5)
        assert row["time_to_fire"] == pytest.approx(want - DEPLOY, abs=1e-5)


def test_a_drop_weight_gets_no_time_to_fire_and_says_why(
        capsys: pytest.CaptureFixture[str]) -> None:
    """``invert --g 9.81 --json`` printed the free impact's 5-30 figures with no word that
    the drop weight's gravity is not in them. A drop weight has no occupant and no
    airbag: no t_5in, no time_to_fire, and the notes say so (in the table too). Without g
    the 5-30 rows are there and the notes are empty."""
    from crashfmu.cli import main

    assert main(["invert", "--g", "9.81", "--json"]) == 0
    drop = json.loads(capsys.readouterr().out)
    assert "time_to_fire" not in drop
    assert "t_5in" not in drop
    assert len(drop["notes"]) == 2
    assert drop["notes"][0].startswith("g = 9.81 m/s2 (a drop weight) is not part of these "
                                       "figures: the closed form is the free impact")
    assert "means nothing for a drop weight" in drop["notes"][1]
    assert main(["invert", "--g", "9.81"]) == 0
    table = capsys.readouterr().out
    assert not [ln for ln in table.splitlines() if ln.split()[:1] in (["t_5in"],
                                                                      ["time_to_fire"])]
    assert "note: no 5-30 rule (t_5in, time_to_fire)" in table
    assert main(["invert", "--json"]) == 0
    vehicle = json.loads(capsys.readouterr().out)
    assert vehicle["notes"] == []
    assert vehicle["time_to_fire"]["unit"] == "s"


def _whole_course_root(speed: float, x_max: float, e: float) -> float:
    """The 127 mm crossing by brentq on the vehicle's displacement written out here for
    every phase of the paper's course: loading (Eq 6), unloading about the residual
    crush x_max (1 - e^2) with amplitude e^2 x_max at omega / e (Eq 7), then free flight
    at -e v. The crossing is bracketed by stepping 0.1 ms until the occupant is ahead."""
    omega = speed / x_max
    t_m = math.pi / (2.0 * omega)
    omega_u = omega / e
    t_end = t_m + math.pi / (2.0 * omega_u)
    residual = x_max * (1.0 - e * e)

    def vehicle_x(t: float) -> float:
        if t <= t_m:
            return (speed / omega) * math.sin(omega * t)
        if t <= t_end:
            return residual + e * e * x_max * math.cos(omega_u * (t - t_m))
        return residual - e * speed * (t - t_end)

    def ahead(t: float) -> float:
        return speed * t - vehicle_x(t) - TRAVEL
    hi = 1e-4
    while ahead(hi) <= 0.0:
        hi += 1e-4
    return float(brentq(ahead, hi - 1e-4, hi, xtol=1e-15, rtol=1e-15))


#: Vehicles from soft and slow to stiff and fast: x_max from 0.1 m (127 mm reached only in
#: unloading or free flight) to 1.2 m, speeds 5-25 m/s, e 0.05-0.4.
VEHICLES = [(speed, x_max, e) for speed in (5.0, 11.1, 15.56, 25.0)
            for x_max in (0.1, 0.15, 0.2, 0.3, 0.6, 1.2) for e in (0.05, 0.12, 0.4)]


def test_the_rule_of_follows_against_an_independent_root() -> None:
    from crashfmu.systems.follows import rule_value
    from crashfmu.systems.ssp import load_system_source

    system = load_system_source(ROOT / "system_models" / "systems"
                                / "BeltAirbagOccupantTwoWay.toml")
    for speed, x_max, e in VEHICLES:
        want = _whole_course_root(speed, x_max, e)
        fire, _ = rule_value("5-30", system, {"vehicle.speed": speed, "vehicle.x_max": x_max,
                                              "vehicle.e": e})
        # Both solve to the last bits of the same equations; 1e-9 s leaves room for the
        # rounding of sin near the root (relative 1e-16 over x_max / v ~ 0.1 s) many
        # times over and is far below the 0.1 ms anyone fires a bag to.
        assert fire == pytest.approx(max(0.0, want - DEPLOY), abs=1e-9), (speed, x_max, e)
    # Slow enough that 127 mm takes over 10 s (66 s at 0.01 m/s, from the loading phase):
    # refused, as the search over the course refused it.
    with pytest.raises(InputError, match="does not move 127 mm within 10 s"):
        rule_value("5-30", system, {"vehicle.speed": 0.01})
