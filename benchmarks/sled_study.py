"""A sled study: restraint settings over measured pulses, on 2 workers (goal >= 300 cases/s).

A study of BeltedOccupantOneWay with its vehicle replaced by each of three measured pulses
(NHTSA 10146 curve 93 at CFC 60, and NHTSA 7504 and 7751 at 56 km/h, from
``../shared/data``; where a folder is absent, a pulse of the 10146 record scaled to 0.9
and 1.1 stands in and the output says so) x ``--settings`` restraint settings (belt slack
x load limit), native builds (MeasuredPulse's pythonfmu one where it has no C file yet: the
output says which build ran),
on a LocalCluster of 2 workers, in batches of 100; beside it, the same grid on the paper's
vehicle at three speeds. ``--figure PATH`` writes docs/studies.md's figure: the largest
excursion over the load limit, a line per pulse.

    .venv/bin/python benchmarks/sled_study.py [--settings 1000] [--smoke] [--fmus DIR]
        [--figure docs/images/sled_study.png]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
NHTSA_10146 = DATA / "nhtsa" / "10146"
CRASH_SIM = DATA / "crash-sim"


def pulses() -> tuple[list[str], str]:
    """The study's three pulses as TOML inline tables, and a note of any stand-in."""
    if not NHTSA_10146.is_dir():
        raise SystemExit(f"{NHTSA_10146} is absent: the benchmark needs a measured pulse")
    found = [f'{{ file = "{NHTSA_10146}", channel = "93", cfc = 60 }}']
    note = ""
    for name in ("nhtsa7504_curve94.csv", "nhtsa7751_curve94.csv"):
        if (CRASH_SIM / name).is_file():
            found.append(f'{{ file = "{CRASH_SIM / name}", speed = "56km/h" }}')
    if len(found) < 3:  # the 10146 record at other speeds stands in
        note = f"(of {CRASH_SIM}: absent; 10146 at 50 and 64 km/h stand in)"
        found += [f'{{ file = "{NHTSA_10146}", channel = "93", cfc = 60, speed = "{v}km/h" }}'
                  for v in (50, 64)][:3 - len(found)]
    return found, note


