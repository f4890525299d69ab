"""The occupants' native FMUs as FMI 2.0 and 3.0 Model Exchange: an importer's own solver
(fmpy's CVode and its explicit Euler) integrates the bodies' x, v, with the restraint
forces held constant, against the exact solution of the model's equations for those
inputs (each model's README), written here without the FMU. And the knee contact's,
which has no continuous state: its event indicators, with its inputs held constant and
with the body moving into it at a constant rate, against its law written here.

The Co-Simulation interface of the same FMUs is that of tests/test_conformance.py and the
models' own tests, unchanged.
"""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from scipy.linalg import expm

from crashfmu.fmu.native import build_natives
from crashfmu.fmu.native3 import build_natives3

#: The models of this file, each built once per FMI version.
MODELS = ("Occupant", "TorsoPelvisOccupant", "Contact")


@pytest.fixture(scope="module")
def builds2(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The models' native FMI 2.0 builds (CS and ME in one FMU), by name."""
    return dict(zip(MODELS, build_natives(MODELS, tmp_path_factory.mktemp("me2")),
                    strict=True))


@pytest.fixture(scope="module")
def builds3(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The models' native FMI 3.0 builds (CS and ME in one FMU), by name."""
    return dict(zip(MODELS, build_natives3(MODELS, tmp_path_factory.mktemp("me3")),
                    strict=True))


@pytest.fixture(params=["2.0", "3.0"])
def builds(request: pytest.FixtureRequest) -> dict[str, Path]:
    """Each FMI version's builds in turn."""
    return dict(request.getfixturevalue("builds2" if request.param == "2.0" else "builds3"))


def _description(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def _simulate(fmu: Path, start: dict[str, float], outputs: list[str], stop: float,
              **options: object) -> np.ndarray:
    """Model Exchange with fmpy, the inputs held at their start values throughout."""
    return fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop,
                             output=outputs, start_values=start, **options)


#: What each model's description must declare beside Co-Simulation: the states of its
#: derivatives, in order, with the derivatives' units, and its count of event indicators.
#: The Occupant's law is one smooth equation, linear in the inputs: no change of law, so
#: no indicators; its states are the body's x and v. The torso-pelvis occupant is linear in
#: its states and inputs, the spine pushing and pulling alike: no indicators either; its
#: states are both bodies' x and v. The Contact's force is a law on the present inputs: no
#: state, and three indicators (the gap, pushing, crushing at the limit).
INTERFACES = {
    "Occupant": (["x", "v"], ["m/s", "m/s2"], 0),
    "TorsoPelvisOccupant": (["x_torso", "v_torso", "x_pelvis", "v_pelvis"],
                            ["m/s", "m/s2", "m/s", "m/s2"], 0),
    "Contact": ([], [], 3),
}


@pytest.mark.parametrize("name", MODELS)
def test_each_model_carries_both_interfaces_with_its_states_and_indicators(
        builds: dict[str, Path], name: str) -> None:
    states, units, indicators = INTERFACES[name]
    fmu = builds[name]
    root = _description(fmu)
    assert root.find("ModelExchange") is not None
    assert root.find("CoSimulation") is not None
    model = fmpy.read_model_description(str(fmu))
    assert model.numberOfEventIndicators == indicators
    assert model.numberOfContinuousStates == len(states)
    derivatives = [d.variable for d in model.derivatives]
    assert [d.derivative.name for d in derivatives] == states
    assert [(d.name, d.unit) for d in derivatives] == [
        (f"der({state})", unit) for state, unit in zip(states, units, strict=True)]
    assert fmpy.validation.validate_fmu(str(fmu)) == []


# ------------------------------------------------------------------ Occupant
#: (mass kg, speed m/s, F_belt N, F_airbag N): the 50th-percentile occupant on a belt at
#: its limiter's force, the 5th-percentile one on belt and airbag, the 95th at a high
#: belt load and a rearward start, and free flight (no restraint at all).
OCCUPANT_CASES = [(77.7, 13.89, 4000.0, 0.0), (49.0, 15.6, 2500.0, 3000.0),
                  (101.0, -2.0, 6000.0, 2000.0), (77.7, 13.89, 0.0, 0.0)]
OCCUPANT_STOP = 0.15  # s: a crash's whole restraint phase


def _occupant_exact(case: tuple[float, float, float, float], t: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """m x'' = -(F_belt + F_airbag) from x = 0, v = speed, the forces constant: the
    parabola x = v0 t - F t^2 / (2 m), v = v0 - F t / m."""
    mass, speed, belt, airbag = case
    accel = -(belt + airbag) / mass
    return speed * t + 0.5 * accel * t * t, speed + accel * t


def _occupant_start(case: tuple[float, float, float, float]) -> dict[str, float]:
    mass, speed, belt, airbag = case
    return {"mass": mass, "speed": speed, "F_belt": belt, "F_airbag": airbag}


@pytest.mark.parametrize("case", OCCUPANT_CASES)
def test_occupant_cvode_follows_the_exact_solution(builds: dict[str, Path],
                                                   case: tuple[float, float, float, float]
                                                   ) -> None:
    # CVode at a relative tolerance of 1e-10 (absolute: 1e-10 of the nominals, 1 m and
    # the speed) keeps each step's error below 1e-10 of a metre-sized x; over the run
    # the errors add up to some of that (measured: 7e-11 m), so 1e-9 m. v is linear in
    # t, which every order of CVode's BDF integrates exactly: only rounding is left
    # (measured 2e-14 m/s); held to the same 1e-9, a tenth of the tolerance times the
    # speed. A wrong law has no room: a mass 1 % off moves x at 0.15 s by 0.6 mm.
    result = _simulate(builds["Occupant"], _occupant_start(case), ["x", "v", "a"],
                       OCCUPANT_STOP, relative_tolerance=1e-10, output_interval=1e-3)
    x, v = _occupant_exact(case, result["time"])
    assert np.max(np.abs(result["x"] - x)) < 1e-9
    assert np.max(np.abs(result["v"] - v)) < 1e-9
    # a = -F / m, from the inputs alone: one rounding of the division.
    mass, _speed, belt, airbag = case
    assert np.allclose(result["a"], -(belt + airbag) / mass, rtol=1e-15, atol=0.0)
    assert result["time"][-1] == pytest.approx(OCCUPANT_STOP, abs=1e-12)


def test_occupant_euler_converges_at_first_order(builds: dict[str, Path]) -> None:
    # Explicit Euler on x'' = a (constant): v is exact (linear in t) and
    # x_n = v0 t - a t^2 / 2 + a h t / 2, a global error of exactly a h t / 2 (Euler's
    # x lags the parabola by half a step of v). So halving the step halves the error: a
    # ratio of 2 to rounding (1e-6 of it: the errors are about 1e-3 m, their rounding
    # from the sum of 1500 steps about 1e-13 m; measured, 2 to 6e-11).
    case = OCCUPANT_CASES[1]
    errors = []
    for step in (4e-4, 2e-4, 1e-4):
        result = _simulate(builds["Occupant"], _occupant_start(case), ["x", "v"],
                           OCCUPANT_STOP, solver="Euler", step_size=step,
                           output_interval=step)
        x, v = _occupant_exact(case, result["time"])
        assert np.max(np.abs(result["v"] - v)) < 1e-10  # exact to rounding
        errors.append(np.max(np.abs(result["x"] - x)))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(abs(r - 2.0) < 2e-6 for r in ratios), (errors, ratios)
    # ... and the error itself is a h t / 2 at the end, h = 1e-4 s.
    mass, _speed, belt, airbag = case
    assert errors[2] == pytest.approx((belt + airbag) / mass * 1e-4 * OCCUPANT_STOP / 2,
                                      rel=1e-6)


# ------------------------------------------------------------------ TorsoPelvisOccupant
#: (torso_mass kg, pelvis_mass kg, spine_stiffness N/m, spine_damping N s/m, speed m/s,
#: F_shoulder, F_airbag, F_lap, F_knee N): the defaults on shoulder and lap belts (8.2
#: Hz, 51 % of critical), belts, airbag and bolster together, an over-damped spine
#: (damping 2.6 times critical) and an undamped one.
TORSO_PELVIS_CASES = [
    (45.0, 32.7, 50000.0, 1000.0, 13.89, 4000.0, 0.0, 3000.0, 0.0),
    (45.0, 32.7, 50000.0, 1000.0, 15.6, 3000.0, 2500.0, 2000.0, 4000.0),
    (40.0, 25.0, 20000.0, 3000.0, 13.89, 5000.0, 0.0, 1000.0, 0.0),
    (50.0, 40.0, 80000.0, 0.0, 17.8, 2000.0, 1000.0, 6000.0, 0.0),
]
TORSO_PELVIS_STATES = INTERFACES["TorsoPelvisOccupant"][0]


def _torso_pelvis_exact(case: tuple[float, ...], t: np.ndarray) -> np.ndarray:
    """The README's two equations with the forces constant, from both bodies at x = 0
    with ``speed``: linear, so z' = A z for z = (x_torso, v_torso, x_pelvis, v_pelvis, 1)
    and z(t) = expm(A t) z(0) exactly (to the matrix exponential's rounding). Rows: the
    states in that order, columns: the times."""
    m_t, m_p, k, c, speed, shoulder, airbag, lap, knee = case
    on_torso, on_pelvis = shoulder + airbag, lap + knee
    a = np.array([
        [0.0, 1.0, 0.0, 0.0, 0.0],
        # m_t x_t'' = -(F_T + k (x_t - x_p) + c (v_t - v_p))
        [-k / m_t, -c / m_t, k / m_t, c / m_t, -on_torso / m_t],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        # m_p x_p'' = -F_P + k (x_t - x_p) + c (v_t - v_p)
        [k / m_p, c / m_p, -k / m_p, -c / m_p, -on_pelvis / m_p],
        [0.0, 0.0, 0.0, 0.0, 0.0],
    ])
    z0 = np.array([0.0, speed, 0.0, speed, 1.0])
    return np.stack([expm(a * time) @ z0 for time in t], axis=1)[:4]


def _torso_pelvis_start(case: tuple[float, ...]) -> dict[str, float]:
    names = ("torso_mass", "pelvis_mass", "spine_stiffness", "spine_damping", "speed",
             "F_shoulder", "F_airbag", "F_lap", "F_knee")
    return dict(zip(names, case, strict=True))


@pytest.mark.parametrize("case", TORSO_PELVIS_CASES)
def test_torso_pelvis_cvode_follows_the_exact_solution(builds: dict[str, Path],
                                                       case: tuple[float, ...]) -> None:
    # CVode at a relative tolerance of 1e-10 (absolute: 1e-10 of the nominals, 1 m and
    # the speed) bounds each step's error, not the sum: over 0.15 s, one and a half
    # periods of the spine's oscillation, the errors add up, most where the spine is
    # undamped and nothing decays (measured: up to 7e-9 m and 4.3e-7 m/s, there). So
    # 1e-7 m, and for v the bound for CrashPulse, 1e-5 m/s. A wrong law has no
    # room: a spine 1 % stiffer moves the torso against the pelvis by about a millimetre.
    result = _simulate(builds["TorsoPelvisOccupant"], _torso_pelvis_start(case),
                       [*TORSO_PELVIS_STATES, "a_torso", "a_pelvis"], OCCUPANT_STOP,
                       relative_tolerance=1e-10, output_interval=1e-3)
    exact = _torso_pelvis_exact(case, result["time"])
    x_bound, v_bound = 1e-7, 1e-5
    for row, name in enumerate(TORSO_PELVIS_STATES):
        error = np.max(np.abs(result[name] - exact[row]))
        assert error < (x_bound if name.startswith("x") else v_bound), (name, error)
    # The accelerations are the equations' right-hand sides at the integrated states, so
    # they are held to what the states' bounds allow: the spine force's error, k times
    # two positions' and c times two velocities' errors, over the lighter mass.
    m_t, m_p, k, c, _speed, shoulder, airbag, lap, knee = case
    spine = k * (exact[0] - exact[2]) + c * (exact[1] - exact[3])
    a_bound = 2.0 * (k * x_bound + c * v_bound) / min(m_t, m_p)
    assert np.max(np.abs(result["a_torso"] + (shoulder + airbag + spine) / m_t)) < a_bound
    assert np.max(np.abs(result["a_pelvis"] - (spine - lap - knee) / m_p)) < a_bound


def test_torso_pelvis_euler_converges_at_first_order(builds: dict[str, Path]) -> None:
    # Explicit Euler's global error is O(h): halving the step halves it, to within its
    # O(h^2) part, of the order of omega h (at most 2 % here, the spine's 51 rad/s and
    # h = 4e-4 s), so each ratio within 1.9 to 2.1 (measured: 2 to 1e-6).
    case = TORSO_PELVIS_CASES[0]
    errors = []
    for step in (4e-4, 2e-4, 1e-4):
        result = _simulate(builds["TorsoPelvisOccupant"], _torso_pelvis_start(case),
                           TORSO_PELVIS_STATES, OCCUPANT_STOP, solver="Euler",
                           step_size=step, output_interval=step)
        exact = _torso_pelvis_exact(case, result["time"])
        errors.append(max(np.max(np.abs(result[name] - exact[row]))
                          for row, name in enumerate(TORSO_PELVIS_STATES)
                          if name.startswith("x")))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.9 < r < 2.1 for r in ratios), (errors, ratios)


# ------------------------------------------------------------------ Contact (the knee)
#: Contact's defaults (its README): gap 0.08 m, stiffness 2e5 N/m, damping 1e3 N s/m,
#: force_limit 6e3 N.
GAP, STIFFNESS, DAMPING, LIMIT = 0.08, 2e5, 1e3, 6e3
CONTACT_OUTPUTS = ["F", "penetration", "contact_time"]


def _event_indicators(fmu: Path, folder: Path, start: dict[str, float]) -> list[float]:
    """The indicators after initialisation with ``start`` set, read through fmpy's
    Model Exchange binding of the FMU's version (FMI 2.0 names them no variables)."""
    model = fmpy.read_model_description(str(fmu))
    fmpy.extract(str(fmu), str(folder))
    refs = {v.name: v.valueReference for v in model.modelVariables}
    common = {"guid": model.guid, "unzipDirectory": str(folder), "instanceName": "probe",
              "modelIdentifier": model.modelExchange.modelIdentifier}
    if model.fmiVersion == "2.0":
        instance: Any = fmpy.fmi2.FMU2Model(**common)
        instance.instantiate()
        instance.setupExperiment(startTime=0.0)
    else:
        instance = fmpy.fmi3.FMU3Model(**common)
        instance.instantiate()
    instance.enterInitializationMode()
    if model.fmiVersion == "2.0":
        instance.setReal([refs[n] for n in start], list(start.values()))
    else:
        instance.setFloat64([refs[n] for n in start], list(start.values()))
    instance.exitInitializationMode()
    count = model.numberOfEventIndicators
    values = (ctypes.c_double * count)()
    instance.getEventIndicators(values, count)
    instance.terminate()
    instance.freeInstance()
    return list(values)


def _contact_law(excursion: float, rate: float) -> tuple[float, float, float, bool]:
    """The README's law: (penetration p, the law k p + c p', F, whether it pushes now or
    at once, the excursion going on at its rate: contact_time's rule)."""
    p = excursion - GAP
    law = STIFFNESS * p + DAMPING * rate
    force = min(LIMIT, max(0.0, law)) if p > 0.0 else 0.0
    return p, law, force, force > 0.0 or (p == 0.0 and rate > 0.0)


#: (x_vehicle m, v_vehicle m/s, x_body m, v_body m/s), held constant: short of the gap,
#: in contact and pushing, in contact and crushing at the limit, in contact but moving
#: away fast enough that the law would pull (F = 0), exactly at the gap moving in (F = 0,
#: pushing at once) and exactly at the gap moving out (never).
CONSTANT_INPUTS = [(0.30, 8.0, 0.35, 9.0), (0.30, 8.0, 0.40, 8.5), (0.30, 8.0, 0.45, 9.0),
                   (0.30, 8.0, 0.385, 0.0), (0.0, 8.0, 0.08, 9.0), (0.0, 8.0, 0.08, 7.0)]


@pytest.mark.parametrize("inputs", CONSTANT_INPUTS)
def test_contact_with_constant_inputs_follows_its_law(builds: dict[str, Path],
                                                       inputs: tuple[float, ...],
                                                       tmp_path: Path) -> None:
    # With the inputs constant nothing crosses: the indicators keep the signs of the law
    # at those inputs, F is the law's, and contact_time is 0 where the contact pushes
    # from the start or at once (the initial event) and -1 where it never does. The FMU forms
    # p = (x_body - x_vehicle) - gap as the law does, so the values agree to a few
    # roundings of the inputs' sizes (1e-12 m, and k times that, 1e-6 N).
    x_vehicle, v_vehicle, x_body, v_body = inputs
    start = {"x_vehicle": x_vehicle, "v_vehicle": v_vehicle, "x_body": x_body,
             "v_body": v_body}
    result = _simulate(builds["Contact"], start, CONTACT_OUTPUTS, 0.01,
                       relative_tolerance=1e-10, output_interval=1e-3)
    p, law, force, pushes = _contact_law(x_body - x_vehicle, v_body - v_vehicle)
    assert np.allclose(result["penetration"], p, rtol=0, atol=1e-12)
    assert np.allclose(result["F"], force, rtol=0, atol=1e-6)
    assert np.all(result["contact_time"] == (0.0 if pushes else -1.0))
    touching = p > 0.0
    gap, push, limit = _event_indicators(builds["Contact"], tmp_path, start)
    assert gap == pytest.approx(p, rel=0, abs=1e-12)
    assert push == pytest.approx(law if touching else 1.0, rel=0, abs=1e-6)
    assert limit == pytest.approx(LIMIT - law if touching else 1.0, rel=0, abs=1e-6)


def test_contact_events_where_the_gap_closes_and_the_limit_is_reached(
        builds: dict[str, Path]) -> None:
    # The pelvis moves into the bolster at a constant 1.7 m/s relative to the vehicle:
    # x_body = 1.7 t prescribed (fmpy interpolates it linearly between its two samples,
    # exact for a line), x_vehicle = 0, v_body = 1.7. The gap closes at t = gap / 1.7,
    # where the law pushes at once (c 1.7 = 1.7 kN just past it), so contact_time is that
    # time (CVode stops where p is 0, and p = 0 moving in is the contact's beginning);
    # the law reaches the limit where k p + c 1.7 = 6 kN, p = 0.0215 m, at
    # t = (gap + 0.0215) / 1.7. Neither is on the 1 ms output grid: only the indicators
    # make CVode stop there. Its root finding locates a crossing to about 1e-14 s; 1e-9 s
    # (as for CrashPulse's separation) leaves room for the input's interpolation.
    rate, stop = 1.7, 0.1
    signals = np.array([(0.0, 0.0, 0.0, 0.0, rate), (stop, 0.0, 0.0, rate * stop, rate)],
                       dtype=[("time", np.float64), ("x_vehicle", np.float64),
                              ("v_vehicle", np.float64), ("x_body", np.float64),
                              ("v_body", np.float64)])
    result = fmpy.simulate_fmu(
        str(builds["Contact"]), fmi_type="ModelExchange", stop_time=stop,
        relative_tolerance=1e-10, output_interval=1e-3, record_events=True, input=signals,
        output=CONTACT_OUTPUTS)
    closes = GAP / rate
    crushes = (GAP + (LIMIT - DAMPING * rate) / STIFFNESS) / rate
    assert abs(result["contact_time"][-1] - closes) < 1e-9
    assert np.all(result["contact_time"][result["time"] < closes - 1e-9] == -1.0)
    # The first output at the limit is the crushing event's own.
    at_limit = result["time"][np.flatnonzero(result["F"] == LIMIT)[0]]
    assert abs(at_limit - crushes) < 1e-9
    # In between and after, F is the law at the inputs of each output time (its
    # rounding: k times 1e-16 m of the excursion's, and the interpolation's, 1e-6 N).
    forces = [_contact_law(rate * t, rate)[2] for t in result["time"]]
    assert np.allclose(result["F"], forces, rtol=0, atol=1e-6)
