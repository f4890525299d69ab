"""CrashPulse.fmu as hosts meet it: built, validated and stepped by real fmpy.

Agreement is checked against the other two computations: the closed form (one free impact)
and the independent solve_ivp integration (gravity, second impact, external force).
"""

from __future__ import annotations

import ast
import csv
import hashlib
import math
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from hostile import HOSTILE_CALLS, HOSTILE_START, drive_hostile
from hypothesis import HealthCheck, given, settings

from crashfmu import CrashParameters, Inversion
from crashfmu.fmu import simulate_crashpulse
from crashfmu.fmu.build import build_fmu
from crashfmu.fmu.host import FmuInstance
from crashfmu.model.parameters import CALCULATED, INPUTS, PARAMETERS
from crashfmu.verify.reference import integrate

VEHICLE = CrashParameters.from_rebound(1500.0, 50 / 3.6, 0.636, 2.18)
OUT = ("x", "v", "a", "crush", "F", "phase")


def test_fmpy_validate_finds_nothing(any_crashpulse: Path) -> None:
    assert validate_fmu(str(any_crashpulse)) == []


def test_model_description_declares_the_contract(any_crashpulse: Path) -> None:
    with zipfile.ZipFile(any_crashpulse) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    variables = {v.get("name"): v for v in root.iter("ScalarVariable")}
    def real_of(name: str) -> ET.Element:
        found = variables[name].find("Real")
        assert found is not None, name
        return found

    for name, p in PARAMETERS.items():
        assert variables[name].get("causality") == "parameter"
        assert float(real_of(name).get("start", "nan")) == p.default
    assert variables["F_ext"].get("causality") == "input"
    for name in OUT:
        assert variables[name].get("causality") == "output"
    assert variables["phase"].find("Integer") is not None
    for name in CALCULATED:
        assert variables[name].get("causality") == "calculatedParameter"
    # A unit on every Real, each one defined in UnitDefinitions.
    defined = {u.get("name") for u in root.iter("Unit")}
    for declared, v in variables.items():
        real: ET.Element | None = v.find("Real")
        if real is not None:
            assert real.get("unit") in defined, declared
    assert real_of("F_ext").get("unit") == INPUTS["F_ext"].unit
    experiment = root.find("DefaultExperiment")
    assert experiment is not None
    assert float(experiment.get("startTime", "nan")) == 0.0
    assert float(experiment.get("stopTime", "nan")) == 0.12


def test_build_is_reproducible(crashpulse: Path, tmp_path: Path) -> None:
    again = build_fmu("CrashPulse", tmp_path)
    assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(
        crashpulse.read_bytes()).digest()


@pytest.mark.parametrize(("name", "own"), [
    ("CrashPulse", {"crashpulse_slave", "crashfmu_crashpulse_model", "crashfmu_crashpulse_kit"}),
    ("Occupant", {"occupant_slave", "crashfmu_occupant_model", "crashfmu_occupant_kit"}),
    ("Belt", {"belt_slave", "crashfmu_belt_model", "crashfmu_belt_kit"}),
])
def test_bundled_code_is_standard_library_only_and_shadows_nothing(
        fmu_dir: Path, name: str, own: set[str]) -> None:
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as archive:
        names = archive.namelist()
        ours = [n for n in names if n.startswith("resources/") and n.endswith(".py")
                and not n.startswith("resources/pythonfmu/")]
        sources = {n: archive.read(n).decode() for n in ours}
    top_level = {n.split("/")[1].removesuffix(".py") for n in ours}
    assert top_level == own
    # Nothing installed answers to these names. Asked of a fresh interpreter: in this one,
    # FMUs loaded by earlier tests have put their resources folders on sys.path.
    probe = subprocess.run(
        [sys.executable, "-c", "import importlib.util, sys; print([n for n in sys.argv[1:] "
         "if importlib.util.find_spec(n) is not None])", *sorted(top_level)],
        capture_output=True, text=True, check=True)
    assert probe.stdout.strip() == "[]"
    allowed = set(sys.stdlib_module_names) | {"pythonfmu", "__future__"} | own
    for path, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                modules = [node.module or ""]
            else:
                continue
            for module in modules:
                assert module.split(".")[0] in allowed, f"{path} imports {module}"


