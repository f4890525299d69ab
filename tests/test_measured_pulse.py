"""MeasuredPulse (``crashfmu.model.measured_pulse``): a vehicle moved by a recorded
acceleration table. Its x and v against an independent integration of the same table
(scipy's cumulative_trapezoid twice, on a fine grid that holds every sample and every
communication point), its FMUs built by the project and stepped by real hosts, real
crash records, and hostile tables.
"""

from __future__ import annotations

import dataclasses
import math
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from crashfmu.errors import FmuRefused, InputError
from crashfmu.fmu.build import build_fmu
from crashfmu.fmu.host import FmuInstance
from crashfmu.fmu.measured_pulse import build_measured_pulse, measured_pulse_entry
from crashfmu.model.measured_pulse import (
    MAX_SAMPLES,
    TABLE_RESOURCE,
    MeasuredPulseModel,
    MeasuredPulseParameters,
    decode_table,
    encode_table,
    table_checksum,
    table_from_samples,
)
from crashfmu.pulse.metrics import from_time_zero
from crashfmu.pulse.readers import read_pulse
from crashfmu.pulse.record import Pulse
from crashfmu.registry import entry

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CRASH_SIM = SHARED / "crash-sim"

#: A record with what a real one has: samples before impact, an irregular shape, a first
#: sample after 0 is not the case here (see test_first_sample_after_zero_is_held_back).
_T = np.array([-0.004, -0.002, 0.0, 0.003, 0.0071, 0.012, 0.02, 0.031, 0.045, 0.06, 0.08])
_A = np.array([1.0, -2.0, -5.0, -80.0, -150.0, -310.0, -260.0, -330.0, -120.0, -40.0, 0.0])
_V0 = 13.4


