"""The C run loop (crashfmu.fmu.runloop, crashfmu.systems.fast) against fmpy and libcosim.

Every run here is a real one: the project's native builds, the run loop compiled by the
system's compiler, fmpy's master and simulate_fmu, libcosim. The fast path must give the
same histories as the fmpy master (the same FMU calls with the same values in the same
order, so the same bits), libcosim's to round-off, the same metrics in studies, and the
same refusals in the FMU's own words.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crashfmu import CrashParameters
from crashfmu.errors import FmuRefused, InputError
from crashfmu.fmu.runloop import NativeUnit, RunPlan, RunRefusedError, is_native, run_plan
from crashfmu.fmu.simulate import simulate_crashpulse
from crashfmu.model.parameters import CALCULATED
from crashfmu.studies import fmu_cases
from crashfmu.studies.evaluate import evaluate_batch
from crashfmu.systems.fast import FastInstances, fast_problem, run_fast
from crashfmu.systems.master import SCHEMES, run_libcosim, run_python_master, system_fmus
from crashfmu.systems.run import run_system

SYSTEMS = ("BeltedOccupantOneWay", "BeltedOccupantTwoWay")
#: Every system the project builds: the C master must be the fmpy master on each.
ALL_SYSTEMS = (*SYSTEMS, "BeltAirbagOccupantOneWay", "BeltAirbagOccupantTwoWay")
#: The scale of each recorded column, for gaps relative to what the column holds.
SCALES = {"x_vehicle": 0.6, "v_vehicle": 15.0, "a_vehicle": 400.0, "crush": 0.6,
          "x_occupant": 0.6, "v_occupant": 15.0, "a_occupant": 300.0, "belt_force": 2e4,
          "excursion": 0.6, "payout": 0.6, "belt_engage_time": 0.15}


def _columns(record: np.ndarray) -> list[str]:
    return list(record.dtype.names or ())


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("name", ALL_SYSTEMS)
def test_the_c_master_gives_the_fmpy_masters_histories(native_dir: Path, name: str,
                                                       scheme: str) -> None:
    with system_fmus(native_dir / f"{name}.ssp") as (system, fmus):
        by_fmpy = run_python_master(system, fmus, scheme=scheme)
        by_c = run_fast(system, fmus, scheme=scheme)
    assert _columns(by_c) == _columns(by_fmpy)
    assert set(SCALES) <= set(_columns(by_c))
    # The same plan (coupling, record_columns), the same FMU calls with the same values
    # in the same order: nothing is left to differ, not even the last bit.
    for column in _columns(by_fmpy):
        np.testing.assert_array_equal(by_c[column], by_fmpy[column], err_msg=column)
    # and the run did something: the bound 15.56 m/s, the belt pulled.
    assert by_c["v_vehicle"][0] == 15.56
    assert np.max(by_c["belt_force"]) > 1e4


@pytest.mark.parametrize("name", SYSTEMS)
def test_the_c_master_and_libcosim_agree_to_round_off(native_dir: Path, name: str) -> None:
    ssp = native_dir / f"{name}.ssp"
    by_cosim = run_libcosim(ssp)
    with system_fmus(ssp) as (system, fmus):
        by_c = run_fast(system, fmus, scheme="jacobi")
    # libcosim's record starts at the first communication point; its step comes from
    # whole nanoseconds, so only the last bits of the step differ (seen: 5e-14 of scale).
    for column, scale in SCALES.items():
        gap = np.max(np.abs(by_cosim[column] - by_c[column][1:])) / scale
        assert gap < 1e-9, column


def test_the_schemes_differ_in_c_as_in_fmpy(native_dir: Path) -> None:
    # A check that the scheme reaches the loop: a resolved run is not a jacobi one.
    with system_fmus(native_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus):
        jacobi = run_fast(system, fmus, scheme="jacobi")
        resolved = run_fast(system, fmus, scheme="resolved")
    assert np.max(np.abs(jacobi["excursion"] - resolved["excursion"])) > 1e-6


def test_instances_are_reset_between_runs_and_values_change(native_dir: Path) -> None:
    with system_fmus(native_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus):
        slack = system.with_parameters({"belt.slack": 0.06})
        once = run_fast(slack, fmus)
        instances = FastInstances(fmus)
        try:
            first = instances.run(system).copy()
            changed = instances.run(slack).copy()
            again = instances.run(system)
        finally:
            instances.close()
        by_fmpy = run_python_master(system, fmus)
    np.testing.assert_array_equal(again, first)  # a reset leaves nothing of a run behind
    np.testing.assert_array_equal(changed, once)  # the new value took, as in a fresh one
    np.testing.assert_array_equal(first["excursion"], by_fmpy["excursion"])
    assert np.max(changed["excursion"]) > np.max(first["excursion"]) + 0.01


def test_a_refused_value_fails_with_the_models_message_like_the_fmpy_master(
        native_dir: Path) -> None:
    with system_fmus(native_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus):
        bad = system.with_parameters({"belt.slack": -0.01})
        with pytest.raises(FmuRefused) as by_fmpy:
            run_python_master(bad, fmus)
        instances = FastInstances(fmus)
        try:
            with pytest.raises(RunRefusedError) as by_c:
                instances.run(bad)
            # The refusing instance is made anew: the next case runs, and right.
            good = instances.run(system)
        finally:
            instances.close()
        expected = run_python_master(system, fmus)
    assert str(by_c.value) == str(by_fmpy.value)
    assert (by_c.value.component, by_c.value.call) == (by_fmpy.value.component,
                                                       by_fmpy.value.call)
    assert str(by_c.value).startswith("belt: ")
    assert "slack = -0.01 m is not allowed" in str(
        by_c.value)
    np.testing.assert_array_equal(good, expected)


@pytest.mark.parametrize("f_ext", [0.0, 2.5e4])
def test_simulate_in_the_run_loop_is_fmpys_simulate_fmu(native_crashpulse: Path,
                                                         f_ext: float) -> None:
    params = CrashParameters(mass=1400.0, speed=15.0, x_max=0.6, e=0.2)
    fast = simulate_crashpulse(native_crashpulse, params, f_ext=f_ext, calculated=True,
                               engine="native")
    slow = simulate_crashpulse(native_crashpulse, params, f_ext=f_ext, calculated=True,
                               engine="fmpy")
    assert fast.dtype == slow.dtype  # the same columns, in fmpy's order, of fmpy's types
    assert len(fast) == len(slow) == 1201
    # fmpy steps by next_point - t, a step of 1e-4 s off in its last bits, where the run
    # loop steps by 1e-4 s itself: the histories agree to round-off, 1e-12 of each
    # signal's peak (measured: 1.4e-15 for x, 1.3e-14 for F), and the times, the phases
    # and the calculated parameters, which no step size enters, to the bit. (Before
    # engine="fmpy" ran the run loop too for a native build, so this compared it with
    # itself.)
    exact = {"time", "phase", *CALCULATED}
    for column in _columns(slow):
        if column in exact:
            np.testing.assert_array_equal(fast[column], slow[column], err_msg=column)
        else:
            peak = float(np.max(np.abs(slow[column])))
            np.testing.assert_allclose(fast[column], slow[column], rtol=0.0,
                                       atol=1e-12 * peak, err_msg=column)
    assert np.max(fast["phase"]) == 2  # it unloaded: the run went through every phase


def test_simulate_chooses_the_run_loop_for_native_builds_only(native_crashpulse: Path,
                                                              crashpulse: Path) -> None:
    assert is_native(native_crashpulse)
    assert not is_native(crashpulse)  # a pythonfmu build needs a Python interpreter
    with pytest.raises(InputError, match="not a native build"):
        simulate_crashpulse(crashpulse, engine="native")
    with pytest.raises(InputError, match="whole number of steps"):
        simulate_crashpulse(native_crashpulse, stop_time=0.12005, engine="native")
    # fmpy takes a shorter last step there, and auto leaves such a run to it
    assert simulate_crashpulse(native_crashpulse, stop_time=0.12005)["time"][-1] == 0.12005


def test_a_refusal_in_the_run_loop_is_the_fmus_message_and_the_unit_recovers(
        native_crashpulse: Path) -> None:
    with NativeUnit(native_crashpulse, "vehicle") as unit:
        good = RunPlan([unit], values=[(0, "mass", 1400.0)], columns=[(0, "x"), (0, "a")])
        first = run_plan(good, 1200, 1e-4).copy()
        with pytest.raises(RunRefusedError) as refused:
            run_plan(RunPlan([unit], values=[(0, "mass", -1.0)], columns=[(0, "x")]),
                     1200, 1e-4)
        # A refused step: the row recorded before it is kept, and counted.
        halfway = RunPlan([unit], values=[(0, "F_ext", float("nan"))], columns=[(0, "x")])
        out = np.full((11, 2), -1.0)
        with pytest.raises(RunRefusedError) as mid:
            run_plan(halfway, 10, 1e-4, out)
        assert mid.value.rows == 1
        assert out[0, 0] == 0.0
        assert out[1, 0] == -1.0
        again = run_plan(good, 1200, 1e-4)
    assert str(refused.value) == ("vehicle: CrashPulse refused its parameters: mass = -1.0 kg "
                                  "is not allowed: mass (vehicle (or impactor) mass) must be "
                                  "a finite number in (0, inf) kg")
    assert "F_ext = nan N" in str(mid.value)
    assert str(mid.value).startswith("vehicle: ")
    np.testing.assert_array_equal(again, first)


def test_the_run_loop_refuses_what_it_cannot_pass(native_crashpulse: Path) -> None:
    with NativeUnit(native_crashpulse, "vehicle") as unit:
        with pytest.raises(ValueError, match="has no variable 'colour'"):
            run_plan(RunPlan([unit], columns=[(0, "colour")]), 10, 1e-4)
        # An Integer connects to an Integer (or an Enumeration), never to a Real.
        with pytest.raises(ValueError, match=r"^the connection vehicle.phase \(Integer\) -> "
                                             r"vehicle.F_ext \(Real\) joins two types"):
            run_plan(RunPlan([unit, unit], groups=[[(0, "phase", 1, "F_ext")]]), 10, 1e-4)


# ---------------------------------------------------------------- studies
def _cases(prefix: str, values: list[dict[str, float]]) -> list[tuple[str, dict[str, float]]]:
    return [(f"{prefix}{i}", case) for i, case in enumerate(values)]


def test_a_crashpulse_study_case_gives_the_same_metrics_on_both_builds(
        crashpulse: Path, native_crashpulse: Path) -> None:
    cases = _cases("c", [{"mass": 1400.0, "speed": 15.0}, {"mass": -1.0},
                         {"mass": 1200.0, "speed": 11.0, "e": 0.3}])
    metrics = ["peak_deceleration", "olc", "delta_v", "t_max", "k"]
    python = evaluate_batch("CrashPulse", str(crashpulse), cases, metrics, 1e-4, None)
    native = evaluate_batch("CrashPulse", str(native_crashpulse), cases, metrics, 1e-4, None)
    for p, n in zip(python, native, strict=True):
        assert (n["status"], n["message"]) == (p["status"], p["message"])
        for m in metrics if p["status"] == "ok" else []:
            # Two builds of one model: the same laws in Python and in C, rounding apart
            # (the FMU contract holds both to 1e-9 of scale).
            assert n[m] == pytest.approx(p[m], rel=1e-9), m
    assert native[1]["message"].startswith("mass = -1.0 kg is not allowed")


def test_a_system_study_case_gives_the_same_metrics_as_the_fmpy_master(
        native_dir: Path) -> None:
    ssp = str(native_dir / "BeltedOccupantTwoWay.ssp")
    cases = _cases("s", [{"belt.slack": 0.02}, {"belt.slack": -1.0},
                         {"vehicle.speed": 12.0, "belt.load_limit": 6000.0}])
    metrics = ["occupant_peak_deceleration", "occupant_excursion", "belt_peak_force",
               "ride_down_efficiency"]
    native = evaluate_batch("BeltedOccupantTwoWay.ssp", ssp, cases, metrics, 1e-4, None)
    with system_fmus(ssp) as (_, fmus):
        assert fast_problem(fmus) is None  # so evaluate_batch ran them in C
    by_fmpy: list[dict[str, float] | str] = []
    for _, case in cases:  # the fmpy path of the same evaluation, case by case
        try:
            by_fmpy.append(fmu_cases._system(ssp, case, metrics, 1e-4, None))
        except ValueError as error:
            by_fmpy.append(str(error))
    for row, expected in zip(native, by_fmpy, strict=True):
        if isinstance(expected, str):
            assert (row["status"], row["message"]) == ("failed", expected)
            continue
        assert row["status"] == "ok"
        for m in metrics:  # the same histories to the bit, so the same metrics
            value = expected[m]
            assert row[m] == (math.nan if value is None else value) or (
                value is None and math.isnan(row[m])), m
    assert native[1]["message"].startswith("slack = -1.0 m is not allowed")


# ---------------------------------------------------------------- command line
def _child(code: str, *args: str, env: dict[str, str] | None = None
           ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, check=False, env=env, timeout=120)


HEAVY = ("numpy", "scipy", "matplotlib", "fmpy", "dask", "distributed", "pyarrow",
         "control", "libcosimpy", "pythonfmu")
_LOADED = ("import sys\nfrom crashfmu.cli import main\ncode = main(sys.argv[1:])\n"
           f"print('LOADED', sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))\n")


def test_version_imports_nothing_heavy() -> None:
    done = _child("import sys\nfrom crashfmu.cli import main\ntry:\n    main(['--version'])\n"
                  "except SystemExit:\n    pass\n"
                  f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [done.stdout.splitlines()[0], "[]"]
    assert done.stdout.startswith("crashfmu ")


def test_system_json_runs_in_c_and_draws_no_figure(native_dir: Path, tmp_path: Path) -> None:
    done = _child(_LOADED, "system", str(native_dir / "BeltedOccupantTwoWay.ssp"), "--json",
                  "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    payload, loaded = done.stdout.rsplit("LOADED", 1)
    assert json.loads(payload)["engine"] == "native"
    assert "matplotlib" not in loaded
    assert "fmpy" not in loaded
    assert "libcosimpy" not in loaded
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".csv", ".json"]


def test_system_engines_agree_on_the_command_line(native_dir: Path) -> None:
    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    native = run_system(ssp, scheme="resolved")
    by_fmpy = run_system(ssp, engine="fmpy", scheme="resolved")
    assert native.engine == "native"
    assert by_fmpy.engine == "fmpy"
    assert native.metrics == by_fmpy.metrics


def test_without_a_compiler_the_python_path_still_runs(native_crashpulse: Path,
                                                       tmp_path: Path) -> None:
    # A fresh cache and no compiler anywhere: the run loop says why, fmpy runs instead.
    env = {**os.environ, "CC": "no-such-compiler", "PATH": str(tmp_path),
           "CRASHFMU_CACHE": str(tmp_path / "cache")}
    code = ("import sys\nfrom crashfmu.fmu.runloop import runloop_problem\n"
            "from crashfmu.fmu.simulate import simulate_crashpulse\n"
            "print(runloop_problem())\n"
            "print(len(simulate_crashpulse(sys.argv[1])))\n")
    done = _child(code, str(native_crashpulse), env=env)
    assert done.returncode == 0, done.stderr
    why, rows = done.stdout.splitlines()
    assert why.startswith("the C run loop is not available: no C compiler was found")
    assert rows == "1201"


def test_the_run_loop_hosts_another_fmi_implementation(native_dir: Path) -> None:
    # fmpy's container FMU is another's FMI 2.0 layer (fmpy's C code, not ours) around our
    # FMUs. Generic hosting runs it, and it steps its components in the resolved order:
    # the C master's resolved histories, the same calls in the same order, to the bit.
    with NativeUnit(native_dir / "BeltedOccupantTwoWay.fmu", "container") as packed:
        names = packed.outputs()
        rows = run_plan(RunPlan([packed], columns=[(0, n) for n in names]), 1500, 1e-4)
    with system_fmus(native_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus):
        by_c = run_fast(system, fmus, scheme="resolved")
    assert names == list(SCALES)
    for j, name in enumerate(names, start=1):
        np.testing.assert_array_equal(rows[:, j], by_c[name], err_msg=name)


def test_a_system_run_from_its_ssp_reads_each_fmu_once(native_dir: Path,
                                                      tmp_path: Path) -> None:
    # A run from scratch in a fresh process and cache: every FMU's archive opened and its
    # model description read once (reading them two or three times cost nine times the
    # run), nothing of the .ssp extracted into a temporary folder, and a second run of
    # the same .ssp reads no FMU again. The histories are the fmpy master's, to the bit.
    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    code = ("import sys, tempfile, zipfile\n"
            "reads, folders = [], []\n"
            "read, mkdtemp = zipfile.ZipFile.read, tempfile.mkdtemp\n"
            "def counted(self, name, *args):\n"
            "    reads.append(name)\n"
            "    return read(self, name, *args)\n"
            "def made(*args, **kwargs):\n"
            "    folders.append(kwargs.get('prefix', ''))\n"
            "    return mkdtemp(*args, **kwargs)\n"
            "zipfile.ZipFile.read, tempfile.mkdtemp = counted, made\n"
            "from crashfmu.systems.run import run_system\n"
            "first = run_system(sys.argv[1], scheme='resolved')\n"
            "print(first.engine, sorted(reads), sorted(folders))\n"
            "reads.clear(); folders.clear()\n"
            "second = run_system(sys.argv[1], scheme='resolved')\n"
            "print(sorted(reads), sorted(folders))\n")
    env = {**os.environ, "CRASHFMU_CACHE": str(tmp_path / "cache")}
    done = _child(code, str(ssp), env=env)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()
    models = sorted(f"resources/{m}.fmu" for m in ("Belt", "Occupant", "CrashPulse"))
    # Each model description twice: the system's reader knows each model by it (modelName
    # and GUID, never the file name), and the run loop's content cache parses it for the
    # run; the FMU archive itself is decompressed once.
    description = ["modelDescription.xml"] * 6
    # the .ssd, each FMU from the .ssp, each model description; only the unzipping's own
    # working folders (one per FMU, in the cache) are made
    assert first == (f"native {sorted(['SystemStructure.ssd', *models, *description])} "
                     f"{['.unzip-'] * 3}")
    assert second == "['SystemStructure.ssd'] []"
    by_c = run_system(ssp, scheme="resolved")
    with system_fmus(ssp) as (system, fmus):
        by_fmpy = run_python_master(system, fmus, scheme="resolved")
    for column in _columns(by_fmpy):
        np.testing.assert_array_equal(by_c.record[column], by_fmpy[column], err_msg=column)


def _plain_clip(t: np.ndarray, y: np.ndarray, duration: float = 0.003) -> float:
    """The 3 ms clip (cumulative) as a plain bisection over ``_time_above`` at every
    level, the whole record each time: what ``clip_3ms`` computed before it kept the
    settled intervals' terms."""
    from crashfmu.pulse.metrics import _time_above

    lo, hi = float(np.min(y)), float(np.max(y))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _time_above(t, y, mid) >= duration:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * max(1.0, abs(hi)):
            break
    return lo


