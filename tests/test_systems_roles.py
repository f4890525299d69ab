"""crashfmu.systems.roles and the torso-pelvis systems it was made for (issue 30): every
engine and both builds give the same run, the container FMU too; the metrics found by
role; the defaults against the published ranges for a Hybrid III 50th in a 56 km/h
full-frontal test; parameters by component.name."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crashfmu.systems.master import run_python_master, system_fmus
from crashfmu.systems.run import metric_table, run_system
from crashfmu.systems.ssp import read_ssp

TWO_WAY = "TorsoPelvisRestraintTwoWay"
ONE_WAY = "TorsoPelvisRestraintOneWay"

#: The scale of each kind of column, for tolerances relative to it: lengths 1 m, speeds
#: 20 m/s, accelerations 600 m/s2 (60 g), forces 20 kN, times 0.1 s, fills 1.
_SCALES = {"m": 1.0, "m/s": 20.0, "m/s2": 600.0, "N": 2e4, "s": 0.1, "1": 1.0, "": 1.0}


def _scale(system_ssp: Path, column: str) -> float:
    from crashfmu.systems.run import record_units

    return _SCALES[record_units(read_ssp(system_ssp), ("time", column))[column]]


def _gap(a: np.ndarray, b: np.ndarray, ssp: Path) -> dict[str, float]:
    """Each column's largest difference over its scale."""
    return {c: float(np.max(np.abs(a[c] - b[c]))) / _scale(ssp, c)
            for c in (a.dtype.names or ())[1:]}


@pytest.mark.slow
@pytest.mark.parametrize("name", [ONE_WAY, TWO_WAY])
def test_every_engine_gives_the_same_run(native_dir: Path, name: str) -> None:
    ssp = native_dir / f"{name}.ssp"
    native = run_system(ssp, engine="native", scheme="resolved").record
    fmpy = run_system(ssp, engine="fmpy", scheme="resolved").record
    # The C master runs the fmpy master's own plan: the same FMI calls, the same bits.
    assert native.dtype.names == fmpy.dtype.names
    for column in native.dtype.names or ():
        assert np.array_equal(native[column], fmpy[column]), column
    # libcosim exchanges once per step (Jacobi) and shows nothing before its first step:
    # against the C master under Jacobi from t = step on. 1e-12 of each column's scale:
    # the same FMUs and scheme, so only the order of floating-point sums may differ.
    jacobi = run_system(ssp, engine="native", scheme="jacobi").record
    libcosim = run_system(ssp, engine="libcosim").record
    assert libcosim.dtype.names == jacobi.dtype.names
    # Whole nanoseconds against the step's multiples: the same points, to rounding.
    np.testing.assert_allclose(libcosim["time"], jacobi["time"][1:], rtol=0, atol=1e-12)
    gaps = _gap(libcosim, jacobi[1:], ssp)
    assert max(gaps.values()) < 1e-12, gaps


@pytest.mark.slow
def test_the_pythonfmu_build_gives_the_native_run(fmu_dir: Path, native_dir: Path) -> None:
    # The same equations in Python and in C (e^x as 1 + expm1(x) in C): 1e-9 of each
    # column's scale, far below a wrong law and above what a rounding difference grows to
    # through 1500 steps of the belts' limiters and the contacts' thresholds.
    python = run_system(fmu_dir / f"{TWO_WAY}.ssp", engine="fmpy", scheme="resolved").record
    native = run_system(native_dir / f"{TWO_WAY}.ssp", engine="fmpy",
                        scheme="resolved").record
    gaps = _gap(python, native, native_dir / f"{TWO_WAY}.ssp")
    assert max(gaps.values()) < 1e-9, gaps


@pytest.mark.slow
def test_libcosim_records_every_output_of_a_system_with_no_record(native_dir: Path) -> None:
    # The torso-pelvis systems list no [record]: a run records every output as
    # component.variable, on libcosim too (it recorded nothing but the time before, and
    # then could not read CrashPulse's Integer phase as a Real).
    ssp = native_dir / f"{ONE_WAY}.ssp"
    libcosim = run_system(ssp, engine="libcosim", stop=0.01).record
    fmpy = run_system(ssp, engine="fmpy", scheme="jacobi", stop=0.01).record
    assert libcosim.dtype.names == fmpy.dtype.names
    assert "vehicle.phase" in (libcosim.dtype.names or ())
    assert np.array_equal(libcosim["vehicle.phase"], fmpy["vehicle.phase"][1:])


