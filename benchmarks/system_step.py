"""A coupled system's cost and accuracy: engines against single FMUs, schemes against the
monolithic model, side by side in one run.

1. Wall time of one coupled 0.15 s run of BeltedOccupantTwoWay at 1e-4 s steps through
   libcosim and through the project's fmpy master (both schemes), and its ratio to three
   single-FMU runs of the same 1500 steps (CrashPulse, Occupant and Belt each stepped alone
   through fmpy's FMU2Slave, outputs read every step). Medians of alternating rounds.
2. How the coupling error falls with the step, for each scheme: the largest relative error
   of occupant peak deceleration, max excursion, peak belt force and vehicle max crush
   against the monolithic solve_ivp model, for a load-limited belt whose damper alone
   exceeds its limit (10 kN, 3 kN s/m; its peak belt force is the limit, so it is left
   out) and for a stiffer belt without limiter; ``--plot`` draws it (docs/images/).

    .venv/bin/python benchmarks/system_step.py [--rounds 5] [--smoke] [--no-timing] [--plot PNG]
        [--fmus DIR]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from crashfmu.project import build_all
from crashfmu.systems.master import run_libcosim, run_python_master, system_fmus
from crashfmu.verify.monolithic import integrate

STEP, STOP = 1e-4, 0.15
OUTPUTS = {"CrashPulse": ["x", "v", "a", "crush", "F"], "Occupant": ["x", "v", "a"],
           "Belt": ["F", "excursion", "payout"]}


def single_run(fmu: Path, outputs: list[str]) -> float:
    md = read_model_description(str(fmu))
    folder = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="single")
    refs = {v.name: v.valueReference for v in md.modelVariables}
    wanted = [refs[n] for n in outputs]
    start = time.perf_counter()
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    t = 0.0
    for i in range(1, round(STOP / STEP) + 1):
        slave.doStep(t, STEP)
        slave.getReal(wanted)
        t = i * STEP
    elapsed = time.perf_counter() - start
    slave.terminate()
    slave.freeInstance()
    return elapsed


def peaks(run: np.ndarray) -> dict[str, float]:
    return {"occupant peak deceleration": float(np.max(-run["a_occupant"])),
            "max excursion": float(np.max(run["excursion"])),
            "peak belt force": float(np.max(run["belt_force"])),
            "vehicle max crush": float(np.max(run["crush"]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--smoke", action="store_true",
                        help="one round, the two coarsest steps: checks that it runs; "
                             "figures mean nothing")
    parser.add_argument("--no-timing", action="store_true", help="the accuracy part only")
    parser.add_argument("--fmus", type=Path, metavar="DIR",
                        help="a folder of the project's FMUs and systems already built "
                             "(crashfmu build): used, not built again")
    parser.add_argument("--plot", type=Path, help="draw the error against the step here")
    args = parser.parse_args()
    if args.smoke:
        args.rounds = 1
    steps = STEPS[:2] if args.smoke else STEPS
    with tempfile.TemporaryDirectory() as tmp:
        out = args.fmus or Path(tmp)
        if args.fmus is None:
            build_all(out)
        ssp = out / "BeltedOccupantTwoWay.ssp"
        times: dict[str, list[float]] = {k: [] for k in (
            "libcosim (jacobi)", "fmpy master (jacobi)", "fmpy master (resolved)",
            "three single-FMU runs")}
        with system_fmus(ssp) as (system, fmus):
            for _ in range(0 if args.no_timing else args.rounds):
                start = time.perf_counter()
                run_libcosim(ssp, step=STEP, stop=STOP)
                times["libcosim (jacobi)"].append(time.perf_counter() - start)
                for scheme in ("jacobi", "resolved"):
                    start = time.perf_counter()
                    run_python_master(system, fmus, step=STEP, stop=STOP, scheme=scheme)
                    times[f"fmpy master ({scheme})"].append(time.perf_counter() - start)
                times["three single-FMU runs"].append(sum(
                    single_run(out / f"{name}.fmu", names) for name, names in OUTPUTS.items()))
            if not args.no_timing:
                medians = {k: statistics.median(v) for k, v in times.items()}
                base = medians["three single-FMU runs"]
                print(f"one coupled {STOP} s run of {system.name} at {STEP:g} s "
                      f"({round(STOP / STEP)} steps), median of {args.rounds} alternating "
                      f"rounds")
                for name, seconds in medians.items():
                    print(f"  {name:<26} {seconds * 1e3:7.1f} ms  {seconds / base:5.2f} x "
                          f"three single-FMU runs")

            print("\nlargest relative error of the four peak metrics against the monolithic "
                  "model")
            print(f"  {'belt':<34} {'step [s]':>9} {'jacobi':>9} {'resolved':>9}")
            curves: dict[str, list[tuple[float, float, float]]] = {}
            for label, changes in CASES.items():
                case = system.with_parameters(changes)
                for step in steps:
                    errors = []
                    for scheme in ("jacobi", "resolved"):
                        run = run_python_master(case, fmus, step=step, stop=STOP, scheme=scheme)
                        want = peaks(integrate(case, run["time"]))
                        got = peaks(run)
                        if "belt.load_limit" in changes and changes["belt.load_limit"] < 1e9:
                            del want["peak belt force"]  # the limit itself: no test
                        errors.append(max(abs(got[k] - want[k]) / want[k] for k in want))
                    curves.setdefault(label, []).append((step, errors[0], errors[1]))
                    print(f"  {label:<34} {step:9.0e} {errors[0]:9.2e} {errors[1]:9.2e}")
            if args.plot:
                plot(curves, args.plot)


#: The belts of the accuracy part: one whose damper alone exceeds its limit for most of
#: the loading (the limiter law of issue 29), and a stiffer one that is never limited.
CASES = {"limited, 10 kN and 3 kN s/m": {"belt.load_limit": 1e4, "belt.damping": 3e3},
         "stiffer (200 kN/m), no limiter": {"belt.load_limit": 1e9, "belt.stiffness": 2e5}}
STEPS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5)


def plot(curves: dict[str, list[tuple[float, float, float]]], path: Path) -> None:
    """The largest peak error against the step, log-log, with a first-order slope."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    for (label, rows), color in zip(curves.items(), ("tab:blue", "tab:orange"), strict=False):
        steps = np.array([r[0] for r in rows])
        ax.loglog(steps * 1e3, [r[1] * 100 for r in rows], "o-", color=color,
                  label=f"{label}, jacobi")
        ax.loglog(steps * 1e3, [r[2] * 100 for r in rows], "s--", color=color,
                  label=f"{label}, resolved")
    first = max(r[1] for rows in curves.values() for r in rows if r[0] == STEPS[0])
    ax.loglog([STEPS[0] * 1e3, STEPS[-1] * 1e3],
              [first * 100, first * 100 * STEPS[-1] / STEPS[0]], ":", color="grey",
              label="first order")
    ax.set_xlabel("communication step [ms]")
    ax.set_ylabel("largest peak error against the monolithic model [%]")
    ax.set_title("BeltedOccupantTwoWay: coupling error against the step")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
