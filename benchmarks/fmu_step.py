"""Cost of one CrashPulse step through fmpy against a trivial pythonfmu FMU, side by side.

Per step: ``doStep`` plus reading the outputs, as a co-simulation master does. The trivial
FMU has CrashPulse's interface (five Real outputs, one Integer output, one Real input) and
no physics, built by the same pythonfmu with the same flags, and each row reads both FMUs
the same way: all outputs (getReal of five + getInteger), the Real outputs only, or one
output. Rounds alternate between the FMUs and medians are compared, so that the machine's
load affects both alike. Goal (issue [events]): CrashPulse within 1.25x of the trivial
FMU, all outputs read. Also reported: the wall time of a whole 0.12 s crash through
``fmpy.simulate_fmu`` at 1e-5 s and 1e-3 s steps; and the native C build against the
pythonfmu build, through fmpy (goal: doStep alone at least 2x cheaper) and in the C host
of the tests (goal: native at most 200 ns a step with all outputs read).

    .venv/bin/python benchmarks/fmu_step.py [--rounds 15] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from crashfmu import CrashParameters
from crashfmu.fmu import build_fmu, simulate_crashpulse
from crashfmu.fmu.native import build_native, find_compiler

HERE = Path(__file__).parent
STEPS = 1200  # one 0.12 s crash at 1e-4 s: loading, unloading and free flight


def build_trivial(out: Path) -> Path:
    script = HERE / "trivial" / "trivial_slave.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d",
                    str(out), "--handle-state", "--serialize-state"], check=True,
                   capture_output=True, cwd=script.parent)
    return out / "Trivial.fmu"


def release_at_exit(unzipped: str, identifier: str) -> None:
    """For the trivial FMU, plain pythonfmu 0.7.0, what crashfmu's slave kit does for its
    own (``release_interpreter_state_at_exit``): its binary's interpreter state released
    from a Python exit handler, before the C runtime's, which otherwise free it twice and
    now and then abort this process after its work ("corrupted double-linked list"). At
    exit only: the steps timed are pythonfmu's as they are."""
    import importlib.util

    from crashfmu.fmu.build import SLAVE_KIT
    from crashfmu.registry import sources_root

    spec = importlib.util.spec_from_file_location(
        "benchmark_slavekit", sources_root("fmu_src") / "slavekit" / SLAVE_KIT)
    assert spec is not None
    assert spec.loader is not None
    kit = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kit)
    kit.release_interpreter_state_at_exit(str(Path(unzipped) / "resources"), identifier)


def open_slave(fmu: Path, reals: list[str], integers: list[str]
               ) -> tuple[FMU2Slave, list[int], list[int]]:
    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    if md.modelName == "Trivial":
        release_at_exit(unzipped, md.coSimulation.modelIdentifier)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    return slave, [refs[n] for n in reals], [refs[n] for n in integers]


def time_run(slave: FMU2Slave, reals: list[int], integers: list[int], h: float) -> float:
    slave.reset()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    do_step, get_real, get_integer = slave.doStep, slave.getReal, slave.getInteger
    t = 0.0
    start = time.perf_counter()
    for _ in range(STEPS):
        do_step(t, h)
        get_real(reals)
        if integers:
            get_integer(integers)
        t += h
    return (time.perf_counter() - start) / STEPS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--smoke", action="store_true",
                        help="one round, a short C-host run: checks that it runs; figures "
                             "mean nothing")
    args = parser.parse_args()
    if args.smoke:
        args.rounds = 1
    with tempfile.TemporaryDirectory() as tmp:
        crash_fmu = build_fmu("CrashPulse", Path(tmp))
        trivial_fmu = build_trivial(Path(tmp))
        reals, integers = ["x", "v", "a", "crush", "F"], ["phase"]
        fmus = {"CrashPulse": open_slave(crash_fmu, reals, integers),
                "trivial": open_slave(trivial_fmu, reals, integers)}
        # Each FMU read three ways, to separate the cost of CrashPulse's physics from the
        # cost of each FMI call a host makes to read outputs.
        readings = {
            "all outputs (getReal x5 + getInteger)": lambda r, i: (r, i),
            "Real outputs only (getReal x5)": lambda r, i: (r, []),
            "one output (getReal of x)": lambda r, i: (r[:1], []),
        }
        per_step: dict[tuple[str, str], list[float]] = {
            (reading, name): [] for reading in readings for name in fmus}
        for _ in range(args.rounds):
            for reading, pick in readings.items():
                for name, (slave, r, i) in fmus.items():
                    per_step[reading, name].append(time_run(slave, *pick(r, i), 1e-4))
        medians = {key: statistics.median(v) * 1e6 for key, v in per_step.items()}
        print(f"doStep + reading outputs through fmpy's FMU2Slave, median of {args.rounds} "
              f"alternating rounds of {STEPS} steps (goal: all outputs <= 1.25x trivial)")
        for reading in readings:
            ours, base = medians[reading, "CrashPulse"], medians[reading, "trivial"]
            print(f"  {reading:<40} CrashPulse {ours:6.2f} us/step, trivial {base:6.2f} "
                  f"us/step: {ours / base:5.2f} x")
        vehicle = CrashParameters.from_rebound(1500.0, 50 / 3.6, 0.636, 2.18)
        for h in (1e-5, 1e-3):
            runs = []
            for _ in range(1 if args.smoke else 3):
                start = time.perf_counter()
                simulate_crashpulse(crash_fmu, vehicle, stop_time=0.12, step=h)
                runs.append(time.perf_counter() - start)
            print(f"  0.12 s crash through fmpy.simulate_fmu at h = {h:g} s: "
                  f"{statistics.median(runs) * 1e3:7.1f} ms wall ({round(0.12 / h)} steps)")
        compare_builds(crash_fmu, build_native("CrashPulse", Path(tmp) / "native"),
                       Path(tmp), args.rounds, host_steps=1200 if args.smoke else 120_000)