@pytest.mark.parametrize("step", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2])
def test_one_impact_matches_closed_form_at_every_step_size(any_crashpulse: Path,
                                                           step: float) -> None:
    r = simulate_crashpulse(any_crashpulse, VEHICLE, stop_time=0.12, step=step)
    inv = Inversion.from_parameters(VEHICLE)
    c = inv.history(r["time"])
    assert r["time"][-1] == pytest.approx(0.12, abs=1e-12)
    # The contract: within 1e-9 of x_max, speed and peak deceleration. Exact stepping
    # leaves only rounding, accumulated over up to 120,000 steps (seen: ~4e-12).
    assert np.max(np.abs(r["x"] - c.x)) / VEHICLE.x_max < 1e-9
    assert np.max(np.abs(r["v"] - c.v)) / VEHICLE.speed < 1e-9
    assert np.max(np.abs(r["a"] - c.a)) / float(inv.peak_deceleration) < 1e-9
    assert np.max(np.abs(r["crush"] - c.crush)) / VEHICLE.x_max < 1e-9
    assert np.max(np.abs(r["F"] - c.F)) / float(inv.peak_force) < 1e-9


@pytest.mark.parametrize(("params", "f_ext", "stop"), [
    (CrashParameters.from_rebound(1500.0, 1.11, 11.6e-3, 0.387, g=9.81), 0.0, 0.3),
    (CrashParameters.from_rebound(16.8, 6.46, 0.07, 1.3, g=9.8), 0.0, 1.0),
    (VEHICLE, 2.5e4, 0.4),
    (VEHICLE, -3.0e4, 0.2),
], ids=["bumper-drop", "drop-weight-bounces", "push-25kN", "pull-30kN"])
def test_gravity_and_external_force_match_solve_ivp(any_crashpulse: Path, params: CrashParameters,
                                                    f_ext: float, stop: float) -> None:
    r = simulate_crashpulse(any_crashpulse, params, stop_time=stop, step=1e-4, f_ext=f_ext)
    ref = integrate(params, r["time"], f_ext=f_ext, rtol=1e-12)
    # The reference at rtol 1e-12 is good to ~1e-12 of scale through every bounce (its
    # phases integrate smooth laws, events end them); 1e-9 is the FMU's contract.
    assert np.max(np.abs(r["x"] - ref["x"])) / params.x_max < 1e-9
    assert np.max(np.abs(r["v"] - ref["v"])) / params.speed < 1e-9
    if params.g:  # the drop weight comes back for more than one hit
        assert np.count_nonzero(np.diff(r["phase"]) != 0) >= 4