@pytest.mark.slow
def test_the_two_way_system_as_one_container_fmu(native_dir: Path) -> None:
    # fmpy's container of the native FMUs against the fmpy master, resolved: the same
    # FMUs in the same order of evaluation, so round-off at most (1e-12 of each column's
    # scale). The Integer phase comes out as an Integer (a Real before: fmi2GetReal
    # failed). One parameter changed through the container's own configuration.
    from fmpy import simulate_fmu

    container = native_dir / f"{TWO_WAY}.fmu"
    result = simulate_fmu(str(container), stop_time=0.15, step_size=1e-4,
                          output_interval=1e-4,
                          start_values={"shoulder_belt.load_limit": 4.0e3})
    with system_fmus(native_dir / f"{TWO_WAY}.ssp") as (bound, fmus):
        system = bound.with_parameters({"shoulder_belt.load_limit": 4.0e3})
        master = run_python_master(system, fmus, scheme="resolved")
    assert len(result) == len(master)
    gaps = _gap(result, master, native_dir / f"{TWO_WAY}.ssp")
    assert max(gaps.values()) < 1e-12, gaps
    assert np.max(master["shoulder_belt.F"]) == pytest.approx(4.0e3, rel=1e-12)


@pytest.fixture(scope="module")
def default_run(native_dir: Path) -> tuple[np.ndarray, dict[str, float | None]]:
    run = run_system(native_dir / f"{TWO_WAY}.ssp", engine="native", scheme="resolved")
    return run.record, run.metrics


def test_the_defaults_land_in_the_published_ranges(
        default_run: tuple[np.ndarray, dict[str, float | None]]) -> None:
    # Issue 30's ranges for a Hybrid III 50th in a 56 km/h full-frontal rigid-barrier test
    # (system_models/systems/README.md gives them with their sources): chest 3 ms clip
    # 30-60 g, chest excursion 0.20-0.55 m, shoulder belt 3-9 kN, knee (a femur-load proxy)
    # below 10 kN, the FMVSS 208 femur limit.
    _, metrics = default_run
    assert 30.0 <= metrics["chest_clip_3ms"] <= 60.0  # type: ignore[operator]
    assert 0.20 <= metrics["chest_excursion"] <= 0.55  # type: ignore[operator]
    assert 3e3 <= metrics["shoulder_belt_peak_force"] <= 9e3  # type: ignore[operator]
    assert metrics["knee_peak_force"] < 10e3  # type: ignore[operator]


def test_the_metrics_are_found_by_role_with_the_issues_names(
        native_dir: Path, default_run: tuple[np.ndarray, dict[str, float | None]]) -> None:
    record, metrics = default_run
    names = set(metric_table(read_ssp(native_dir / f"{TWO_WAY}.ssp")))
    assert {"chest_peak_deceleration", "chest_clip_3ms", "chest_excursion",
            "pelvis_excursion", "shoulder_belt_peak_force", "lap_belt_peak_force",
            "knee_peak_force", "airbag_peak_force", "shoulder_belt_energy_share",
            "lap_belt_energy_share", "airbag_energy_share", "knee_energy_share",
            "shoulder_belt_engage_time", "lap_belt_engage_time", "airbag_contact_time",
            "knee_contact_time"} <= names
    assert set(metrics) == names
    # Each from its columns, written out here (not the code's own path): the largest
    # chest and pelvis excursions and forces, to the bit.
    x_vehicle = record["vehicle.x"]
    assert metrics["chest_excursion"] == np.max(record["occupant.x_torso"] - x_vehicle)
    assert metrics["pelvis_excursion"] == np.max(record["occupant.x_pelvis"] - x_vehicle)
    assert metrics["chest_peak_deceleration"] == pytest.approx(
        -np.min(record["occupant.a_torso"]) / 9.80665, rel=1e-15)
    for component in ("shoulder_belt", "lap_belt", "airbag", "knee"):
        assert metrics[f"{component}_peak_force"] == np.max(record[f"{component}.F"])
    # Each first time lies within the step before the first sample with force (located
    # within the step, not at the next communication point).
    t = record["time"]
    for component, first in (("shoulder_belt", "engage_time"), ("lap_belt", "engage_time"),
                             ("airbag", "contact_time"), ("knee", "contact_time")):
        acting = int(np.flatnonzero(record[f"{component}.F"] > 0.0)[0])
        located = metrics[f"{component}_{first}"]
        assert located is not None
        assert t[acting - 1] <= located <= t[acting], component
    # The restraints that hold the torso took the chest's load, those on the pelvis its.
    shares = [metrics[f"{c}_energy_share"] for c in ("shoulder_belt", "lap_belt",
                                                      "airbag", "knee")]
    assert all(s is not None and 0.0 < s < 1.0 for s in shares)


