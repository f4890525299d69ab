"""Sweep throughput, side by side in one run.

1. 2,000 CrashPulse cases at 1e-4 s steps: throughput with 1 and with 2 local Dask worker
   processes (goal >= 1.7x on 2 cores), and the per-case cost against a bare loop over one
   FMU instance in this process (goal <= 1.2x).
2. A closed-form study of 1,000,000 cases: cases per second for the quantities the closed
   form gives directly (goal >= 1e6/s on one core), and with a history-based metric (the
   OLC) for a smaller study, whose rate is per case.
3. ``crashfmu sweep`` as a user runs it, in a process of its own: a closed-form study of
   1e7 cases end to end (goal >= 2 million cases/s, peak RSS < 2 GB: memory bounded by
   the chunk, not the study), and a study of 1e8 cases refused without --max-cases (goal
   < 1 s, with nothing written).

    .venv/bin/python benchmarks/sweep.py [--cases 2000] [--only-cli] [--smoke] [--fmus DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crashfmu.studies.evaluate import evaluate_chunk, evaluate_columns
from crashfmu.studies.runner import run_study
from crashfmu.studies.study import case_ids, load_study

STUDY = """
model = "{model}"
metrics = {metrics}
step = 1e-4
[fixed]
mass = 1300.0
x_max = 0.6
[vary]
speed = {{ from = 6.0, to = 16.0, steps = {speeds} }}
e = {{ from = 0.1, to = 0.5, steps = {es} }}
"""


def study_file(folder: Path, name: str, model: str, metrics: list[str], speeds: int,
               es: int) -> Path:
    path = folder / f"{name}.toml"
    text = STUDY.format(model=model, metrics=metrics, speeds=speeds, es=es)
    if model == "closed-form":  # the closed form has no step: its pulse is exact
        text = text.replace("step = 1e-4\n", "")
    path.write_text(text)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=2000)
    parser.add_argument("--only-cli", action="store_true",
                        help="only part 3: crashfmu sweep at 1e7 and 1e8 cases")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes (40 FMU cases, 1e4 closed-form cases, crashfmu "
                             "sweep at 1e4): checks that it runs; figures mean nothing")
    parser.add_argument("--fmus", type=Path, metavar="DIR",
                        help="a folder of the project's FMUs already built and up to date "
                             "(crashfmu build): used, not built again")
    args = parser.parse_args()
    # Closed-form sizes as (speeds, es): 1e6 cases, and crashfmu sweep's 1e6 and 1e7.
    direct = (1000, 1000)
    cli: tuple[tuple[int, int], ...] = ((1000, 1000), (10_000, 1000))
    if args.smoke:
        args.cases, direct, cli = 40, (100, 100), ((100, 100),)
    if args.only_cli:
        with tempfile.TemporaryDirectory() as tmp:
            command_line(Path(tmp), cli)
        return
    metrics = ["peak_deceleration", "t_max", "delta_v", "olc"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        es = 20
        speeds = max(args.cases // es, 1)
        path = study_file(folder, "crashpulse", "CrashPulse", metrics, speeds, es)
        study = load_study(path)
        n = study.size
        # The bare loop first: it also builds the FMU that the sweeps reuse.
        fmu_out = folder / "bare"
        fmu_out.mkdir()
        from crashfmu.project import ensure_fmus

        fmu = str(ensure_fmus(args.fmus or fmu_out)["CrashPulse"])
        columns, why = study.columns()
        start = time.perf_counter()
        evaluate_chunk("CrashPulse", fmu, columns, why, metrics, study.step, None)
        bare = (time.perf_counter() - start) / n
        rates = {}
        for workers in (1, 2):
            start = time.perf_counter()
            result = run_study(study, folder / f"out-{workers}", workers=workers)
            elapsed = time.perf_counter() - start
            assert result.computed == n, result
            rates[workers] = n / elapsed
        print(f"{n} CrashPulse cases at 1e-4 s (metrics {', '.join(metrics)})")
        print(f"  bare loop, one instance in this process  {bare * 1e3:7.2f} ms/case")
        for workers, rate in rates.items():
            print(f"  sweep, {workers} worker process(es)          {1e3 / rate:7.2f} ms/case "
                  f"({rate:6.1f} cases/s, {1 / rate / bare:4.2f} x the bare loop per "
                  f"worker-case {workers / rate / bare:4.2f})")
        print(f"  2 workers / 1 worker throughput: {rates[2] / rates[1]:4.2f} x")

        direct_file = study_file(folder, "direct", "closed-form",
                                 ["peak_deceleration", "t_max", "t_end", "C", "delta_v"],
                                 *direct)
        start = time.perf_counter()
        result = run_study(load_study(direct_file), folder / "out-direct", workers=1,
                           batch_size=200_000)
        elapsed = time.perf_counter() - start
        print(f"closed form, {result.computed} cases, direct quantities, 1 worker: "
              f"{result.computed / elapsed:10.0f} cases/s ({elapsed:.1f} s, study file "
              f"to Parquet)")
        columns, why = load_study(direct_file).columns()
        start = time.perf_counter()
        case_ids(columns)
        evaluate_columns(columns, why, ["peak_deceleration", "t_max", "t_end", "C",
                                        "delta_v"])
        inner = time.perf_counter() - start
        print(f"  of which the ids and the vectorised evaluation, in this process: "
              f"{len(why) / inner:10.0f} cases/s ({inner:.2f} s); the rest is reading the "
              f"study and writing Parquet")
        history = study_file(folder, "history", "closed-form", ["olc"], 20, 10)
        start = time.perf_counter()
        result = run_study(load_study(history), folder / "out-history", workers=1)
        elapsed = time.perf_counter() - start
        print(f"closed form, {result.computed} cases, with the OLC (histories at 1e-5 s), "
              f"1 worker: {result.computed / elapsed:10.1f} cases/s")
        command_line(folder, cli)


#: ``crashfmu sweep ARGS`` in a process of its own that says, last on stderr, its CPU time
#: and peak RSS: VmHWM, its own (ru_maxrss would count the benchmark forked before exec).
_SWEEP = ("import resource, sys\n"
          "from crashfmu.cli import main\n"
          "status = main(sys.argv[1:])\n"
          "use = resource.getrusage(resource.RUSAGE_SELF)\n"
          "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
          "print('peak RSS', use.ru_utime + use.ru_stime, hwm.split()[1], file=sys.stderr)\n"
          "sys.exit(status)\n")


def _run(command: list[str]) -> tuple[float, int, str, float]:
    """Wall time [s], exit status, stderr and peak RSS [MB] of ``crashfmu sweep``, start
    to exit, in a process of its own; its CPU time [s] is printed (the machine is shared:
    the wall time also counts what other processes took)."""
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("peak RSS "), done.stderr
    cpu = float(last.split()[-2])
    print(f"  [{seconds:.2f} s wall, {cpu:.2f} s CPU, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores]")
    return (seconds, done.returncode, done.stderr.rsplit("peak RSS", 1)[0],
            int(last.split()[-1]) / 1024)


def command_line(folder: Path, sizes: tuple[tuple[int, int], ...]) -> None:
    """Part 3: ``crashfmu sweep`` end to end, from its start to its exit, on closed-form
    studies of ``sizes`` (speeds, es) cases (1e6 and 1e7 for the figures)."""
    sweep = [sys.executable, "-c", _SWEEP, "sweep"]
    metrics = ["peak_deceleration", "t_max", "t_end", "C", "delta_v"]
    # 1e6 beside 1e7: memory bounded by the chunk gives the same peak for both.
    for speeds, es in sizes:
        cases = float(speeds * es)
        big = study_file(folder, f"direct-{cases:.0e}", "closed-form", metrics, speeds, es)
        out = folder / f"out-{cases:.0e}"
        seconds, status, err, peak = _run([*sweep, str(big), "--out", str(out), "--json"])
        assert status == 0, err
        size = os.path.getsize(out / "results.parquet") / 1e6
        print(f"crashfmu sweep, closed form, {cases:.0e} cases (5 direct metrics), one "
              f"process, start to exit: {cases / seconds / 1e6:5.2f} million cases/s "
              f"({seconds:.2f} s), peak RSS {peak:.0f} MB, results.parquet {size:.0f} MB")
    again, status, err, peak = _run([*sweep, str(big), "--out", str(out), "--json"])
    assert status == 0, err
    print(f"  the same again (complete: read, nothing written): {again:.2f} s, peak RSS "
          f"{peak:.0f} MB")
    huge = study_file(folder, "direct-1e8", "closed-form",
                      ["peak_deceleration", "t_max", "t_end", "C", "delta_v"], 100_000, 1000)
    seconds, status, err, peak = _run([*sweep, str(huge), "--out",
                                       str(folder / "out-1e8")])
    assert status == 2, err
    assert not (folder / "out-1e8").exists()
    print(f"crashfmu sweep, 1e8 cases, no --max-cases: refused in {seconds:.2f} s (exit "
          f"{status}, start to exit, peak RSS {peak:.0f} MB):\n  {err.strip()}")


if __name__ == "__main__":
    main()
