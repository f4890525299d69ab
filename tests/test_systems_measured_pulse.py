"""Systems on a measured pulse (``crashfmu.systems.measured_pulse``, ``crashfmu build
--pulse``): only one-way systems take one, a two-way system is refused naming its twin,
and a co-simulated sled run agrees with the monolithic integration of the same record.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import brentq

from crashfmu.cli import main
from crashfmu.errors import InputError
from crashfmu.model.measured_pulse import TABLE_RESOURCE, decode_table, table_from_samples
from crashfmu.project import build_pulse_systems
from crashfmu.pulse.metrics import pulse_metrics
from crashfmu.pulse.readers import read_pulse
from crashfmu.registry import system_sources
from crashfmu.systems.measured_pulse import (
    check_one_way,
    five_thirty_fire_time,
    one_way_systems,
    with_measured_pulse,
)
from crashfmu.systems.ssp import load_system_source, read_ssp

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pulses" / "synthetic_56kmh.csv"
SYSTEMS = {load_system_source(p).name: load_system_source(p) for p in system_sources()}


@pytest.mark.parametrize("name", [n for n in SYSTEMS if n.endswith("TwoWay")])
def test_a_two_way_system_is_refused_naming_its_one_way_twin(name: str) -> None:
    twin = name.removesuffix("TwoWay") + "OneWay"
    with pytest.raises(InputError) as caught:
        check_one_way(SYSTEMS[name])
    said = str(caught.value)
    assert said.startswith(f"{name} is a two-way system (")
    assert "-> vehicle.F_ext" in said
    assert said.endswith(f"a measured pulse cannot take the restraints' loads; use its "
                         f"one-way twin {twin}")
    assert "\n" not in said


def test_the_one_way_systems_are_those_with_nothing_into_the_vehicle() -> None:
    by_hand = {n for n, s in SYSTEMS.items()
               if not any(to[0] == "vehicle" for _, to in s.connections)}
    assert {s.name for s in one_way_systems()} == by_hand
    assert by_hand == {n for n in SYSTEMS if n.endswith("OneWay")}


def test_with_measured_pulse_keeps_what_the_pulse_has_and_binds_the_5_30_rule() -> None:
    t = np.arange(0, 1201) * 1e-4
    a = -250.0 * np.sin(np.pi * np.minimum(t, 0.1) / 0.1) * (t <= 0.1)
    table = table_from_samples(t.tolist(), a.tolist(), speed=15.0, mass=1400.0)
    system = with_measured_pulse(SYSTEMS["BeltAirbagOccupantOneWay"], table)
    assert system.components["vehicle"] == "MeasuredPulse"
    assert system.name == "BeltAirbagOccupantOneWayMeasuredPulse"
    vehicle = system.bound("vehicle")
    assert vehicle == {"speed": 15.0, "mass": 1400.0}  # x_max and e went
    assert system.parameters["occupant.speed"] == 15.0
    assert system.follows == {"occupant.speed": "vehicle.speed"}
    # The 5-30 rule by hand: v0 t - x(t) = 127 mm, x by the trapezoid twice on a 1e-6 s
    # grid (error far below 1e-9 m), less 30 ms.
    fine = np.linspace(0.0, 0.1, 100001)
    v = 15.0 + cumulative_trapezoid(np.interp(fine, t, a), fine, initial=0.0)
    x = cumulative_trapezoid(v, fine, initial=0.0)
    t_5in = brentq(lambda s: 15.0 * s - float(np.interp(s, fine, x)) - 0.127, 1e-3, 0.1)
    # 1e-7 s: the grid's interpolation of x, some 1e-10 m at 10 m/s of relative speed.
    assert system.parameters["airbag.fire_time"] == pytest.approx(t_5in - 0.03, abs=1e-7)


@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_the_built_systems_fire_time_is_the_pulse_metrics_time_to_fire(scale: float) -> None:
    # A record sampled every ms from -0.5 ms, so no sample at impact, and a pulse that
    # starts there at full strength: where the table's a(0) differs from the record's,
    # the 5-30 time differs by some 0.1 ms.
    t = -0.0005 + 1e-3 * np.arange(151)
    a = np.where((t > 0.0) & (t < 0.08), -250.0, 0.0)
    table = table_from_samples(t.tolist(), a.tolist(), speed=15.0)
    shown = pulse_metrics(t, a * scale, 15.0).time_to_fire  # what a sled run prints
    assert shown is not None
    assert shown > 0.0
    # 1e-12 s: scaling before or after the interpolation at zero differs by one rounding
    # of a(0) (some 1e-14 m/s2), which moves the 127 mm crossing by far less; the two
    # definitions the project had differed by 1e-4 s.
    assert five_thirty_fire_time(table, 15.0, scale) == pytest.approx(shown, abs=1e-12)


def test_a_record_too_short_for_the_5_30_rule_has_no_fire_time_in_either_command() -> None:
    # 20 ms at -50 m/s2 from 15 m/s: the occupant gains 0.5 (50) (0.02)^2 = 10 mm on the
    # vehicle within the record, short of 127 mm.
    t = np.linspace(0.0, 0.02, 21)
    a = np.full_like(t, -50.0)
    assert pulse_metrics(t, a, 15.0).time_to_fire is None
    with pytest.raises(InputError, match="does not move 127 mm relative to the vehicle "
                                         "within it"):
        five_thirty_fire_time(table_from_samples(t.tolist(), a.tolist()), 15.0)


def test_crashfmu_build_pulse_writes_the_fmu_and_the_one_way_systems(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build", "--pulse", str(EXAMPLE), "--speed", "56km/h", "--mass", "1650",
                 "--cfc", "60", "--out", str(tmp_path)]) == 0
    said = capsys.readouterr().out
    assert "speed 15.56 m/s (--speed), filter: CFC 60 applied" in said
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "MeasuredPulse.fmu" in names
    assert [n for n in names if n.endswith(".ssp")] == sorted(
        f"{s.name}MeasuredPulse.ssp" for s in one_way_systems())
    system = read_ssp(tmp_path / "BeltedOccupantOneWayMeasuredPulse.ssp")
    assert system.components["vehicle"] == "MeasuredPulse"
    assert system.bound("vehicle")["speed"] == pytest.approx(56 / 3.6, rel=1e-15)


def test_crashfmu_build_pulse_refuses_a_pulse_without_a_speed_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build", "--pulse", str(EXAMPLE), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"crashfmu build: {EXAMPLE} does not state the impact speed: give --speed "
                   f"(e.g. --speed 50km/h)")
    assert not (tmp_path / "out").exists()


# ------------------------------------------- Checked: a sled run against the monolithic
#: The records, with the speed where the file states none (the test's README's).
_PATHS = {"10146": (SHARED / "nhtsa" / "10146", None),
          "7504": (SHARED / "crash-sim" / "nhtsa7504_curve94.csv", 56.2 / 3.6)}
_RECORDS = [pytest.param("10146", marks=pytest.mark.needs_nhtsa, id="nhtsa-10146"),
            pytest.param("7504", marks=pytest.mark.needs_crash_sim, id="7504")]
_COLUMNS = ("x_vehicle", "v_vehicle", "x_occupant", "v_occupant", "excursion")


@pytest.fixture(scope="module")
def sled_builds(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, str], Path]:
    """A record's MeasuredPulse and one-way systems by backend, each built once."""
    built: dict[tuple[str, str], Path] = {}

    def folder(backend: str, name: str) -> Path:
        if (backend, name) not in built:
            path, speed = _PATHS[name]
            out = tmp_path_factory.mktemp(f"sled_{backend}_{name}")
            build_pulse_systems(read_pulse(path), out, backend=backend, speed=speed)
            built[backend, name] = out
        return built[backend, name]

    return folder