def test_the_fast_clip_is_the_plain_bisection_to_the_bit() -> None:
    from crashfmu.paper.closed_form import Inversion
    from crashfmu.pulse.metrics import clip_3ms

    # Noise, integer plateaus and ties, held values, smooth pulses: a faster sum that
    # changed any term or its order would change the last bits somewhere among them.
    rng = np.random.default_rng(20)
    records = []
    for i in range(400):
        n = int(rng.integers(20, 3000))
        t = np.cumsum(rng.uniform(1e-5, 3e-4, n))
        t = (t - t[0]) * max(1.0, 0.006 / (t[-1] - t[0]))
        y = [rng.normal(0.0, 100.0, n), np.round(rng.normal(0.0, 5.0, n)),
             300.0 * np.sin(np.linspace(0.0, 3.0, n)) + rng.normal(0.0, 1.0, n),
             np.repeat(rng.normal(0.0, 50.0, n // 4 + 1), 4)[:n]][i % 4]
        records.append((t, y))
    for step in (1e-4, 1e-5):
        t = np.arange(0.0, 0.15, step)
        records.append((t, -Inversion(1400.0, 15.56, 0.6, 0.2).history(t).a))
    for t, y in records:
        assert clip_3ms(t, y) == _plain_clip(t, y)


# ---------------------------------------------------------------- memory
_UNDER_VALGRIND = """
import sys
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from crashfmu.fmu.runloop import NativeUnit, RunPlan, RunRefusedError, run_plan
from crashfmu.systems.fast import FastInstances
from crashfmu.systems.master import system_fmus

folder = Path(sys.argv[1])
fmu = folder / "CrashPulse.fmu"
with NativeUnit(fmu, "vehicle") as unit:
    good = RunPlan([unit], values=[(0, "mass", 1400.0)], columns=[(0, "x"), (0, "phase")])
    refusals = [RunPlan([unit], values=[(0, "mass", -1.0)]),
                RunPlan([unit], values=[(0, "F_ext", float("nan"))])]
    for i in range(6):  # refused at initialisation and in a step, made anew, run again
        try:
            run_plan(refusals[i % 2], 20, 1e-4)
        except RunRefusedError:
            pass
        run_plan(good, 50, 1e-4)
with system_fmus(folder / "BeltedOccupantTwoWay.ssp") as (system, fmus):
    instances = FastInstances(fmus)
    for i in range(4):
        try:
            instances.run(system.with_parameters({"belt.slack": -0.01}), stop=0.002)
        except RunRefusedError:
            pass
        instances.run(system, stop=0.002, scheme=("jacobi", "resolved")[i % 2])
    instances.close()
description = read_model_description(str(fmu))
refs = {v.name: v.valueReference for v in description.modelVariables}
slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=description.coSimulation.modelIdentifier,
                  instanceName="states")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
t = 0.0
for _ in range(20):
    slave.doStep(t, 1e-4)
    t += 1e-4
state = slave.getFMUstate()
copy = slave.deSerializeFMUstate(slave.serializeFMUstate(state))
slave.doStep(t, 1e-4)
slave.setFMUstate(copy)
slave.freeFMUstate(state)
slave.freeFMUstate(copy)
try:
    slave.doStep(1.0, 1e-4)  # refused (not where the instance is): the error state
except Exception:
    pass
slave.reset()
slave.freeInstance()
print("done")
"""


@pytest.mark.slow
@pytest.mark.needs_valgrind
def test_the_project_c_makes_no_memory_error_under_valgrind(native_dir: Path,
                                                            tmp_path: Path) -> None:
    # The paths where a heap corruption would hide: refusals at initialisation and in a
    # step, instances freed and made anew, plans reused with other values, FMU states
    # got, set, serialised and freed, reset and free after an error. valgrind's memcheck
    # watches every read and write; the interpreter's own reports (CPython and numpy
    # are not built for valgrind) are left aside, and every report with a frame in the
    # project's C (the run loop, the FMUs' binaries) fails the test.
    log = tmp_path / "valgrind.log"
    env = {**os.environ, "PYTHONMALLOC": "malloc", "CRASHFMU_CACHE": str(tmp_path / "cache")}
    done = subprocess.run(["valgrind", "--num-callers=40", f"--log-file={log}",
                           sys.executable, "-c", _UNDER_VALGRIND, str(native_dir)],
                          capture_output=True, text=True, check=False, env=env, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("done")
    ours = ("runloop-", "/binaries/linux64/", "crashfmu_fmi2.c", "crashfmu_core.c", "_model.c",
            "runloop.c")
    # valgrind prefixes each line with ==pid==; a line with nothing after it ends a report
    reports = re.split(r"^==\d+== ?$", log.read_text(), flags=re.MULTILINE)
    found = [r for r in reports if any(k in r for k in ours)
             and any(w in r for w in ("Invalid", "uninitialised", "free", "overlap"))]
    assert not found, "\n".join(found[:3])


_ENGINE_CHILD = """
import sys
import numpy as np
from fmpy import simulate_fmu
from crashfmu.fmu.simulate import OUTPUTS, simulate_crashpulse

def runloop_mapped():
    # The C run loop is a library of its own (runloop-<digest>.so in the cache): mapped
    # into the process once something ran in it.
    with open("/proc/self/maps") as maps:
        return any("/runloop-" in line for line in maps)

asked = simulate_crashpulse(sys.argv[1], engine=sys.argv[2], stop_time=0.05)
direct = simulate_fmu(sys.argv[1], start_time=0.0, stop_time=0.05, step_size=1e-4,
                      output_interval=1e-4, start_values={"F_ext": 0.0},
                      output=list(OUTPUTS), fmi_type="CoSimulation")
same = all(np.array_equal(asked[c], direct[c]) for c in direct.dtype.names)
print(runloop_mapped(), same)
"""


@pytest.mark.parametrize(("engine", "expected"), [("fmpy", "False True"),
                                                  ("native", "True False")])
def test_engine_fmpy_runs_fmpy_not_the_run_loop(native_crashpulse: Path, tmp_path: Path,
                                                engine: str, expected: str) -> None:
    # A native build run with engine="fmpy" is fmpy's simulate_fmu, to the bit, and the
    # run loop's library is never loaded into the process; engine="native", the control,
    # loads it and differs from fmpy in the last bits (fmpy steps by next_point - t).
    done = subprocess.run([sys.executable, "-c", _ENGINE_CHILD, str(native_crashpulse),
                           engine], capture_output=True, text=True, check=False, timeout=300,
                          env={**os.environ, "CRASHFMU_CACHE": str(tmp_path / "cache")})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == expected.split()


def test_a_runs_json_and_first_line_say_where_it_ended(native_dir: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    # The JSON gave the step and no stop: a run of --stop 50ms could not be told from one
    # of the system's 150 ms by its own record of what was run.
    from crashfmu.cli import main

    ssp = str(native_dir / "BeltedOccupantTwoWay.ssp")
    assert main(["system", ssp, "--stop", "50ms", "--json", "--out", str(tmp_path / "j")]) == 0
    payload = json.loads(capsys.readouterr().out)
    # (the last record is at n h in binary: 0.05 s to its round-off, far inside 1e-12)
    assert (payload["step_s"], payload["stop_s"]) == (1e-4, pytest.approx(0.05, rel=1e-12))
    assert main(["system", ssp, "--stop", "50ms", "--out", str(tmp_path / "t")]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith(
        "native, resolved coupling, step 0.1 ms, to 50 ms")


def test_an_occupant_at_rest_is_said_to_have_no_kinetic_energy_not_no_mass(
        native_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The note said the occupant "has no mass and initial speed": crashfmu's occupant has
    # its 77.7 kg; its speed of 0 gives it no energy for the restraints to take.
    from crashfmu.cli import main

    assert main(["system", str(native_dir / "BeltedOccupantTwoWay.ssp"), "--json",
                 "--set", "occupant.speed=0", "--out", str(tmp_path)]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert ("restraint_work_error, ride_down_efficiency: none, the occupant (occupant) "
            "starts with no kinetic energy (mass 77.7 kg, initial speed 0 m/s): there is "
            "no energy to share out") in notes, notes
