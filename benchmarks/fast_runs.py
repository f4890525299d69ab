"""The C run loop against fmpy, side by side in one run: the goals of [fast runs].

Every figure is a median of alternating rounds, warm (each engine has run once before the
timing), on the project's native builds of this checkout:

1. the baseline: fmpy's ``simulate_fmu`` of CrashPulse alone, 1500 steps of 0.1 ms, its
   outputs recorded (what every ratio below is taken against);
2. one coupled two-way case (BeltedOccupantTwoWay, the same 1500 steps, every output of
   every component recorded): the C master (goal <= 0.1x), from the .ssp (what
   ``crashfmu system`` runs: the .ssp read, its FMUs read from it, instantiated, run),
   from scratch on extracted FMUs, and on open instances, beside the fmpy master,
   libcosim and fmpy's container FMU of the same system stepped by the run loop (it
   steps its components in order: the resolved scheme, and only that);
3. the FMUs' own cost: the three FMUs stepped by the run loop with no exchange and nothing
   recorded (a lower bound of what any host can reach);
4. one CrashPulse case in a study (``evaluate_batch``; goal <= 0.05x), with the metrics the
   FMU gives (calculated parameters) and with pulse metrics computed from its history;
5. a system study of 2,000 cases on a LocalCluster of 2 workers (goal >= 300 cases/s);
6. ``crashfmu system ... --json`` wall time in a fresh process (goal <= 0.5 s).

    .venv/bin/python benchmarks/fast_runs.py [--rounds 7] [--cases 2000] [--smoke] [--fmus DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

STEP, STOP = 1e-4, 0.15
N = round(STOP / STEP)


def median_time(fn: Callable[[], object], rounds: int) -> float:
    return statistics.median(_timed(fn) for _ in range(rounds))


def _timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--cases", type=int, default=2000)
    parser.add_argument("--smoke", action="store_true",
                        help="one round, a study of 20 cases, one --json run: checks that "
                             "it runs; figures mean nothing")
    parser.add_argument("--fmus", type=Path, metavar="DIR",
                        help="a folder of the project's native builds already made "
                             "(crashfmu build --backend native): used, not built again")
    args = parser.parse_args()
    if args.smoke:
        args.rounds, args.cases = 1, 20

    from fmpy import simulate_fmu

    from crashfmu.fmu.runloop import NativeUnit, RunPlan, run_plan
    from crashfmu.project import build_all
    from crashfmu.studies.evaluate import evaluate_batch
    from crashfmu.systems.fast import FastInstances, run_fast
    from crashfmu.systems.master import run_libcosim, run_python_master, system_fmus

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)  # what the benchmark writes; the FMUs it reads are in built
        built = args.fmus or out
        if args.fmus is None:
            build_all(out, backend="native")
        crashpulse = built / "CrashPulse.fmu"
        ssp = built / "BeltedOccupantTwoWay.ssp"
        container = built / "BeltedOccupantTwoWay.fmu"

        def baseline() -> object:
            return simulate_fmu(str(crashpulse), stop_time=STOP, step_size=STEP,
                                output_interval=STEP)

        rows: list[tuple[str, float]] = []
        with system_fmus(ssp) as (bound, fmus):
            open_c = FastInstances(fmus)
            # "All outputs recorded": every Real output of every component, 14 columns
            # (the fmpy master reads what it records with getReal, so not the Integer
            # phase, which the run loop could record too).
            system = replace(bound, record={
                f"{u.name}.{n}": (u.name, n) for u in open_c.units for n in u.outputs()
                if u.variable(n).type == "Real"})
            bare = FastInstances(fmus)
            with NativeUnit(container, "container") as packed:
                packed_plan = RunPlan([packed], columns=[(0, n) for n in packed.outputs()])
                own = RunPlan(bare.units, order=[0, 1, 2])
                tasks: dict[str, Callable[[], object]] = {
                    "simulate_fmu, CrashPulse alone (fmpy)": baseline,
                    "C master, from the .ssp (crashfmu system's run, resolved)":
                        lambda: from_ssp(ssp, system),
                    "C master, from scratch (resolved)":
                        lambda: run_fast(system, fmus, scheme="resolved"),
                    "C master, open instances (resolved)":
                        lambda: open_c.run(system, scheme="resolved"),
                    "C master, open instances (jacobi)":
                        lambda: open_c.run(system, scheme="jacobi"),
                    "fmpy's container FMU in the run loop (resolved)":
                        lambda: run_plan(packed_plan, N, STEP),
                    "fmpy master (resolved)":
                        lambda: run_python_master(system, fmus, scheme="resolved"),
                    "libcosim (jacobi)": lambda: run_libcosim(ssp),
                    "the FMUs' own steps (run loop, no exchange, no record)":
                        lambda: run_plan(own, N, STEP),
                }
                for task in tasks.values():
                    task()  # warm: libraries loaded, caches filled
                times: dict[str, list[float]] = {name: [] for name in tasks}
                for _ in range(args.rounds):
                    for name, task in tasks.items():
                        times[name].append(_timed(task))
                rows += [(name, statistics.median(found)) for name, found in times.items()]
            open_c.close()
            bare.close()

        case = [("c1", {"mass": 1400.0, "speed": 15.0})]
        for metrics in (["t_max", "k", "t_end"], ["peak_deceleration", "delta_v", "olc"]):
            evaluate_batch("CrashPulse", str(crashpulse), case, metrics, STEP, STOP)
            rows.append((f"one CrashPulse study case, metrics {', '.join(metrics)}",
                         median_time(lambda m=metrics: evaluate_batch(  # type: ignore[misc]
                             "CrashPulse", str(crashpulse), case, m, STEP, STOP),
                             args.rounds * 3)))

        base = rows[0][1]
        print(f"recorded: {len(system.record)} columns ({', '.join(system.record)})")
        print(f"one run of {N} steps of {STEP * 1e3:g} ms, medians of {args.rounds} "
              f"alternating warm rounds (load average {os.getloadavg()[0]:.1f} on "
              f"{os.cpu_count()} cores)")
        print(f"  {'':<58} {'ms':>8} {'x simulate_fmu':>15}")
        for name, seconds in rows:
            print(f"  {name:<58} {seconds * 1e3:8.3f} {seconds / base:15.3f}")

        rate, seconds, steady, first, per_case = system_study(out, args.cases, built)
        print(f"\nsystem study of {args.cases} cases (BeltedOccupantTwoWay, belt slack x "
              f"load limit, resolved, batches of 100) on 2 workers (goal >= 300 cases/s):")
        print(f"  whole study, cluster start included: {seconds:.2f} s, {rate:.0f} cases/s")
        print(f"  once the workers run (first batch stored at {first:.2f} s): "
              f"{steady:.0f} cases/s; {per_case * 1e3:.2f} ms a case on a worker, of which "
              f"the run loop's run is the 'C master, open instances (resolved)' row")

        walls, cpus = [], []
        json_runs = 1 if args.smoke else 5
        for _ in range(json_runs):
            wall, cpu = json_run(ssp, out / "json")
            walls.append(wall)
            cpus.append(cpu)
        print(f"crashfmu system BeltedOccupantTwoWay.ssp --json: {statistics.median(walls):.2f}"
              f" s wall, {statistics.median(cpus):.2f} s CPU, median of {json_runs} (goal "
              f"<= 0.5 s wall)")


def from_ssp(ssp: Path, recorded: object) -> object:
    """What ``crashfmu system --engine native`` runs, metrics apart: the .ssp read, its FMUs
    read from the archive (``ssp_fmus``), instantiated, run and freed."""
    from crashfmu.systems.fast import run_fast, ssp_fmus
    from crashfmu.systems.ssp import read_ssp

    system = read_ssp(ssp)
    return run_fast(replace(system, record=recorded.record),  # type: ignore[attr-defined]
                    ssp_fmus(ssp, system), scheme="resolved")


def system_study(out: Path, cases: int, built: Path
                 ) -> tuple[float, float, float, float, float]:
    """Cases per second of a whole study (cluster start, build check and storage
    included) of ``cases`` cases on 2 workers; the study's FMUs are copies of ``built``'s
    native builds."""
    from crashfmu.studies.runner import run_study
    from crashfmu.studies.study import load_study

    side = max(int(cases ** 0.5), 1)
    study_file = out / "study.toml"
    study_file.write_text(
        'model = "BeltedOccupantTwoWay.ssp"\nbackend = "native"\n'
        'metrics = ["occupant_peak_deceleration", "occupant_excursion", "belt_peak_force"]\n'
        "[vary]\n"
        f'"belt.slack" = {{ from = 0.0, to = 0.08, steps = {side} }}\n'
        f'"belt.load_limit" = {{ from = 4000.0, to = 12000.0, steps = {cases // side} }}\n')
    study = load_study(study_file)
    results = out / "study"
    # The FMUs of the study are built once before the clock starts, as a rerun finds them.
    from crashfmu.project import ensure_fmus

    shutil.copytree(built, results / "fmus-native",
                    ignore=lambda _, names: [n for n in names if not n.endswith((".fmu", ".ssp"))])
    ensure_fmus(results / "fmus-native", backend="native")  # up to date: nothing built
    marks: list[tuple[int, float]] = []
    start = time.perf_counter()
    result = run_study(study, results, workers=2, batch_size=100,
                       progress=lambda done, _total, _s: marks.append(
                           (done, time.perf_counter())))
    seconds = time.perf_counter() - start
    table = result.table(["status", "seconds"])  # a method: the results read from disk
    failed = [m for m in table.column("status").to_pylist() if m != "ok"]
    if failed:
        raise SystemExit(f"{len(failed)} cases failed")
    # Once both workers run: from the first stored batch to the last.
    (first, t_first), (last, t_last) = marks[0], marks[-1]
    steady = (last - first) / (t_last - t_first) if t_last > t_first else float("nan")
    per_case = float(np.mean(table.column("seconds").to_numpy()))
    return table.num_rows / seconds, seconds, steady, t_first - start, per_case


def json_run(ssp: Path, out: Path) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    command = Path(sys.executable).parent / "crashfmu"
    subprocess.run([str(command), "system", str(ssp), "--json", "--out", str(out)],
                   check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


if __name__ == "__main__":
    main()