@pytest.mark.slow
@pytest.mark.parametrize(("backend", "engine"), [
    ("python", "fmpy"), ("python", "libcosim"),
    ("native", "fmpy"), ("native", "libcosim"), ("native", "native")])
@pytest.mark.parametrize("name", _RECORDS)
def test_a_sled_run_agrees_with_the_monolithic_integration_of_its_record(
        sled_builds: Callable[[str, str], Path], backend: str, engine: str, name: str) -> None:
    from crashfmu.systems.run import run_system
    from crashfmu.verify.monolithic import integrate

    folder = sled_builds(backend, name)
    ssp = folder / "BeltedOccupantOneWayMeasuredPulse.ssp"
    run = run_system(ssp, engine=engine, step=5e-5)
    import zipfile

    with zipfile.ZipFile(folder / "MeasuredPulse.fmu") as fmu:
        table = decode_table(fmu.read(f"resources/{TABLE_RESOURCE}"))
    # The monolithic model at the run's own times (libcosim's start at its first step).
    times = run.record["time"]
    grid = np.unique(np.concatenate([[0.0], times]))
    mono = integrate(read_ssp(ssp), grid,
                     records={"vehicle": (table.times, table.accelerations)})
    rows = np.searchsorted(grid, times)
    for column in _COLUMNS:
        got, want = run.record[column], mono[column][rows]
        # The 0.5 %: of each history's largest magnitude. The motions are
        # continuous, so the coupling's lag of a step shows as some 1e-4 of them.
        assert np.max(np.abs(got - want)) <= 0.005 * np.max(np.abs(want)), column
    # The belt force jumps where the pretensioner fires: a step of lag (libcosim's Jacobi
    # coupling) moves the jump by 5e-5 s and differs there by the whole jump, so the force
    # is held to 0.5 % by its peak and its impulse, not sample by sample.
    got, want = run.record["belt_force"], mono["belt_force"][rows]
    assert np.max(got) == pytest.approx(np.max(want), rel=0.005)
    assert np.trapezoid(got, times) == pytest.approx(np.trapezoid(want, times), rel=0.005)