def test_the_figure_draws_the_bodies_and_forces(tmp_path: Path, native_dir: Path) -> None:
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system",
                           str(native_dir / f"{ONE_WAY}.ssp"), "--out", str(out),
                           "--stop", "0.1"],
                          capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (out / f"{ONE_WAY}.png").stat().st_size > 20_000
    assert "no figure" not in done.stdout


_BEHIND = re.compile(r"the (\w+) goes (\d+) mm behind its seated position \(from (\d+) "
                     r"ms, deepest at (\d+) ms\): the occupant model has no seat back")


def test_a_body_that_goes_behind_its_seated_position_is_said(native_dir: Path) -> None:
    # (a restraint engineer) In the default 150 ms run the chest ended 82 mm behind where
    # it sat, through a seat back the models do not have, and nothing said so: the
    # figure's excursion went below zero as if that were a motion an occupant makes.
    run = run_system(native_dir / f"{TWO_WAY}.ssp", engine="native")
    said = {m[1]: (int(m[2]), int(m[3])) for n in run.notes if (m := _BEHIND.match(n))}
    assert set(said) == {"chest", "pelvis"}, run.notes
    # Against the monolithic model (one ODE of the same laws, solve_ivp): the note's depth
    # [mm] within 1.5 mm (its rounding to a mm, and twice the 0.6 mm the coupled run at
    # 0.1 ms and the monolithic model differ by, measured), its first time [ms] within
    # 1 ms (its rounding, one 0.1 ms step, and the 0.2 ms measured between the two).
    from crashfmu.systems.roles import layout_of
    from crashfmu.verify.monolithic import integrate

    layout = layout_of(run.system)
    assert layout is not None
    reference = integrate(run.system, run.record["time"])
    for body in layout.bodies:
        relative = reference[body.x] - reference[layout.x_vehicle]
        behind = np.flatnonzero(relative < -1e-3)
        depth, start = said[body.name]
        assert abs(depth - (-relative.min() * 1e3)) < 1.5, body.name
        assert abs(start - reference["time"][behind[0]] * 1e3) < 1.0, body.name
    # A run whose bodies stay in front of where they sat says nothing of it: the one-way
    # system's 100 ms (its excursions are at their largest; the reference agrees).
    early = run_system(native_dir / f"{ONE_WAY}.ssp", engine="native", stop=0.1)
    assert not [n for n in early.notes if "behind its seated position" in n]
    mono = integrate(early.system, early.record["time"])
    one_way = layout_of(early.system)
    assert one_way is not None
    assert all(np.min(mono[b.x] - mono[one_way.x_vehicle]) > -1e-3 for b in one_way.bodies)


def test_a_record_without_what_the_figure_draws_says_so_and_draws_none(
        tmp_path: Path, native_dir: Path) -> None:
    # A user's copy of the system that records two columns only: the run, its CSV and JSON
    # are written, and the figure is left out with the reason, where it raised numpy's
    # "no field of name" out of the command before.
    import dataclasses

    from crashfmu.systems.ssp_writer import write_ssp

    bound = read_ssp(native_dir / f"{ONE_WAY}.ssp")
    narrow = dataclasses.replace(bound, name="NarrowRecord", record={
        "x_torso": ("occupant", "x_torso"), "x_vehicle": ("vehicle", "x")})
    fmus = {model: native_dir / f"{model}.fmu" for model in set(bound.components.values())}
    ssp = write_ssp(narrow, fmus, tmp_path / "NarrowRecord.ssp")
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system", str(ssp),
                           "--out", str(out), "--stop", "0.05"],
                          capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "no figure: this run does not record vehicle a" in done.stdout, done.stdout
    assert (out / "NarrowRecord.csv").is_file()
    assert (out / "NarrowRecord.json").is_file()
    assert not (out / "NarrowRecord.png").exists()