def time_do_step(slave: FMU2Slave, h: float) -> float:
    """doStep alone, per step [s]."""
    slave.reset()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    do_step, t = slave.doStep, 0.0
    start = time.perf_counter()
    for _ in range(STEPS):
        do_step(t, h)
        t += h
    return (time.perf_counter() - start) / STEPS


def c_host_ns_per_step(fmu: Path, work: Path, host: Path, env: dict[str, str],
                       steps: int = 120_000) -> float:
    """ns per step in the C host of the tests: doStep, one getReal of the five Real
    outputs, one getInteger of phase; ``steps`` steps of 1e-6 s (120,000: one crash)."""
    folder = work / f"unzipped-{fmu.parent.name}"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    md = read_model_description(str(fmu))
    refs = {v.name: str(v.valueReference) for v in md.modelVariables}
    done = subprocess.run([str(host), str(folder / "binaries" / "linux64" / "CrashPulse.so"),
                           md.guid, "1e-6", str(steps), "-time",
                           ",".join(refs[n] for n in ("x", "v", "a", "crush", "F")),
                           refs["phase"]], env=env, capture_output=True, text=True,
                          check=True)
    return float(done.stdout.strip())


def compare_builds(python_fmu: Path, native_fmu: Path, work: Path, rounds: int,
                   host_steps: int = 120_000) -> None:
    """The native build against the pythonfmu build, through fmpy and in a C host."""
    reals, integers = ["x", "v", "a", "crush", "F"], ["phase"]
    slaves = {"pythonfmu": open_slave(python_fmu, reals, integers),
              "native C": open_slave(native_fmu, reals, integers)}
    fmpy_rows: dict[tuple[str, str], list[float]] = {}
    for _ in range(rounds):
        for name, (slave, r, i) in slaves.items():
            fmpy_rows.setdefault(("doStep alone", name), []).append(time_do_step(slave, 1e-4))
            fmpy_rows.setdefault(("all outputs", name), []).append(time_run(slave, r, i, 1e-4))
    print(f"\nnative C build against the pythonfmu build, through fmpy's FMU2Slave "
          f"(median of {rounds} rounds; goal: doStep alone >= 2x cheaper)")
    for reading in ("doStep alone", "all outputs"):
        py = statistics.median(fmpy_rows[reading, "pythonfmu"]) * 1e6
        c = statistics.median(fmpy_rows[reading, "native C"]) * 1e6
        print(f"  {reading:<14} pythonfmu {py:6.2f} us/step, native {c:6.2f} us/step: "
              f"{py / c:5.2f} x cheaper")
    import fmpy

    host = work / "fmi2_host"
    subprocess.run([find_compiler(), "-std=c99", "-O2", "-I",
                    str(Path(fmpy.__file__).parent / "c-code"),
                    str(HERE.parent / "tests" / "c_host" / "fmi2_host.c"), "-ldl", "-o",
                    str(host)], check=True, capture_output=True)
    native = statistics.median(c_host_ns_per_step(native_fmu, work, host,
                                                  {"PATH": os.defpath}, host_steps)
                               for _ in range(5))
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var(
        "INSTSONAME")
    python_env = {"PATH": os.defpath, "LD_PRELOAD": str(libpython),
                  "PYTHONHOME": sys.base_prefix}
    python = statistics.median(c_host_ns_per_step(python_fmu, work, host, python_env,
                                                  host_steps) for _ in range(3))
    print(f"in the C host of the tests (doStep + getReal of 5 + getInteger per step, "
          f"{host_steps:,} steps of 1e-6 s; goal: native <= 200 ns)")
    print(f"  native C build     {native:9.1f} ns/step (no Python in the process)")
    print(f"  pythonfmu build    {python:9.1f} ns/step (libpython preloaded): "
          f"{python / native:6.0f} x the native")


if __name__ == "__main__":
    main()
