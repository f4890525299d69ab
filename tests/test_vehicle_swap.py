"""A vehicle FMU given by its file in a system's place (``crashfmu system --vehicle``,
``crashfmu.systems.vehicle_swap``): one-way and two-way, every engine that can host it,
checked before the run, and the issue's system target on a real test (issue 32).
"""

from __future__ import annotations

import dataclasses
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from crashfmu.cli import main
from crashfmu.errors import InputError
from crashfmu.fmu.native import build_native
from crashfmu.registry import MODELS, ModelEntry
from crashfmu.systems.run import run_system
from crashfmu.systems.ssp import load_system_source

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CURVE_93 = SHARED / "nhtsa" / "10146" / "v10146.093"
EV5_10146 = SHARED / "nhtsa" / "10146" / "v10146.EV5"
#: NHTSA 10146's closing speed and test weight, from the data folder's README (its table).
SPEED_10146 = 57.09 / 3.6
MASS_10146 = 1719.0
STANDARD_GRAVITY = 9.80665  # m/s^2 per g (the channel file is in G's)
SYSTEMS = Path(__file__).resolve().parents[1] / "system_models" / "systems"


def crashpulse_entry(**defaults: float) -> ModelEntry:
    """CrashPulse's entry with other start values for some parameters."""
    base = MODELS["CrashPulse"]
    table = {name: (dataclasses.replace(p, default=defaults[name]) if name in defaults
                    else p) for name, p in base.spec.parameters.items()}
    return dataclasses.replace(base, spec=dataclasses.replace(base.spec, parameters=table))


def built_crashpulse(out: Path, **defaults: float) -> Path:
    """A native CrashPulse.fmu whose start values are ``defaults`` (the rest its own)."""
    out.mkdir(parents=True, exist_ok=True)
    return build_native(crashpulse_entry(**defaults), out)


def the_system_s_vehicle(name: str) -> dict[str, float]:
    """The vehicle's values a system's source binds (mass, speed, x_max, e)."""
    system = load_system_source(SYSTEMS / f"{name}.toml")
    return system.bound("vehicle")