def test_a_parameter_is_set_by_component_name_with_its_unit(native_dir: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system",
                           str(native_dir / f"{TWO_WAY}.ssp"), "--json",
                           "--set", "shoulder_belt.load_limit=4kN"],
                          capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    payload = json.loads(done.stdout)
    assert payload["parameters"]["shoulder_belt.load_limit"] == 4000.0
    # The limiter holds the belt at its limit: the peak is the limit, to rounding.
    assert payload["metrics"]["shoulder_belt_peak_force"]["value"] == pytest.approx(
        4000.0, rel=1e-12)
    refused = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system",
                              str(native_dir / f"{TWO_WAY}.ssp"),
                              "--set", "lap_belt.load_limt=4kN"],
                             capture_output=True, text=True, check=False, timeout=300)
    assert refused.returncode == 2
    assert refused.stderr.count("\n") == 1
    assert "did you mean lap_belt.load_limit?" in refused.stderr


def _excursion_errors(record: np.ndarray, reference: np.ndarray) -> list[float]:
    """The chest's and the pelvis's excursion and the torso's velocity: the co-simulated
    run's largest difference from the reference over the reference's own largest value."""
    errors = []
    for column, relative in (("occupant.x_torso", True), ("occupant.x_pelvis", True),
                             ("occupant.v_torso", False)):
        got = record[column] - (record["vehicle.x"] if relative else 0.0)
        want = reference[column] - (reference["vehicle.x"] if relative else 0.0)
        errors.append(float(np.max(np.abs(got - want)) / np.max(np.abs(want))))
    return errors


@pytest.mark.slow
def test_the_coupled_run_converges_to_the_monolithic_model(native_dir: Path) -> None:
    # Issue 30: within 1 % of the system integrated as one ODE (the laws composed by
    # crashfmu.verify.monolithic.integrate, solve_ivp with its events: not the FMUs' code)
    # at a step of 5e-5 s, and first order: halving the step halves the error (a ratio
    # of 1.6 to 2.5 allows the limiters' and contacts' switching within a step).
    from crashfmu.verify import monolithic

    ssp = native_dir / f"{TWO_WAY}.ssp"
    errors = {}
    for step in (1e-4, 5e-5):
        run = run_system(ssp, engine="native", scheme="resolved", step=step)
        reference = monolithic.integrate(read_ssp(ssp), run.record["time"])
        errors[step] = _excursion_errors(run.record, reference)
    assert max(errors[5e-5]) < 0.01, errors
    for coarse, fine in zip(errors[1e-4], errors[5e-5], strict=True):
        assert 1.6 < coarse / fine < 2.5, errors


def test_the_shipped_study_names_the_systems_metrics_by_role() -> None:
    # A study of the torso-pelvis system may ask for its metrics by role (before, a study
    # of any system knew only the lumped occupant's SYSTEM_METRICS and refused these).
    from crashfmu.studies.study_file import read_study_file

    study = Path(__file__).parents[1] / "studies" / \
        "chest_clip_over_load_limit_and_fire_time.toml"
    fields = read_study_file(study)
    assert "chest_clip_3ms" in repr(fields)
    assert "shoulder_belt.load_limit" in repr(fields)


# ------------------------------------------------ the lumped occupant's systems, by role
#: The systems of the lumped Occupant (one mass, its one body named "occupant").
LUMPED = ("BeltedOccupantOneWay", "BeltedOccupantTwoWay", "BeltAirbagOccupantOneWay",
          "BeltAirbagOccupantTwoWay")