def independent(times: np.ndarray, accelerations: np.ndarray, v0: float,
                at: np.ndarray, scale: float = 1.0
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """x [m] and v [m/s] at the times ``at`` by cumulative_trapezoid twice over a grid
    holding every sample (100 parts to each interval), every time of ``at`` and the
    record's end continued at a = 0; and the bound of the trapezoid's error on x [m].

    With every sample on the grid, the acceleration is linear on each grid interval, so
    the first trapezoid is exact (round-off aside); the second integrates a quadratic, off
    by at most ``T h^2 / 12 max|a'|`` (h the longest grid interval, T the span)."""
    kept = times >= 0.0
    t, a = times[kept], accelerations[kept] * scale
    if t[0] > 0.0:
        t, a = np.concatenate([[0.0], t]), np.concatenate([[a[0]], a])
    parts = np.linspace(0.0, 1.0, 101)[:-1]
    grid = np.concatenate([t[:-1, None] + np.diff(t)[:, None] * parts, t[-1:]], axis=None)
    end = max(float(np.max(at)), float(t[-1]))
    grid = np.unique(np.concatenate([grid, at, np.linspace(t[-1], end, 200)]))
    acc = np.interp(grid, t, a, right=0.0)
    v = v0 + cumulative_trapezoid(acc, grid, initial=0.0)
    x = cumulative_trapezoid(v, grid, initial=0.0)
    slopes = np.abs(np.diff(a) / np.diff(t))
    bound = end * float(np.max(np.diff(grid))) ** 2 / 12.0 * float(np.max(slopes, initial=0.0))
    return np.interp(at, grid, x), np.interp(at, grid, v), bound


def run_fmu(fmu: Path, h: float, stop: float, **parameters: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The FMU's time, x and v at every communication point of step ``h`` [s] (the
    time as the host adds it up), and the messages it logged: an FMI 2.0 FMU through
    crashfmu's fmpy host, an FMI 3.0 one through fmpy.simulate_fmu."""
    if "fmi3" in fmu.parent.name:
        return run_fmi3(fmu, h, stop, **parameters)
    times, xs, vs = [], [], []
    with FmuInstance(fmu, "vehicle") as fmu_instance:
        fmu_instance.initialize(**parameters)
        t = 0.0
        while t <= stop:
            got = fmu_instance.get("x", "v")
            times.append(t)
            xs.append(got["x"])
            vs.append(got["v"])
            fmu_instance.step(h)
            t = fmu_instance.time
        messages = [m.text for m in fmu_instance.messages]
    return np.array(times), np.array(xs), np.array(vs), messages


def run_fmi3(fmu: Path, h: float, stop: float, **parameters: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """As run_fmu, for an FMI 3.0 FMU (fmpy's own master; its times are i h)."""
    from fmpy import simulate_fmu

    messages: list[str] = []

    def log(*args: object) -> None:
        messages.append(str(args[-1]))

    result = simulate_fmu(str(fmu), stop_time=stop, step_size=h, output_interval=h,
                          start_values=parameters, output=["x", "v"], logger=log,
                          debug_logging=False)
    return result["time"], result["x"], result["v"], messages


def run_loop(fmu: Path, h: float, n: int, **parameters: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time, x and v from the C run loop (one native FMI 2.0 unit, n steps of h)."""
    from crashfmu.fmu.runloop import NativeUnit, RunPlan, run_plan

    with NativeUnit(fmu, "vehicle") as unit:
        rows = run_plan(RunPlan([unit], values=[(0, k, v) for k, v in parameters.items()],
                                columns=[(0, "x"), (0, "v")]), n, h)
    return rows[:, 0], rows[:, 1], rows[:, 2]


# ------------------------------------------------------------------------- the physics
@pytest.mark.parametrize("h", [1e-4, 3.7e-4, 2.3e-3, 0.0171])
def test_physics_equals_the_exact_integrals_whatever_the_step(h: float) -> None:
    table = table_from_samples(_T.tolist(), _A.tolist())
    model = MeasuredPulseModel(MeasuredPulseParameters(speed=_V0, scale=1.0), table)
    times, xs, vs = [0.0], [model.x], [model.v]
    while model.time < 0.12:
        model.advance(h)
        times.append(model.time)
        xs.append(model.x)
        vs.append(model.v)
    x, v, bound = independent(_T, _A, _V0, np.array(times))
    # v: the first trapezoid is exact on a linear acceleration, so only round-off of
    # some 10^4 additions of numbers near 15 m/s differs (1e-10 m/s, far above it). x:
    # the trapezoid's own bound (below 1e-9 m here) and the same round-off.
    np.testing.assert_allclose(vs, v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xs, x, rtol=0, atol=2 * bound + 1e-10)


def test_physics_scale_multiplies_the_acceleration() -> None:
    table = table_from_samples(_T.tolist(), _A.tolist())
    model = MeasuredPulseModel(MeasuredPulseParameters(speed=_V0, scale=0.6), table)
    model.at(0.0252)
    x, v, bound = independent(_T, _A, _V0, np.array([0.0252]), scale=0.6)
    assert model.a == pytest.approx(0.6 * np.interp(0.0252, _T, _A), rel=1e-14)
    assert model.v == pytest.approx(v[0], abs=1e-10)
    assert model.x == pytest.approx(x[0], abs=2 * bound + 1e-10)
    assert model.crush == model.x


def test_past_the_end_a_is_zero_and_v_x_go_on_exactly() -> None:
    table = table_from_samples([0.0, 0.01, 0.02], [-100.0, -200.0, -50.0])
    model = MeasuredPulseModel(MeasuredPulseParameters(speed=10.0), table)
    model.at(0.05)
    # By hand: delta-v over the record = 0.01 (-150) + 0.01 (-125) = -2.75 m/s; x at 0.02
    # = 10 (0.02) + X, X = sum of the cubic's pieces: 0.01^2 (2 (-100) - 200)/6 = -6.667e-3
    # and (-1.5) 0.01 + 0.01^2 (2 (-200) - 50)/6 = -0.0225; then 0.03 s at 7.25 m/s.
    assert model.a == 0.0
    assert model.ended
    assert model.v == pytest.approx(7.25, abs=1e-13)
    assert model.x == pytest.approx(0.2 - 0.0066666666666667 - 0.0225 + 0.03 * 7.25,
                                    abs=1e-13)


def test_samples_before_zero_are_dropped() -> None:
    table = table_from_samples(_T.tolist(), _A.tolist())
    assert table.times[0] == 0.0
    assert table.accelerations[0] == -5.0
    assert len(table.times) == int(np.count_nonzero(_T >= 0))


def test_a_record_with_no_sample_at_zero_is_interpolated_there_as_its_metrics_take_it(
        ) -> None:
    # The step of a pulse half a sample after impact: 0 before it, -80 m/s2 from 3 ms on.
    t = [-0.005, -0.001, 0.003, 0.01]
    a = [0.0, 0.0, -80.0, -60.0]
    table = table_from_samples(t, a)
    assert table.times == (0.0, 0.003, 0.01)
    # By hand: zero lies a quarter of the way from -1 ms to 3 ms, so a(0) = -80 / 4 = -20
    # m/s2 (1e-12: three roundings of numbers near 80, some 1e-14).
    assert table.accelerations[0] == pytest.approx(-20.0, abs=1e-12)
    # And it is the record the pulse's metrics take from time zero, to the bit.
    _, a_zero, _ = from_time_zero(np.array(t), np.array(a))
    assert table.accelerations == tuple(a_zero.tolist())


def test_first_sample_after_zero_is_held_back() -> None:
    table = table_from_samples([0.004, 0.01], [-30.0, -60.0])
    assert table.times == (0.0, 0.004, 0.01)
    assert table.accelerations == (-30.0, -30.0, -60.0)
    model = MeasuredPulseModel(MeasuredPulseParameters(speed=5.0), table)
    model.at(0.002)
    assert model.a == -30.0
    assert model.v == pytest.approx(5.0 - 0.06, abs=1e-15)


def test_the_table_file_round_trips() -> None:
    table = table_from_samples(_T.tolist(), _A.tolist(), speed=13.4, mass=1234.0)
    again = decode_table(encode_table(table))
    assert again.times == table.times
    assert again.accelerations == table.accelerations
    assert (again.speed, again.mass) == (13.4, 1234.0)
    assert len(encode_table(table)) == 40 + 16 * len(table.times)


# ------------------------------------------------------------------- hostile tables
def _file(times: list[float], accelerations: list[float], n: int | None = None,
          speed: float = math.nan) -> bytes:
    """A table file written by hand (not by encode_table), with a right checksum."""
    count = len(times) if n is None else n
    body = (b"CFMUPLS1" + struct.pack("<Qdd", count, speed, math.nan)
            + struct.pack(f"<{len(times)}d", *times)
            + struct.pack(f"<{len(accelerations)}d", *accelerations))
    return body + struct.pack("<Q", table_checksum(body))


@pytest.mark.parametrize(("data", "said"), [
    (_file([0.0, 0.01, math.nan], [0.0, 1.0, 2.0]), "must be finite numbers"),
    (_file([0.0, 0.01, 0.02], [0.0, math.inf, 2.0]), "must be finite numbers"),
    (_file([0.0, 0.02, 0.01], [0.0, 1.0, 2.0]), "must increase strictly"),
    (_file([0.0, 0.01, 0.01], [0.0, 1.0, 2.0]), "must increase strictly"),
    (_file([0.001, 0.01], [0.0, 1.0]), "must start at t = 0"),
    (_file([0.0], [0.0]), "2 to 1000000 are allowed"),
    (_file([0.0, 0.01], [0.0, 1.0], n=2**62), "2 to 1000000 are allowed"),
    (_file([0.0, 0.01], [0.0, 1.0], n=MAX_SAMPLES), "truncated or has bytes added"),
    (_file([0.0, 0.01], [0.0, 1.0])[:-1], "truncated or has bytes added"),
    (_file([0.0, 0.01], [0.0, 1.0]) + b"\0", "truncated or has bytes added"),
    (_file([0.0, 0.01], [0.0, 1.0], speed=-3.0), "speed = -3.0 m/s is not allowed"),
    (b"CFMUPLS2" + _file([0.0, 0.01], [0.0, 1.0])[8:], "is not a crashfmu pulse table"),
    (b"", "is not a crashfmu pulse table"),
    # Finite, yet x, v or a would be inf or NaN: an integral, a time step and a slope
    # beyond a double (1e308 m/s2 over 10 ms; 1e300 s; 1 m/s2 over 5e-324 s).
    (_file([0.0, 0.01, 0.02], [0.0, -1e308, -1e308]), "overflows between samples 0 and 1"),
    (_file([0.0, 1e300], [0.0, -1.0]), "overflows between samples 0 and 1"),
    (_file([0.0, 5e-324, 0.01], [0.0, 1.0, 0.0]), "overflows between samples 0 and 1"),
])
def test_hostile_tables_are_refused_in_one_line(data: bytes, said: str) -> None:
    with pytest.raises(InputError, match=said) as caught:
        decode_table(data)
    assert "\n" not in str(caught.value)


def test_a_damaged_table_is_refused_by_its_checksum() -> None:
    data = bytearray(encode_table(table_from_samples([0.0, 0.01], [0.0, -1.0])))
    data[30] ^= 0x01
    with pytest.raises(InputError, match="damaged: its checksum"):
        decode_table(bytes(data))


def test_a_record_with_nothing_after_zero_is_refused() -> None:
    with pytest.raises(InputError, match="no sample at or after time zero"):
        table_from_samples([-0.02, -0.01], [1.0, 2.0])


# ---------------------------------------------------------------------- the FMUs
@pytest.fixture(scope="module")
def synthetic_pulse() -> Pulse:
    return Pulse(time=_T, acceleration=_A, source="a synthetic record", v0=_V0, mass=1180.0)


BUILDS = [("python", 2), ("native", 2), ("native", 3)]


@pytest.fixture(scope="module", params=BUILDS, ids=["python", "native-fmi2", "native-fmi3"])
def any_fmu(request: pytest.FixtureRequest, synthetic_pulse: Pulse,
            tmp_path_factory: pytest.TempPathFactory) -> Path:
    backend, version = request.param
    out = tmp_path_factory.mktemp(f"mp_{backend}_fmi{version}")
    return build_measured_pulse(synthetic_pulse, out, backend=backend, fmi_version=version)


@pytest.fixture(scope="module")
def python_fmu(synthetic_pulse: Pulse, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_measured_pulse(synthetic_pulse, tmp_path_factory.mktemp("mp_python"))


@pytest.fixture(scope="module")
def native_fmu(synthetic_pulse: Pulse, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_measured_pulse(synthetic_pulse, tmp_path_factory.mktemp("mp_native"),
                                backend="native")


@pytest.mark.parametrize("h", [3.7e-4, 2.3e-3])
def test_every_build_equals_the_exact_integrals_at_off_grid_times(
        any_fmu: Path, h: float) -> None:
    times, xs, vs, messages = run_fmu(any_fmu, h, 0.1, scale=0.9)
    x, v, bound = independent(_T, _A, _V0, times, scale=0.9)
    # Tolerances as in the physics test: exact but for round-off, and the trapezoid's bound.
    np.testing.assert_allclose(vs, v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xs, x, rtol=0, atol=2 * bound + 1e-10)
    ends = [m for m in messages if "the record ends" in m]
    assert len(ends) == 1
    assert "the record ends at t = 0.08 s; from there on a = 0" in ends[0]


@pytest.mark.parametrize("h", [3.7e-4, 2.3e-3])
def test_the_c_run_loop_equals_the_exact_integrals(native_fmu: Path, h: float) -> None:
    n = round(0.1 / h)
    times, xs, vs = run_loop(native_fmu, h, n, scale=1.1)
    x, v, bound = independent(_T, _A, _V0, times, scale=1.1)
    np.testing.assert_allclose(vs, v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xs, x, rtol=0, atol=2 * bound + 1e-10)


def test_both_builds_give_the_same_numbers(python_fmu: Path, native_fmu: Path) -> None:
    # The same sums in the same order in Python and C: equal to a few ulp of 1 m.
    _, x_py, v_py, _ = run_fmu(python_fmu, 7e-4, 0.12)
    _, x_c, v_c, _ = run_fmu(native_fmu, 7e-4, 0.12)
    np.testing.assert_allclose(x_c, x_py, rtol=0, atol=1e-14)
    np.testing.assert_allclose(v_c, v_py, rtol=0, atol=1e-13)


@pytest.mark.parametrize("build", ["python_fmu", "native_fmu"])
def test_the_fmu_starts_at_the_tests_speed_and_mass(build: str,
                                                    request: pytest.FixtureRequest) -> None:
    with FmuInstance(request.getfixturevalue(build), "vehicle") as instance:
        start = {v.name: float(v.start) for v in instance.model_description.modelVariables
                 if v.causality == "parameter"}
        instance.initialize()
        got = instance.get("speed", "mass", "v")
    assert start["speed"] == _V0
    assert start["mass"] == 1180.0
    assert got == {"speed": _V0, "mass": 1180.0, "v": _V0}


@pytest.mark.parametrize("build", ["python_fmu", "native_fmu"])
def test_the_fmu_state_restores_the_time_not_the_table(
        build: str, request: pytest.FixtureRequest) -> None:
    with FmuInstance(request.getfixturevalue(build), "vehicle") as instance:
        instance.initialize()
        for _ in range(40):
            instance.step(5e-4)
        saved = instance.get_state()
        before = instance.get("x", "v", "a")
        for _ in range(40):
            instance.step(5e-4)
        instance.set_state(instance.deserialize(instance.serialize(saved)))
        assert instance.get("x", "v", "a") == before


@pytest.mark.parametrize("build", ["python_fmu", "native_fmu"])
def test_a_host_that_rolls_back_hears_of_the_records_end_as_it_was(
        build: str, request: pytest.FixtureRequest) -> None:
    # Whether the end of the record (t = 0.08 s) has been noted is part of the state: a
    # host that rolls back from past the end to 0.05 s and steps past it again hears the
    # warning again, and an instance given a state saved past the end does not hear it a
    # second time. The pythonfmu build kept that flag outside its state: silent after the
    # roll-back, and a fresh instance warned again.
    fmu = request.getfixturevalue(build)

    def ends(instance: FmuInstance, steps: int) -> int:
        heard = len(instance.messages)
        for _ in range(steps):
            instance.step(1e-2)
        return sum("the record ends" in m.text for m in instance.messages[heard:])

    with FmuInstance(fmu, "rolled back") as instance, FmuInstance(fmu, "fresh") as fresh:
        instance.initialize()
        assert ends(instance, 5) == 0
        saved = instance.get_state()
        assert ends(instance, 5) == 1  # to 0.1 s: past the end
        past = instance.serialize(instance.get_state())
        instance.set_state(saved)
        assert ends(instance, 5) == 1  # heard again
        fresh.initialize()
        fresh.set_state(fresh.deserialize(past))
        assert ends(fresh, 3) == 0  # that state had heard it


def test_a_speed_is_needed_when_the_test_states_none(tmp_path: Path) -> None:
    pulse = Pulse(time=_T, acceleration=_A, source="nospeed.csv")
    with pytest.raises(InputError, match=r"nospeed\.csv does not state the impact speed"):
        build_measured_pulse(pulse, tmp_path)
    assert not list(tmp_path.iterdir())


def test_the_cfc_filter_is_applied_first() -> None:
    t = np.arange(-200, 1500) * 1e-4  # time zero a sample of its own
    a = np.where(t > 0, -250.0 * np.sin(np.pi * np.clip(t, 0, 0.1) / 0.1), 0.0)
    a = a + 40.0 * np.sin(2 * np.pi * 900.0 * t)  # ringing a CFC 60 takes out
    source = measured_pulse_entry(Pulse(time=t, acceleration=a, source="s", v0=15.0), cfc=60)
    table = decode_table(dict(source.resources)[TABLE_RESOURCE])
    from crashfmu.pulse.filters import cfc_filter

    filtered = cfc_filter(t, a, 60)
    assert table.accelerations == tuple(filtered[t >= 0])


_HOSTILE = [
    (_file([0.0, 0.02, 0.01], [0.0, 1.0, 2.0]), "measured_pulse.bin: the pulse table's "
     "time goes from 0.02 s to 0.01 s at sample 2: it must increase strictly"),
    (_file([0.0, 0.01, 0.02], [0.0, math.nan, 2.0]), "measured_pulse.bin: the pulse "
     "table's sample 1 is (t = 0.01 s, a = nan m/s2): times and accelerations must be "
     "finite numbers"),
    (_file([0.0, 0.01], [0.0, 1.0], n=2**62), "measured_pulse.bin says it holds "
     "4611686018427387904 samples: 2 to 1000000 are allowed"),
    (_file([0.0, 0.01], [0.0, 1.0])[:-3], "measured_pulse.bin is 69 bytes long, but 2 "
     "samples take 72: it is truncated or has bytes added"),
    (bytes(72), "measured_pulse.bin is not a crashfmu pulse table (format CFMUPLS1): it "
     "does not start with that name"),
    # Finite samples whose integral overflows a double: -1e308 m/s2 for 10 ms.
    (_file([0.0, 0.01, 0.02], [0.0, -1e308, -1e308]), "measured_pulse.bin: the pulse "
     "table overflows between samples 0 and 1 (t = 0.0 to 0.01 s, a = 0.0 to -1e+308 "
     "m/s2): its slope and integrals must be finite numbers"),
]


@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize(("data", "said"), _HOSTILE,
                         ids=["decreasing", "nan", "huge-count", "truncated", "zeros", "overflow"])
def test_an_fmu_with_a_hostile_table_refuses_initialisation_in_one_line(
        backend: str, data: bytes, said: str, tmp_path: Path) -> None:
    hostile = dataclasses.replace(entry("MeasuredPulse"), resources=((TABLE_RESOURCE, data),))
    if backend == "python":
        fmu = build_fmu(hostile, tmp_path)
    else:
        from crashfmu.fmu.native import build_native

        fmu = build_native(hostile, tmp_path)
    with FmuInstance(fmu, "vehicle") as instance, pytest.raises(FmuRefused) as caught:
        instance.initialize_checked({})
    # The same words from both builds (the pythonfmu kit adds that it will refuse every
    # step, as it does for every refusal of its parameters); refused, not crashed.
    assert str(caught.value).removesuffix("; every step will be refused") == (
        f"vehicle: MeasuredPulse refused its parameters: {said}")
    with FmuInstance(fmu, "again") as instance, pytest.raises(FmuRefused, match=said[:40]):
        instance.initialize_checked({})  # the host lives on: a second instance, refused


# ------------------------------------------------------------------ real records
_REAL = [
    pytest.param(SHARED / "nhtsa" / "10146", {}, id="nhtsa-10146",
                 marks=pytest.mark.needs_nhtsa),
    pytest.param(CRASH_SIM / "nhtsa7504_curve94.csv", {"speed": 56.2 / 3.6}, id="7504",
                 marks=pytest.mark.needs_crash_sim),
    pytest.param(CRASH_SIM / "nhtsa7751_curve94.csv", {"speed": 56.1 / 3.6}, id="7751",
                 marks=pytest.mark.needs_crash_sim),
]


@pytest.mark.parametrize(("path", "given"), _REAL)
def test_real_records_equal_their_exact_integrals(path: Path, given: dict[str, float],
                                                  tmp_path: Path) -> None:
    # A record's own speed where it states one (10146), else the test's from its README.
    pulse = read_pulse(path)
    speed = given.get("speed", pulse.v0)
    assert speed is not None
    fmu = build_measured_pulse(pulse, tmp_path, speed=speed)
    times, xs, vs, _ = run_fmu(fmu, 3.3e-4, 0.2)
    x, v, bound = independent(pulse.time, pulse.acceleration, speed, times)
    times_c, xs_c, vs_c = run_loop(
        build_measured_pulse(pulse, tmp_path / "native", speed=speed, backend="native"),
        3.3e-4, 600)
    x_c, v_c, _ = independent(pulse.time, pulse.acceleration, speed, times_c)
    np.testing.assert_allclose(vs_c, v_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs_c, x_c, rtol=0, atol=2 * bound + 1e-9)
    # Some 3,000 samples of up to 1,000 m/s2 and 10^6 m/s3: round-off of the sums near
    # 1e-12 m/s; the trapezoid's bound on x (a few 1e-8 m) from the record's own slopes.
    np.testing.assert_allclose(vs, v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs, x, rtol=0, atol=2 * bound + 1e-9)



def test_a_native_state_holds_no_pointer_and_moves_between_instances(native_fmu: Path) -> None:
    # The table is each instance's own allocation: a state that held its pointer would
    # serialise to other bytes in another instance, and restore a dangling one there.
    saved = []
    for name in ("first", "second"):
        with FmuInstance(native_fmu, name) as instance:
            instance.initialize()
            for _ in range(77):
                instance.step(3e-4)
            saved.append(instance.serialize(instance.get_state()))
            want = instance.get("x", "v", "a")
    assert saved[0] == saved[1]
    with FmuInstance(native_fmu, "third") as instance:
        instance.initialize()
        instance.set_state(instance.deserialize(saved[0]))
        assert instance.get("x", "v", "a") == want
        instance.step(3e-4)  # and it steps on, on its own table
        x, _, bound = independent(_T, _A, _V0, np.array([78 * 3e-4]))
        assert instance.get("x")["x"] == pytest.approx(float(x[0]), abs=2 * bound + 1e-10)


# ------------------------------------------------------- out of floating-point range
_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal"}


def _drive(fmu: Path, folder: Path, h: float, n: int, **values: float
           ) -> tuple[bool, list[tuple[str, float, float, float]], list[tuple[str, str]]]:
    """Instantiate ``fmu`` (FMI 2.0 or 3.0) through fmpy, set ``values``, initialise and
    take up to ``n`` steps of ``h`` [s] (communication points i h), stopping at the first
    step that is not OK or Warning. Returns whether initialisation was refused (its call
    failed, or the FMU logged an ERROR there: the pythonfmu build's way), each step's
    status with x, v and a after it, and the (status, text) of every message logged."""
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    folder = Path(fmpy.extract(str(fmu), str(folder)))
    md = fmpy.read_model_description(str(folder))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    out = [refs["x"], refs["v"], refs["a"]]
    messages: list[tuple[str, str]] = []
    statuses: list[str] = []  # of every call, from fmpy's call logger ("... -> WARNING")
    three = md.fmiVersion.startswith("3")
    if three:
        def log3(_env: object, status: int, _category: bytes, text: bytes) -> None:
            messages.append((_STATUS.get(status, str(status)).upper(), text.decode()))

        slave: Any = FMU3Slave(guid=md.instantiationToken, unzipDirectory=str(folder),
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="m")
        slave.instantiate(loggingOn=True, logMessage=log3)
        setter, getter = slave.setFloat64, slave.getFloat64
    else:
        def log2(_env: object, _name: bytes, status: int, _category: bytes,
                 text: bytes) -> None:
            messages.append((_STATUS.get(status, str(status)).upper(), text.decode()))

        slave = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        callbacks = fmpy.fmi2.fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log2)
        callbacks.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
        slave.instantiate(loggingOn=True, callbacks=callbacks)
        setter, getter = slave.setReal, slave.getReal
    slave.fmiCallLogger = statuses.append
    steps: list[tuple[str, float, float, float]] = []
    refused = False
    try:
        if three:
            slave.enterInitializationMode(startTime=0.0)
        else:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        setter([refs[k] for k in values], list(values.values()))
        heard = len(messages)
        slave.exitInitializationMode()
        refused = any(s == "ERROR" for s, _ in messages[heard:])
    except FMICallException:
        refused = True
    for i in range(0 if refused else n):
        try:
            slave.doStep(i * h, h)
            status = statuses[-1].rsplit(" -> ", 1)[-1].capitalize()
        except FMICallException as error:
            status = _STATUS[error.status]
        x, v, a = getter(out)
        steps.append((status, x, v, a))
        if status not in ("Ok", "Warning"):
            break
    slave.freeInstance()
    return refused, steps, messages


def _expected_refusal(fmu: Path, **values: float) -> str:
    """What the Python model says of ``values`` on the record inside ``fmu``."""
    import zipfile

    with zipfile.ZipFile(fmu) as archive:
        table = decode_table(archive.read(f"resources/{TABLE_RESOURCE}"))
    assert table.speed is not None
    assert table.mass is not None  # the synthetic pulse states both
    given = {"speed": table.speed, "mass": table.mass, **values}
    with pytest.raises(InputError) as caught:
        MeasuredPulseModel(MeasuredPulseParameters(**given), table)
    return str(caught.value)


def test_a_scale_the_record_overflows_with_is_refused_at_initialisation(
        any_fmu: Path, tmp_path: Path) -> None:
    # The vendor's case (mp_scale.py): scale = 1e308 on a record of |a| up to 330 m/s2
    # gave OK and then a = -inf and v = -inf at OK steps.
    said = _expected_refusal(any_fmu, scale=1e308)
    assert said.startswith("scale = 1e+308 is not allowed: the record scaled by it leaves "
                           "floating-point range (its largest |a| is 330.0 m/s2")
    assert said.endswith("scale must be a finite number >= 0 below about 5.45e+305")
    refused, steps, messages = _drive(any_fmu, tmp_path, 1e-3, 5, scale=1e308)
    assert refused
    assert steps == []
    # The same words from every build (the kit adds that every step will be refused).
    assert any(status == "ERROR" and said in text for status, text in messages), messages


def test_a_step_whose_outputs_would_not_be_finite_is_refused(any_fmu: Path,
                                                             tmp_path: Path) -> None:
    # speed = 1.7e308 m/s is allowed and finite over the record's 0.08 s; x = speed t
    # passes DBL_MAX = 1.797e308 m at t = 1.057 s, the 106th step of 10 ms. Below 1e305
    # the scale keeps a, v and x finite (refused above, see the test before).
    refused, steps, messages = _drive(any_fmu, tmp_path, 1e-2, 200, speed=1.7e308,
                                      scale=1e305)
    assert not refused
    *taken, (last, x, v, a) = steps
    assert all(math.isfinite(q) for _, *values in taken for q in values)
    assert all(status in ("Ok", "Warning") for status, *_ in taken)
    assert len(taken) == 105
    pythonfmu = "python" in any_fmu.parent.name
    assert last == ("Discard" if pythonfmu else "Error")  # pythonfmu has no fmi2Error
    assert all(map(math.isfinite, (x, v, a)))  # the state before the refused step
    said = [text for status, text in messages if status == "ERROR"]
    assert len(said) == 1
    # The time as each build adds it up: the native one from the host's points, the
    # Python one by its own sum of steps (1.0600000000000007 s or so).
    assert re.search(r"a step of 0\.01 s to t = 1\.0[56]\d* s drives the vehicle beyond "
                     r"floating-point range \(x = inf m", said[0]), said


def test_the_step_that_warns_of_the_records_end_returns_warning(any_fmu: Path,
                                                                 tmp_path: Path) -> None:
    # The record ends at t = 0.08 s; the 9th step of 10 ms (to 0.09 s) is the first past
    # it, and the only one that logs the warning. FMI: a call that logs a warning returns
    # fmi2Warning (fmi3Warning). pythonfmu's do_step can only say OK or Discard, so its
    # build logs the warning with OK (docs/fmu.md, "The pythonfmu build's own deviations").
    _, steps, messages = _drive(any_fmu, tmp_path, 1e-2, 12)
    warned = [text for status, text in messages if status == "WARNING"]
    assert len(warned) == 1
    assert "the record ends at t = 0.08 s" in warned[0]
    statuses = [status for status, *_ in steps]
    assert len(statuses) == 12  # every step taken
    noted = "Ok" if "python" in any_fmu.parent.name else "Warning"
    assert statuses == ["Ok"] * 8 + [noted] + ["Ok"] * 3