def description_of(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read("modelDescription.xml").decode()


def with_description(fmu: Path, target: Path, old: str, new: str) -> Path:
    """A copy of ``fmu`` whose modelDescription has ``old`` replaced by ``new`` once."""
    text = description_of(fmu)
    assert old in text, old
    members = {}
    with zipfile.ZipFile(fmu) as archive:
        for info in archive.infolist():
            members[info.filename] = archive.read(info)
    members["modelDescription.xml"] = text.replace(old, new, 1).encode()
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return target


@pytest.fixture(scope="module")
def heavier(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A native CrashPulse built with the two-way system's vehicle but 1650 kg (its own
    binding 1400 kg; the spec's default is neither)."""
    bound = the_system_s_vehicle("BeltedOccupantTwoWay")
    assert bound["mass"] != 1650.0
    return built_crashpulse(tmp_path_factory.mktemp("heavier"), **{**bound, "mass": 1650.0})


@pytest.mark.parametrize("engine", ["native", "fmpy", "libcosim"])
def test_a_two_way_vehicle_fmu_is_the_system_with_its_mass_set(
        native_dir: Path, heavier: Path, engine: str) -> None:
    """The same C code, stepped with the same doubles (the FMU's start values are the
    system's bindings but mass, and --set gives that mass), by the same engine: the two
    runs must agree to the bit, not merely to round-off."""
    if engine == "libcosim":
        pytest.importorskip("libcosimpy", reason="the libcosim extra is not installed")
    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    by_set = run_system(ssp, engine=engine, overrides={"vehicle.mass": 1650.0})
    swapped = run_system(ssp, engine=engine, vehicle=heavier)
    assert swapped.engine == by_set.engine == engine
    assert swapped.record.dtype.names == by_set.record.dtype.names
    for column in by_set.record.dtype.names or ():
        assert np.array_equal(swapped.record[column], by_set.record[column]), column
    # Two-way: the belt's pull moved the vehicle (else the equality says little).
    alone = run_system(ssp, engine=engine)
    assert not np.array_equal(alone.record["x_vehicle"], swapped.record["x_vehicle"])
    assert swapped.vehicle is not None
    assert swapped.vehicle["model_name"] == "CrashPulse"


def test_set_then_changes_the_vehicle_fmu_s_parameters(native_dir: Path, heavier: Path,
                                                        tmp_path: Path) -> None:
    """--set vehicle.mass on the given FMU is the same run as an FMU built with that mass;
    the occupant's speed follows the FMU's own speed (not the system's binding)."""
    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    bound = the_system_s_vehicle("BeltedOccupantTwoWay")
    slower = built_crashpulse(tmp_path / "slower", **{**bound, "speed": 14.0})
    run = run_system(ssp, engine="native", vehicle=slower,
                     overrides={"vehicle.mass": 1650.0})
    by_set = run_system(ssp, engine="native", overrides={"vehicle.mass": 1650.0,
                                                         "vehicle.speed": 14.0})
    for column in by_set.record.dtype.names or ():
        assert np.array_equal(run.record[column], by_set.record[column]), column
    assert run.system.parameters["occupant.speed"] == 14.0


def test_the_json_says_which_vehicle_ran(native_dir: Path, heavier: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """The file, modelName and guid of the FMU, read here from its own
    modelDescription: its file is renamed, and the run still says CrashPulse."""
    renamed = tmp_path / "my_car.fmu"
    renamed.write_bytes(heavier.read_bytes())
    code = main(["system", str(native_dir / "BeltedOccupantTwoWay.ssp"), "--vehicle",
                 str(renamed), "--json", "--out", str(tmp_path / "out")])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    guid = description_of(heavier).split('guid="', 1)[1].split('"', 1)[0]
    assert payload["vehicle"]["file"] == str(renamed)
    assert payload["vehicle"]["model_name"] == "CrashPulse"
    assert payload["vehicle"]["guid"] == guid
    assert payload["parameters"]["vehicle.mass"] == 1650.0
    assert any("my_car.fmu" in note for note in payload["notes"])


def test_a_pythonfmu_vehicle_cannot_run_in_the_c_run_loop(native_dir: Path,
                                                           tmp_path: Path) -> None:
    from crashfmu.fmu.build import build_fmu

    crashpulse = build_fmu("CrashPulse", tmp_path)  # pythonfmu
    ssp = native_dir / "BeltedOccupantOneWay.ssp"
    with pytest.raises(InputError, match=r"^engine native: vehicle is not a native build"):
        run_system(ssp, engine="native", vehicle=crashpulse)
    # The default engine says where it ran instead: not the C run loop.
    run = run_system(ssp, vehicle=crashpulse, stop=0.01)
    assert run.engine in ("libcosim", "fmpy")
    assert any(note.startswith("engine auto: the vehicle CrashPulse cannot run in the C "
                               "run loop (") for note in run.notes), run.notes


def _zip(target: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return target


def _refusals(native_dir: Path, tmp: Path) -> dict[str, tuple[list[str], str]]:
    """Refused input -> (the command's arguments, what its one line says)."""
    one_way = str(native_dir / "BeltedOccupantOneWay.ssp")
    two_way = str(native_dir / "BeltedOccupantTwoWay.ssp")
    crash = native_dir / "CrashPulse.fmu"
    belt_named_crashpulse = tmp / "CrashPulse.fmu"  # identity from inside, not the name
    belt_named_crashpulse.write_bytes((native_dir / "Belt.fmu").read_bytes())
    wrong_unit = with_description(crash, tmp / "mm.fmu",
                                  'initial="calculated">\n      <Real unit="m"/>',
                                  'initial="calculated">\n      <Real unit="mm"/>')
    no_input = with_description(crash, tmp / "no_input.fmu", 'name="F_ext"',
                                'name="F_external"')
    escaping = _zip(tmp / "escaping.fmu", {"../../evil.so": b"x",
                                           "modelDescription.xml": b"<x/>"})
    bad_identifier = with_description(crash, tmp / "ident.fmu",
                                      'modelIdentifier="CrashPulse"',
                                      'modelIdentifier="../CrashPulse"')
    model_exchange = with_description(
        with_description(crash, tmp / "me1.fmu", "<CoSimulation", "<ModelExchange"),
        tmp / "me.fmu", "</CoSimulation", "</ModelExchange")
    no_g = with_description(crash, tmp / "no_g.fmu", 'name="g"', 'name="gravity"')
    not_a_zip = tmp / "text.fmu"
    not_a_zip.write_text("not an FMU")
    return {
        "missing": ([one_way, "--vehicle", str(tmp / "none.fmu")], "no such file"),
        "not a zip": ([one_way, "--vehicle", str(not_a_zip)], "is not a zip archive"),
        "a member leaving the archive": ([one_way, "--vehicle", str(escaping)],
                                         "has an empty, '.' or '..' part"),
        "a model identifier that is no C name": (
            [one_way, "--vehicle", str(bad_identifier)], "is not a plain C name"),
        "model exchange only": ([one_way, "--vehicle", str(model_exchange)],
                                "is not a co-simulation FMU"),
        "a belt named CrashPulse.fmu": (
            [one_way, "--vehicle", str(belt_named_crashpulse)],
            "its modelDescription names the model 'Belt', which is not a model of role "
            "vehicle; allowed: CrashPulse"),
        "a unit other than the vehicle's": (
            [one_way, "--vehicle", str(wrong_unit)], "in mm; BeltedOccupantOneWay uses "
            "vehicle.x (vehicle.x -> belt.x_vehicle), so the vehicle must have an output x "
            "of type Real in m"),
        "two-way without F_ext": (
            [two_way, "--vehicle", str(no_input)],
            "CrashPulse has no such variable; BeltedOccupantTwoWay uses vehicle.F_ext "
            "(belt.F -> vehicle.F_ext), so the vehicle must have an input F_ext of type "
            "Real in N; a two-way system needs F_ext as an input (the restraints' pull on "
            "the vehicle), or run its one-way twin BeltedOccupantOneWay"),
        "--pulse too": ([one_way, "--vehicle", str(crash), "--pulse", "x.csv"],
                        "--vehicle and --pulse both replace the system's vehicle"),
        "--set of a parameter it has not": (
            [one_way, "--vehicle", str(crash), "--set", "vehicle.slack=3"],
            "--set vehicle.slack: BeltedOccupantOneWay has no such parameter"),
        "--set of a parameter its modelDescription does not declare": (
            [one_way, "--vehicle", str(no_g), "--set", "vehicle.g=0"],
            f"--set vehicle.g: CrashPulse ({no_g}) declares no parameter g; it has mass, "
            f"speed, x_max, e, gravity"),
    }


REFUSALS = ["missing", "not a zip", "a member leaving the archive",
            "a model identifier that is no C name", "model exchange only",
            "a belt named CrashPulse.fmu", "a unit other than the vehicle's",
            "two-way without F_ext", "--pulse too", "--set of a parameter it has not",
            "--set of a parameter its modelDescription does not declare"]


@pytest.mark.parametrize("case", REFUSALS)
def test_a_vehicle_that_cannot_take_the_place_is_refused_in_one_line(
        native_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        case: str) -> None:
    arguments, said = _refusals(native_dir, tmp_path)[case]
    out = tmp_path / "out"
    code = main(["system", *arguments, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("crashfmu system: ")
    assert said in err
    assert "\n" not in err
    assert "Traceback" not in err
    assert not (out / "BeltedOccupantOneWay.csv").exists()


def test_a_vehicle_packed_under_another_name_is_known_by_its_model_description(
        native_dir: Path, tmp_path: Path) -> None:
    """CrashPulse's FMU packed as ``SomeonesCar.fmu``, as another tool might pack it, is
    still CrashPulse (a model is known by its model description, never its file name), so
    it is the component an FMU given with --vehicle replaces."""
    from crashfmu.systems.ssp import read_ssp
    from crashfmu.systems.ssp_writer import write_ssp
    from crashfmu.systems.vehicle_swap import the_vehicle

    system = read_ssp(native_dir / "BeltedOccupantOneWay.ssp")
    renamed = dataclasses.replace(
        system, components={**system.components, "vehicle": "SomeonesCar"})
    fmus = {"SomeonesCar": native_dir / "CrashPulse.fmu", "Belt": native_dir / "Belt.fmu",
            "Occupant": native_dir / "Occupant.fmu"}
    ssp = write_ssp(renamed, fmus, tmp_path / "renamed.ssp")
    assert the_vehicle(read_ssp(ssp)) == "vehicle"


def test_a_system_with_no_vehicle_of_a_known_role_is_refused(native_dir: Path,
                                                             tmp_path: Path) -> None:
    """A system with no component of a vehicle's model (here the belted occupant with its
    vehicle taken out) has no component to replace."""
    from crashfmu.systems.ssp import read_ssp
    from crashfmu.systems.ssp_writer import write_ssp

    system = read_ssp(native_dir / "BeltedOccupantOneWay.ssp")

    def kept(name: str) -> bool:
        return not name.startswith("vehicle.")

    without = dataclasses.replace(
        system,
        components={c: m for c, m in system.components.items() if c != "vehicle"},
        parameters={n: v for n, v in system.parameters.items() if kept(n)},
        connections=tuple(c for c in system.connections if "vehicle" not in (c[0][0], c[1][0])),
        record={n: cv for n, cv in system.record.items() if cv[0] != "vehicle"},
        follows={n: f for n, f in system.follows.items() if kept(n) and kept(f)},
        models={c: m for c, m in system.models.items() if c != "vehicle"})
    fmus = {"Belt": native_dir / "Belt.fmu", "Occupant": native_dir / "Occupant.fmu"}
    ssp = write_ssp(without, fmus, tmp_path / "no_vehicle.ssp")
    with pytest.raises(InputError, match=re.escape(
            "--vehicle: BeltedOccupantOneWay has none of its components of a model of "
            "role vehicle (CrashPulse, MeasuredPulse, LawCrash); the FMU takes the place "
            "of the one such component, so it needs one")):
        run_system(ssp, vehicle=native_dir / "CrashPulse.fmu")


def test_an_fmi_3_vehicle_in_an_fmi_2_system_is_refused(native_dir: Path,
                                                        tmp_path: Path) -> None:
    from crashfmu.fmu.native3 import build_native3

    fmi3 = build_native3("CrashPulse", tmp_path)
    with pytest.raises(InputError, match=re.escape(
            "is an FMI 3.0 FMU, and BeltedOccupantOneWay's FMUs are of FMI 2.0; give an "
            "FMI 2.0")):
        run_system(native_dir / "BeltedOccupantOneWay.ssp", vehicle=fmi3)


def test_a_measured_pulse_fmu_drives_a_one_way_system(native_dir: Path) -> None:
    """MeasuredPulse, the other registered vehicle, takes the place as well: its crush is
    its record's (the default half sine's) in the system, as alone."""
    from crashfmu.model.measured_pulse import DEFAULT_TABLE

    fmu = native_dir / "MeasuredPulse.fmu"
    run = run_system(native_dir / "BeltedOccupantOneWay.ssp", engine="native",
                     vehicle=fmu)
    assert run.system.components["vehicle"] == "MeasuredPulse"
    t = np.asarray(DEFAULT_TABLE.times)
    a = np.asarray(DEFAULT_TABLE.accelerations)
    speed = MODELS["MeasuredPulse"].spec.parameters["speed"].default
    assert run.system.parameters["occupant.speed"] == speed  # the follower followed
    v = speed + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    # The trapezoid rule on the table's own samples against the FMU's exact integral
    # of the linear interpolant: 0.1 % covers the rule's error on that grid.
    assert np.max(run.record["crush"]) == pytest.approx(np.max(x), rel=1e-3)


# --- Issue 32's system target: NHTSA 10146, curve 93, CFC 60 ----------------------------


def record_dynamic_crush() -> float:
    """The record's dynamic crush [m]: the maximum of its acceleration integrated twice
    from time zero at the closing speed, by the trapezoid rule on its own samples, read
    here from the channel file itself (not crashfmu's readers or filters).

    Unfiltered: CFC 60 is a zero-phase low-pass filter, which keeps the integral of the
    record; the filter moves this double integral by far less than the 1 % target (a
    test below holds it to 0.1 %)."""
    samples = np.loadtxt(CURVE_93)
    t, a = samples[:, 0], samples[:, 1] * STANDARD_GRAVITY
    keep = t >= 0.0
    t, a = t[keep], a[keep]
    v = SPEED_10146 + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1])
                                                        * np.diff(t))])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return float(np.max(x))


def _record_10146() -> tuple[np.ndarray, np.ndarray]:
    """NHTSA 10146's curve 93 as crashfmu reads it, filtered at CFC 60 (time [s],
    acceleration [m/s^2])."""
    from crashfmu.pulse.filters import cfc_filter
    from crashfmu.pulse.readers import read_pulse

    pulse = read_pulse(EV5_10146, channel="93")
    return pulse.time, cfc_filter(pulse.time, pulse.acceleration, 60)


def paper_vehicle(out: Path) -> Path:
    """CrashPulse built with the paper's inversion of the record (curve 93, CFC 60): the
    impact speed, dynamic crush and rebound read off it (``crashfmu invert --pulse``)."""
    from crashfmu.pulse.inversion import invert_pulse

    t, a = _record_10146()
    model = invert_pulse(t, a, MASS_10146, SPEED_10146, fit=False).read_off
    return built_crashpulse(out, mass=MASS_10146, speed=SPEED_10146,
                            x_max=float(model.x_max), e=float(model.e))


def table_vehicle(out: Path) -> Path:
    """The LawCrash FMU (native) of the table law fitted to the record (curve 93, CFC 60),
    as ``crashfmu.fmu.vehicle_law.build_fitted_vehicle`` builds it."""
    from crashfmu.fmu.vehicle_law import build_fitted_vehicle
    from crashfmu.pulse.laws import fit_law

    t, a = _record_10146()
    fit = fit_law(t, a, MASS_10146, SPEED_10146, "table")
    return build_fitted_vehicle(fit.law, MASS_10146, SPEED_10146, out)


@pytest.mark.needs_nhtsa
def test_cfc_60_moves_the_record_s_dynamic_crush_by_less_than_0_1_percent() -> None:
    from crashfmu.pulse.filters import cfc_filter

    samples = np.loadtxt(CURVE_93)
    t, a = samples[:, 0], samples[:, 1] * STANDARD_GRAVITY
    filtered = cfc_filter(t, a, 60)
    keep = t >= 0.0

    def crush(acc: np.ndarray) -> float:
        tt, aa = t[keep], acc[keep]
        v = SPEED_10146 + np.concatenate([[0.0], np.cumsum(0.5 * (aa[1:] + aa[:-1])
                                                            * np.diff(tt))])
        return float(np.max(np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1])
                                                              * np.diff(tt))])))
    assert crush(filtered) == pytest.approx(crush(a), rel=1e-3)