def test_every_shipped_system_is_laid_out_by_role() -> None:
    # The lumped occupant's systems too (they had no layout: their metrics and figure
    # read a table of record columns, RESTRAINTS, which a new restraint was not in).
    from crashfmu.registry import system_sources
    from crashfmu.systems.roles import layout_of
    from crashfmu.systems.ssp import load_system_source

    systems = {p.stem: load_system_source(p) for p in system_sources()}
    assert set(LUMPED) <= set(systems)
    layouts = {name: layout_of(system) for name, system in systems.items()}
    assert all(layout is not None for layout in layouts.values()), layouts
    lumped = layouts["BeltAirbagOccupantTwoWay"]
    assert lumped is not None
    assert [b.name for b in lumped.bodies] == ["occupant"]
    assert [(r.component, r.force, r.body) for r in lumped.restraints] == [
        ("belt", "belt_force", "occupant"), ("airbag", "airbag_force", "occupant")]


@pytest.mark.parametrize("name", ["BeltAirbagOccupantTwoWay", ONE_WAY])
def test_a_subset_of_the_metrics_is_the_same_values_as_all(native_dir: Path,
                                                           name: str) -> None:
    """A study asks for a few metrics (``wanted``): only those are computed and given,
    each the same to the bit as when every metric is (exact equality, no tolerance: the
    same operations on the same record). Every metric alone, and a study's three; on a
    one-body occupant (energy split, ride-down) and a two-body one."""
    from crashfmu.systems.run import metrics_of

    run = run_system(native_dir / f"{name}.ssp", engine="native", scheme="resolved")
    every = metrics_of(run.system, run.record)
    assert len(every) >= 8
    assert sum(v is not None for v in every.values()) >= 8
    for metric, value in every.items():
        why: list[str] = []
        alone = metrics_of(run.system, run.record, why, wanted=[metric])
        assert list(alone) == [metric]
        assert alone[metric] == value, metric  # None stays None, and says why
        assert (value is None) == bool(why), (metric, why)
    few = [m for m in every if m.endswith(("_peak_deceleration", "_excursion",
                                           "_energy_share"))][:3]
    assert len(few) == 3
    assert metrics_of(run.system, run.record, wanted=few) == {m: every[m] for m in few}
    # A name the system has not is no metric of it: given as nothing, not computed.
    assert metrics_of(run.system, run.record, wanted=["no_such_metric"]) == {}


@pytest.fixture(scope="module")
def lumped_run(native_dir: Path) -> object:
    return run_system(native_dir / "BeltAirbagOccupantTwoWay.ssp", engine="native",
                      scheme="resolved")


def test_the_lumped_occupants_metrics_by_role_equal_numpy_on_the_record(
        lumped_run: object) -> None:
    from crashfmu.systems.run import SystemRun, metric_table

    assert isinstance(lumped_run, SystemRun)
    record, metrics = lumped_run.record, lumped_run.metrics
    # The names by role (issue 28 section 6): body "occupant", components belt, airbag.
    assert list(metrics) == [
        "occupant_peak_deceleration", "occupant_clip_3ms", "occupant_excursion",
        "belt_peak_force", "belt_engage_time", "airbag_peak_force", "airbag_contact_time",
        "belt_energy_share", "airbag_energy_share", "restraint_work_error",
        "vehicle_max_crush", "ride_down_efficiency"]
    # The lumped occupant's load is a whole body's, and its descriptions say so.
    table = metric_table(lumped_run.system)
    for name in ("occupant_peak_deceleration", "occupant_clip_3ms"):
        assert "a whole-body value" in table[name][1]
        assert "not a dummy's chest" in table[name][1]
    # Numpy on the record, not the metrics' code: the same arrays' largest values, to
    # the bit. The excursion also equals the belt's own excursion output, which the old
    # max_excursion read: the belt takes the same difference of the same two inputs.
    excursion = record["x_occupant"] - record["x_vehicle"]
    assert metrics["occupant_excursion"] == np.max(excursion)
    assert metrics["occupant_excursion"] == np.max(record["excursion"])
    assert metrics["belt_peak_force"] == np.max(record["belt_force"])
    assert metrics["airbag_peak_force"] == np.max(record["airbag_force"])
    assert metrics["vehicle_max_crush"] == np.max(record["crush"])
    assert metrics["occupant_peak_deceleration"] == pytest.approx(
        -np.min(record["a_occupant"]) / 9.80665, rel=1e-15)  # one division's rounding
    assert metrics["belt_engage_time"] == record["belt_engage_time"][-1]
    assert metrics["airbag_contact_time"] == record["airbag_contact_time"][-1]
    # The energy split, integrated here by np.trapezoid to the sample before rest plus the
    # piece to the rest time found by np.interp (linear in v), the power there linear too.
    # The metric scales the last interval's trapezoid instead: they differ by at most
    # |p1 - p0| h / 8 over that one interval, F dv h / 8 ~ 23 kN x 0.05 m/s x 1e-4 s / 8
    # ~ 1.5e-2 J of 9.4 kJ, under 2e-6 of the energy: 1e-5 is a few times that.
    t, v_o, v_v = record["time"], record["v_occupant"], record["v_vehicle"]
    end = int(np.flatnonzero(v_o <= 0.0)[0])
    t_rest = float(np.interp(0.0, [v_o[end], v_o[end - 1]], [t[end], t[end - 1]]))

    def work(power: np.ndarray) -> float:
        last = float(np.interp(t_rest, t[end - 1:end + 1], power[end - 1:end + 1]))
        return float(np.trapezoid(power[:end], t[:end])
                     + 0.5 * (power[end - 1] + last) * (t_rest - t[end - 1]))

    energy = 0.5 * 77.7 * 15.56 ** 2  # the occupant's bound mass and speed
    belt = work(record["belt_force"] * v_o)
    bag = work(record["airbag_force"] * v_o)
    force = record["belt_force"] + record["airbag_force"]
    assert metrics["belt_energy_share"] == pytest.approx(belt / (belt + bag), abs=1e-5)
    assert metrics["airbag_energy_share"] == pytest.approx(bag / (belt + bag), abs=1e-5)
    assert metrics["restraint_work_error"] == pytest.approx((belt + bag) / energy - 1.0,
                                                            abs=1e-5)
    assert metrics["ride_down_efficiency"] == pytest.approx(work(force * v_v) / energy,
                                                            abs=1e-5)


