"""Sweep throughput, side by side in one run.

1. 2,000 CrashPulse cases at 1e-4 s steps: throughput with 1 and with 2 local Dask worker
   processes (goal >= 1.7x on 2 cores), and the per-case cost against a bare loop over one
   FMU instance in this process (goal <= 1.2x).
2. A closed-form study of 1,000,000 cases: cases per second for the quantities the closed
   form gives directly (goal >= 1e6/s on one core), and with a history-based metric (the
   OLC) for a smaller study, whose rate is per case.

    .venv/bin/python benchmarks/sweep.py [--cases 2000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from crashfmu.studies.evaluate import evaluate_batch, evaluate_columns
from crashfmu.studies.runner import run_study
from crashfmu.studies.study import case_id, case_ids, load_study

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
    path.write_text(STUDY.format(model=model, metrics=metrics, speeds=speeds, es=es))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=2000)
    args = parser.parse_args()
    metrics = ["peak_deceleration", "t_max", "delta_v", "olc"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        es = 20
        speeds = max(args.cases // es, 1)
        path = study_file(folder, "crashpulse", "CrashPulse", metrics, speeds, es)
        study = load_study(path)
        n = len(study.cases())
        # The bare loop first: it also builds the FMU that the sweeps reuse.
        fmu_out = folder / "bare"
        fmu_out.mkdir()
        from crashfmu.project import ensure_fmus

        fmu = str(ensure_fmus(fmu_out)["CrashPulse"])
        batch = [(case_id(c), c) for c in study.cases()]
        start = time.perf_counter()
        evaluate_batch("CrashPulse", fmu, batch, metrics, study.step, None)
        bare = (time.perf_counter() - start) / n
        rates = {}
        for workers in (1, 2):
            start = time.perf_counter()
            result = run_study(study, folder / f"out-{workers}", workers=workers)
            elapsed = time.perf_counter() - start
            assert result.computed == n
            rates[workers] = n / elapsed
        print(f"{n} CrashPulse cases at 1e-4 s (metrics {', '.join(metrics)})")
        print(f"  bare loop, one instance in this process  {bare * 1e3:7.2f} ms/case")
        for workers, rate in rates.items():
            print(f"  sweep, {workers} worker process(es)          {1e3 / rate:7.2f} ms/case "
                  f"({rate:6.1f} cases/s, {1 / rate / bare:4.2f} x the bare loop per "
                  f"worker-case {workers / rate / bare:4.2f})")
        print(f"  2 workers / 1 worker throughput: {rates[2] / rates[1]:4.2f} x")

        direct = study_file(folder, "direct", "closed-form",
                            ["peak_deceleration", "t_max", "t_end", "C", "delta_v"], 1000, 1000)
        start = time.perf_counter()
        result = run_study(load_study(direct), folder / "out-direct", workers=1,
                           batch_size=200_000)
        elapsed = time.perf_counter() - start
        print(f"closed form, {result.computed} cases, direct quantities, 1 worker: "
              f"{result.computed / elapsed:10.0f} cases/s ({elapsed:.1f} s, study file "
              f"to Parquet)")
        columns, why = load_study(direct).columns()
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


if __name__ == "__main__":
    main()