def test_fmpy_command_line_runs_it(crashpulse: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    done = subprocess.run(
        [str(Path(sys.executable).parent / "fmpy"), "simulate", str(crashpulse),
         "--start-values", "speed", "10", "e", "0.3", "--output-file", str(out)],
        capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    with out.open() as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    t_end = float(last["time"])
    assert t_end == pytest.approx(0.12)  # the FMU's DefaultExperiment
    c = Inversion(1500.0, 10.0, 0.636, 0.3).history([t_end])
    # The CSV carries the values as fmpy prints them; 1e-9 relative is far coarser
    # than the printing and far finer than any modelling difference.
    assert float(last["x"]) == pytest.approx(float(c.x[0]), rel=1e-9)
    assert float(last["v"]) == pytest.approx(float(c.v[0]), rel=1e-9)


def _refused_status(fmu: Path) -> str:
    """How the build refuses a call: the native one with fmi2Error, pythonfmu's Discard."""
    from fmpy import read_model_description

    python = read_model_description(str(fmu)).coSimulation.needsExecutionTool
    return r"status 2 \(discard\)" if python else r"status 3 \(error\)"


def _run(inst: FmuInstance, steps: int, h: float = 1e-4) -> list[dict[str, float]]:
    out = []
    for _ in range(steps):
        inst.step(h)
        out.append(inst.get(*OUT))
    return out


def test_state_save_restore_and_serialisation(any_crashpulse: Path) -> None:
    with FmuInstance(any_crashpulse, "original") as inst:
        inst.initialize(speed=12.0, e=0.4, g=9.81)
        _run(inst, 700)  # in unloading, past the first turn
        saved = inst.get_state()
        ahead = _run(inst, 900)  # through separation and free flight
        inst.set_state(saved)
        again = _run(inst, 900)
        assert again == ahead  # bit-identical
        data = inst.serialize(saved)
    with FmuInstance(any_crashpulse, "fresh") as fresh:
        fresh.initialize()  # the defaults; the state brings its own parameters
        fresh.set_state(fresh.deserialize(data))
        assert _run(fresh, 900) == ahead


def test_reset_and_independent_instances(any_crashpulse: Path) -> None:
    with FmuInstance(any_crashpulse, "solo-a") as a:
        a.initialize(speed=9.0)
        solo_a = _run(a, 300)
    with FmuInstance(any_crashpulse, "solo-b") as b:
        b.initialize(speed=15.0, e=0.8)
        solo_b = _run(b, 300)
    with FmuInstance(any_crashpulse, "a") as a, FmuInstance(any_crashpulse, "b") as b:
        a.initialize(speed=9.0)
        b.initialize(speed=15.0, e=0.8)
        mixed_a, mixed_b = [], []
        for _ in range(300):  # interleaved in one process
            mixed_a += _run(a, 1)
            mixed_b += _run(b, 1)
        assert mixed_a == solo_a
        assert mixed_b == solo_b
        b.reset()
        b.initialize(speed=9.0)
        assert _run(b, 300) == solo_a  # after fmi2Reset, like a fresh instance


@pytest.mark.parametrize(("name", "value", "allowed"), [
    ("mass", -1500.0, "(0, inf) kg"), ("speed", 0.0, "(0, inf) m/s"),
    ("x_max", math.nan, "(0, inf) m"), ("e", 1.2, "(0, 1]"), ("e", 0.0, "(0, 1]"),
    ("g", math.inf, "(-inf, inf) m/s2")])
def test_bad_parameters_are_refused_at_initialisation(crashpulse: Path, name: str,
                                                      value: float, allowed: str) -> None:
    # pythonfmu 0.7.0 cannot fail initialisation without a fatal status that later
    # crashes the host (docs/fmu.md); the refusal is logged at initialisation and every
    # step is then refused with fmi2Discard and the same message.
    with FmuInstance(crashpulse, "bad") as inst:
        inst.initialize(**{name: value})
        errors = [m.text for m in inst.messages if m.status == "ERROR"]
        assert len(errors) == 1
        assert f"{name} = {value!r}" in errors[0]
        assert allowed in errors[0]
        for _ in range(2):
            with pytest.raises(FMICallException, match=r"status 2 \(discard\)"):
                inst.step(1e-4)
            assert f"{name} = {value!r}" in inst.messages[-1].text
    # The host process lives on, and a new instance works as usual.
    with FmuInstance(crashpulse, "good") as inst:
        inst.initialize()
        inst.step(1e-3)
        assert inst.get("x")["x"] > 0


def test_simulate_fmu_shows_a_refused_parameter_only_in_the_log(crashpulse: Path) -> None:
    # What the README tells fmpy users: no exception, only the rows at t = 0, and the
    # reason printed once debug_logging is on. In a child process: after a refused
    # pythonfmu run the host process has been seen to abort at exit now and then, a known
    # defect that test_readme's xfail test records (and docs/fmu.md states); here it may
    # not end the whole test session, and this test checks the log, not the exit.
    script = (
        "import sys\n"
        "import numpy as np\n"
        "from fmpy import simulate_fmu\n"
        "quiet = simulate_fmu(sys.argv[1], start_values={'e': 1.5})\n"
        "assert np.all(quiet['time'] == 0.0)\n"
        "print('---', flush=True)\n"
        "simulate_fmu(sys.argv[1], start_values={'e': 1.5}, debug_logging=True)\n")
    done = subprocess.run([sys.executable, "-c", script, str(crashpulse)],
                          capture_output=True, text=True, check=False, timeout=60)
    quiet, _, loud = done.stdout.partition("---")
    assert "---" in done.stdout, done.stderr[-2000:]
    assert "refused" not in quiet
    assert "[ERROR] CrashPulse refused its parameters: e = 1.5 is not allowed" in loud
    assert "(0, 1]" in loud


def test_a_closed_instance_leaves_fmpy_logging_working(crashpulse: Path) -> None:
    # FmuInstance once installed fmpy's process-wide printf proxy for its own logger;
    # after the instance was gone, simulate_fmu's next log message segfaulted the host.
    # In a child process, so that a crash fails this test instead of the whole run.
    script = (
        "import gc, sys\n"
        "from fmpy import simulate_fmu\n"
        "from crashfmu.fmu.host import FmuInstance\n"
        "with FmuInstance(sys.argv[1], 'first') as inst:\n"
        "    inst.initialize(e=1.5)\n"
        "del inst\n"
        "gc.collect()\n"
        "simulate_fmu(sys.argv[1], start_values={'e': 1.5}, debug_logging=True)\n")
    done = subprocess.run([sys.executable, "-c", script, str(crashpulse)],
                          capture_output=True, text=True, check=False, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "[ERROR] CrashPulse refused its parameters: e = 1.5" in done.stdout


@pytest.mark.parametrize(("h", "f_ext", "says"), [
    (0.0, 0.0, "step size = 0.0 s"), (-1e-3, 0.0, "step size = -0.001 s"),
    (math.nan, 0.0, "step size = nan s"), (math.inf, 0.0, "step size = inf s"),
    (1e-4, math.nan, "F_ext = nan N"), (1e-4, -math.inf, "F_ext = -inf N")])
def test_bad_steps_are_refused_and_lose_nothing(any_crashpulse: Path, h: float, f_ext: float,
                                                says: str) -> None:
    # The pythonfmu build can only Discard (see docs/fmu.md); the native build says Error.
    with FmuInstance(any_crashpulse, "reference") as ref:
        ref.initialize()
        expected = _run(ref, 200)
    with FmuInstance(any_crashpulse, "victim") as inst:
        inst.initialize()
        got = _run(inst, 100)
        before = inst.get(*OUT)
        saved = inst.get_state()
        inst.set(F_ext=f_ext)
        with pytest.raises(FMICallException, match=_refused_status(any_crashpulse)):
            inst.step(h)
        assert inst.get(*OUT) == before
        assert says in inst.messages[-1].text
        assert inst.messages[-1].status == "ERROR"
        # The native build is now in FMI's error state (test_conformance): the state saved
        # before the refusal brings either build back, as FMI 2.0 offers.
        inst.set_state(saved)
        inst.set(F_ext=0.0)
        got += _run(inst, 100)
        assert got == expected


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(start=HOSTILE_START, calls=HOSTILE_CALLS)
def test_hostile_call_sequences_never_crash_and_always_explain(
        crashpulse_dir: tuple[Path, Path], start: dict[str, float],
        calls: list[tuple[str, object, object]]) -> None:
    fmu, unzipped = crashpulse_dir
    with FmuInstance(fmu, "hostile", unzip_directory=unzipped) as inst:
        inst.initialize(**start)
        drive_hostile(inst, calls)