def test_an_old_metric_name_still_works_and_says_its_new_name(
        lumped_run: object, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from crashfmu.cli import main
    from crashfmu.studies.study_file import read_study_file
    from crashfmu.systems.run import SystemRun

    assert isinstance(lumped_run, SystemRun)
    metrics = lumped_run.metrics
    renamed = {"max_excursion": "occupant_excursion", "peak_belt_force": "belt_peak_force",
               "peak_airbag_force": "airbag_peak_force"}
    for old, new in renamed.items():
        # A library lookup: the new metric's value, with a warning naming the new name.
        with pytest.warns(DeprecationWarning, match=f"'{old}' is now '{new}'"):
            assert metrics[old] == metrics[new]
        with pytest.warns(DeprecationWarning, match=f"'{old}' is now '{new}'"):
            assert metrics.get(old) == metrics[new]
        assert old not in metrics  # listed (and written to JSON) by the new name only
    with pytest.raises(KeyError):
        metrics["no_such_metric"]  # an unknown name is still unknown
    # A study file naming the old names: read as the new ones, with the warning.
    study = tmp_path / "old_names.toml"
    study.write_text('model = "BeltAirbagOccupantTwoWay.ssp"\n'
                     'metrics = ["max_excursion", "peak_belt_force", "peak_airbag_force", '
                     '"occupant_clip_3ms"]\n[vary]\n"belt.slack" = [0.1, 0.12]\n')
    with pytest.warns(DeprecationWarning, match="accepted until crashfmu 0.3") as caught:
        fields = read_study_file(study)
    assert [str(w.message).split(";")[0] for w in caught] == [
        f"metric {old!r} is now {new!r}" for old, new in renamed.items()]
    assert fields["metrics"] == ("occupant_excursion", "belt_peak_force",
                                 "airbag_peak_force", "occupant_clip_3ms")
    # crashfmu sweep says so on stderr (here a study refused later, for its step, so that
    # nothing runs): the note, then the refusal.
    bad = tmp_path / "old_names_bad_step.toml"
    bad.write_text(study.read_text().replace("[vary]", "step = -1.0\n[vary]"))
    # (The DeprecationWarning is for library callers; the command prints the note.)
    with pytest.warns(DeprecationWarning, match="accepted until crashfmu 0.3"):
        assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert ("crashfmu sweep: note: metric 'max_excursion' is now 'occupant_excursion'; "
            "'max_excursion' is accepted until crashfmu 0.3") in err
    # An old name where its new one is no metric of the system is refused as unknown.
    torso = tmp_path / "torso.toml"
    torso.write_text('model = "TorsoPelvisRestraintTwoWay.ssp"\nmetrics = ["max_excursion"]'
                     '\n[vary]\n"shoulder_belt.load_limit" = [4e3, 5e3]\n')
    with pytest.raises(ValueError, match="max_excursion: no such metric"):
        read_study_file(torso)


def test_a_new_restraint_in_a_lumped_system_gets_its_metric_and_figure_line(
        tmp_path: Path) -> None:
    # A restraint model made here, in a folder of its own (the airbag's law and spec
    # under another name, as a user's new model would come): registered, put into the
    # belted system on the occupant's second force input, and nothing else changed.
    # Integrated as one ODE (crashfmu.verify.monolithic: the laws, no FMU needed).
    import dataclasses
    import shutil

    from crashfmu import registry
    from crashfmu.registry import ModelEntry, register
    from crashfmu.systems.roles import layout_of
    from crashfmu.systems.run import SystemRun, metric_table, metrics_of, write_system_run
    from crashfmu.systems.ssp import load_system_source
    from crashfmu.verify.monolithic import integrate

    folder = tmp_path / "knee_bolster"
    folder.mkdir()
    shutil.copy(registry.MODELS["Airbag"].path() / "airbag_law.py", folder / "law.py")
    spec = dataclasses.replace(registry.MODELS["Airbag"].spec, name="KneeBolster")
    assert spec.role == "restraint"
    register(ModelEntry(spec, folder, "slave.py", law="law.py"))
    try:
        belted = load_system_source(Path(__file__).parents[1] / "system_models" / "systems"
                                    / "BeltedOccupantTwoWay.toml")
        wires = [(("vehicle", "x"), ("bolster", "x_vehicle")),
                 (("vehicle", "v"), ("bolster", "v_vehicle")),
                 (("occupant", "x"), ("bolster", "x_occupant")),
                 (("occupant", "v"), ("bolster", "v_occupant")),
                 (("bolster", "F"), ("occupant", "F_airbag"))]
        system = dataclasses.replace(
            belted, name="BeltedWithBolster",
            components={**belted.components, "bolster": "KneeBolster"},
            connections=(*belted.connections, *wires),
            record={**belted.record, "bolster_force": ("bolster", "F")},
            parameters={**belted.parameters, "bolster.fire_time": 0.0,
                        "bolster.gap": 0.2})
        layout = layout_of(system)
        assert layout is not None
        assert "bolster_peak_force" in metric_table(system)
        record = integrate(system, np.arange(0, 1501) * 1e-4)
        metrics = metrics_of(system, record)
        # Its peak force, from the record by numpy; it does take load (gap 0.2 m, less
        # than the belted occupant's ~0.49 m excursion).
        peak, share = metrics["bolster_peak_force"], metrics["bolster_energy_share"]
        belt = metrics["belt_energy_share"]
        assert peak == np.max(record["bolster_force"])
        assert peak is not None
        assert peak > 0.0
        # Its share of the work beside the belt's: the two add up to 1 (round-off).
        assert share is not None
        assert belt is not None
        assert share + belt == pytest.approx(1.0, abs=1e-12)
        # And its line in the figure, which is drawn.
        from crashfmu.figures import role_lines

        assert ("restraint force", "bolster (on the occupant)", "bolster_force") in \
            role_lines(layout)
        run = SystemRun(system, "monolithic", "one ODE", 1e-4, record, metrics, [])
        paths = write_system_run(run, tmp_path / "out")
        assert paths["png"].stat().st_size > 20_000
    finally:
        del registry.MODELS["KneeBolster"]


def test_a_restraint_left_out_of_the_layout_is_said_not_dropped(native_dir: Path,
                                                                tmp_path: Path) -> None:
    """A restraint is laid out when its force goes into the occupant and it reads a body's
    displacement; the belted system with the occupant's x no longer connected to the belt
    lost the belt from its metrics and figure without a word."""
    import dataclasses

    from crashfmu.systems.ssp_writer import write_ssp

    source = native_dir / "BeltedOccupantOneWay.ssp"
    system = read_ssp(source)
    cut = tuple(c for c in system.connections if c != (("occupant", "x"),
                                                        ("belt", "x_occupant")))
    assert len(cut) == len(system.connections) - 1  # the connection the test means
    with system_fmus(source) as (_, fmus):
        paths = {model: fmus[c] for c, model in system.components.items()}
        ssp = write_ssp(dataclasses.replace(system, connections=cut), paths,
                        tmp_path / "cut.ssp")
    run = run_system(ssp, engine="fmpy")
    said = [n for n in run.notes if n.startswith("belt: a restraint")]
    assert said == ["belt: a restraint, but it reads no body's displacement of the occupant, "
                    "so it has no metrics and no line in the figure"]
    assert "belt_peak_force" not in run.metrics
    # The shipped system, connected, has no such note.
    assert not any(n.startswith("belt: a restraint") for n in
                   run_system(source, engine="fmpy").notes)


def test_a_largest_excursion_the_run_ends_before_is_none_and_says_why(
        native_dir: Path) -> None:
    # (an engineer's 5 kN limiter at 56 km/h) The "largest" excursion was the one at the
    # run's end, 1.35 m at 150 ms, with the occupant still moving forward at 8.9 m/s;
    # the run to 400 ms finds 1.94 m. Now it is none, with the reason, as the energy
    # metrics of a body that does not come to rest are.
    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    limited = {"belt.load_limit": 5e3, "belt.fire_time": 0.012}
    short = run_system(ssp, engine="native", stop=0.15, overrides=limited)
    assert short.metrics["occupant_excursion"] is None
    note = next(n for n in short.notes if n.startswith("occupant_excursion"))
    assert "the occupant still moves forward relative to the vehicle at the run's end" in note
    assert "at 150 ms" in note
    assert "--stop" in note
    record = short.record
    at_end = float(record["x_occupant"][-1] - record["x_vehicle"][-1])
    longer = run_system(ssp, engine="native", stop=0.4, overrides=limited)
    largest = longer.metrics["occupant_excursion"]
    assert largest is not None
    assert largest > at_end + 0.1  # beyond the run's end by more than 100 mm (1.94 m
    #                                against 1.35 m when it was found)
    # The default belt holds the occupant within 150 ms: its largest is found there, and
    # it is the largest of the record (the occupant comes back from it).
    held = run_system(ssp, engine="native", stop=0.15)
    excursion = np.asarray(held.record["x_occupant"] - held.record["x_vehicle"])
    assert held.metrics["occupant_excursion"] == float(np.max(excursion))
    assert int(np.argmax(excursion)) < excursion.size - 1


def test_the_reasons_metrics_of_gives_are_the_notes_own_and_name_the_callers_stop(
        native_dir: Path) -> None:
    # (a review) A study's case took why a metric has no value from the run's printed
    # notes, parsed back apart: a rewording of the notes would have dropped it silently.
    # metrics_of now gives the reasons by metric (``reasons``), the same ones the notes
    # word; a reason a longer run removes names what sets the run's end (``stop``),
    # --stop unless the caller says otherwise. A 20 ms run of the belt and airbag: two
    # reasons for two metrics each, and an excursion the run ends before.
    from crashfmu.systems.metrics import reason_notes
    from crashfmu.systems.run import metrics_of

    run = run_system(native_dir / "BeltAirbagOccupantTwoWay.ssp", engine="native",
                     stop=0.02)
    notes: list[str] = []
    reasons: dict[str, str] = {}
    found = metrics_of(run.system, run.record, notes, reasons=reasons)
    assert set(reasons) == {m for m, v in found.items() if v is None}
    assert notes == reason_notes(reasons)
    assert ("belt_energy_share, airbag_energy_share: none, a body does not come to rest "
            "within the run") in notes
    assert reasons["occupant_excursion"].endswith(
        "the largest lies beyond the run (run longer: --stop)")
    theirs: dict[str, str] = {}
    assert metrics_of(run.system, run.record, reasons=theirs, stop="the study's stop") == found
    assert theirs["occupant_excursion"] == reasons["occupant_excursion"].replace(
        "--stop", "the study's stop")
    assert {m: r for m, r in theirs.items() if m != "occupant_excursion"} == {
        m: r for m, r in reasons.items() if m != "occupant_excursion"}