@pytest.mark.needs_nhtsa
@pytest.mark.parametrize(("law", "model"), [("table", "LawCrash"), ("paper", "CrashPulse")])
def test_the_fitted_vehicle_s_crush_in_a_one_way_belted_system_is_the_record_s(
        native_dir: Path, tmp_path: Path, law: str, model: str) -> None:
    """Issue 32: in BeltedOccupantOneWay, the vehicle's crush is within 1 % of the
    record's dynamic crush (the issue's tolerance; a one-way vehicle feels no belt, so
    only the vehicle's law and the 0.1 ms sampling of the run stand between them). The
    table law's FMU, and the paper's law read off the record as a CrashPulse."""
    vehicle = (table_vehicle if law == "table" else paper_vehicle)(tmp_path)
    run = run_system(native_dir / "BeltedOccupantOneWay.ssp", engine="native",
                     vehicle=vehicle)
    assert run.system.components["vehicle"] == model
    crush = float(np.max(run.record["crush"]))
    assert crush == pytest.approx(record_dynamic_crush(), rel=0.01)
    # The occupant started at the fitted vehicle's speed, not the system's 15.56 m/s.
    assert run.system.parameters["occupant.speed"] == pytest.approx(SPEED_10146)


@pytest.mark.parametrize("engine", ["native", "fmpy", "libcosim"])
def test_the_fitted_law_s_vehicle_feels_the_belt_in_a_two_way_system(
        native_dir: Path, engine: str) -> None:
    """LawCrash (its defaults: the bilinear fit of NHTSA 10146) two-way on each engine:
    the belt's pull on the vehicle (F_ext, toward the barrier) crushes it further than
    one-way, by less than the occupant's share of the momentum (77.7 kg against 1719 kg:
    4.5 %), since the belt gives the vehicle at most the occupant's momentum."""
    if engine == "libcosim":
        pytest.importorskip("libcosimpy", reason="the libcosim extra is not installed")
    fmu = native_dir / "LawCrash.fmu"
    one = run_system(native_dir / "BeltedOccupantOneWay.ssp", engine=engine, vehicle=fmu)
    two = run_system(native_dir / "BeltedOccupantTwoWay.ssp", engine=engine, vehicle=fmu)
    assert two.system.components["vehicle"] == "LawCrash"
    crush_one = float(np.max(one.record["crush"]))
    crush_two = float(np.max(two.record["crush"]))
    assert crush_one < crush_two < crush_one * (1 + 77.7 / 1719.0)