def figure(out: Path, found: list[str], built: Path, path: Path) -> Path:
    """The figure of docs/studies.md: the largest excursion over the load limit (8-24 kN:
    the lumped occupant's belt carries the whole body), a line per pulse (slack 30 mm),
    from a study of its own (the timed one varies three parameters; a figure draws two)."""
    from crashfmu.studies.output import study_figures
    from crashfmu.studies.runner import run_study
    from crashfmu.studies.study import load_study

    study_file = out / "sled_over_load_limit.toml"
    study_file.write_text(
        'model = "BeltedOccupantOneWay.ssp"\nbackend = "native"\n'
        'metrics = ["occupant_excursion"]\nstop = 0.15\n[fixed]\n"belt.slack" = 0.03\n'
        '[vary]\n"belt.load_limit" = { from = 8000.0, to = 24000.0, steps = 17 }\n'
        f"pulse = [{', '.join(found)}]\n")
    study = load_study(study_file)
    shutil.copytree(built, out / "figure" / "fmus-native")
    result = run_study(study, out / "figure", workers=2)
    made = study_figures(study, result.path, out / "figures")
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(made["occupant_excursion"], path)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", type=int, default=1000,
                        help="restraint settings per pulse (default 1000)")
    parser.add_argument("--smoke", action="store_true",
                        help="4 settings per pulse: checks that it runs; figures mean nothing")
    parser.add_argument("--fmus", type=Path, metavar="DIR",
                        help="a folder of the project's native builds already made "
                             "(crashfmu build --backend native): used, not built again")
    parser.add_argument("--figure", type=Path, metavar="PATH",
                        help="write the study's figure of peak occupant deceleration here")
    args = parser.parse_args()
    if args.smoke:
        args.settings = 4

    from crashfmu.fmu.content_cache import is_native
    from crashfmu.project import build_all, ensure_fmus
    from crashfmu.studies.runner import run_study
    from crashfmu.studies.study import load_study

    backend = "native"  # MeasuredPulse's own build follows (pythonfmu where it has no C)
    found, note = pulses()
    side = next(n for n in range(max(int(args.settings ** 0.5), 2), 1, -1)
                if args.settings % n == 0)  # slack x load limit = settings exactly
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        study_file = out / "sled.toml"
        study_file.write_text(
            'model = "BeltedOccupantOneWay.ssp"\n'
            f'backend = "{backend}"\n'
            'metrics = ["occupant_peak_deceleration", "occupant_excursion", "belt_peak_force"]\n'
            "stop = 0.12\n"
            "[vary]\n"
            f"pulse = [{', '.join(found)}]\n"
            f'"belt.slack" = {{ from = 0.0, to = 0.08, steps = {side} }}\n'
            f'"belt.load_limit" = {{ from = 8000.0, to = 24000.0, '
            f'steps = {args.settings // side} }}\n')
        study = load_study(study_file)
        results = out / "study"
        folder = results / "fmus-native"
        # The project's FMUs built before the clock starts, as a rerun finds them; the
        # MeasuredPulse FMUs of the pulses are built inside the study (timed).
        if args.fmus is not None:
            shutil.copytree(args.fmus, folder, ignore=lambda _, names: [
                n for n in names if not n.endswith((".fmu", ".ssp"))])
        else:
            build_all(folder, backend=backend)
        ensure_fmus(folder, backend=backend)
        marks: list[tuple[int, float]] = []
        start = time.perf_counter()
        result = run_study(study, results, workers=2, batch_size=100,
                           progress=lambda done, _total, _s: marks.append(
                               (done, time.perf_counter())))
        seconds = time.perf_counter() - start
        table = result.table(["status", "seconds"])
        failed = [m for m in table.column("status").to_pylist() if m != "ok"]
        if failed:
            raise SystemExit(f"{len(failed)} cases failed: {result.failures[:1]}")
        built = "native" if is_native(results / "pulses" / "0" / "pulse" /
                                      "MeasuredPulse.fmu") else "pythonfmu"
        print(f"sled study: {len(study.pulses)} pulses{' ' + note if note else ''} x "
              f"{study.size // len(study.pulses)} restraint settings = {study.size} cases, "
              f"BeltedOccupantOneWay, MeasuredPulse {built} build, the rest {backend}, "
              f"2 workers")
        for label in study.pulse_labels():
            print(f"  pulse: {label}")
        if args.figure is not None:
            print(f"  figure: {figure(out, found, folder, args.figure)}")
        (first, t_first), (last, t_last) = marks[0], marks[-1]
        steady = (last - first) / (t_last - t_first) if t_last > t_first else float("nan")
        per_case = float(np.mean(table.column("seconds").to_numpy()))
        print(f"  until the first batch is stored (pulses read, their FMUs built, cluster "
              f"started): {t_first - start:.2f} s; {per_case * 1e3:.2f} ms a case on a "
              f"worker")
        print(f"  once both workers run (first stored batch to last): {steady:.0f} cases/s")
        # Side by side, the same grid on the paper's vehicle at three speeds: what the
        # machine gives a system study now (it is shared; the ratio means more).
        paper_file = out / "paper.toml"
        paper_file.write_text(study_file.read_text().replace(
            f"pulse = [{', '.join(found)}]", '"vehicle.speed" = [14.0, 15.56, 17.0]'))
        paper = load_study(paper_file)
        shutil.copytree(folder, out / "paper" / "fmus-native")  # built: not timed
        began = time.perf_counter()
        run_study(paper, out / "paper", workers=2, batch_size=100)
        paper_seconds = time.perf_counter() - began
        print(f"  the same {paper.size} cases on the paper's vehicle (CrashPulse at 3 "
              f"speeds), side by side: {paper_seconds:.2f} s, "
              f"{paper.size / paper_seconds:.0f} cases/s; measured pulses / paper's "
              f"vehicle: {paper_seconds / seconds:.2f}x the rate")
        print(f"  whole study, cluster start and pulse builds included: {seconds:.2f} s, "
              f"{study.size / seconds:.0f} cases/s (goal >= 300)")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
