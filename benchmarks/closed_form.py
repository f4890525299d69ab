"""Closed-form throughput against bare numpy.sin, measured side by side in one run.

1,000 cases x 10,000 time points. Each round times numpy.sin over an array of the same
size, then the closed form; the ratio of the medians over the rounds is reported, so that
the machine's load affects both alike. Goal (issue [core]): within 3x of numpy.sin.

    .venv/bin/python benchmarks/closed_form.py [--rounds 7] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from crashfmu import Inversion

CASES, POINTS = 1000, 10_000
SMOKE_CASES, SMOKE_POINTS = 20, 200  # --smoke: checks that it runs, in well under a second


def measure(rounds: int, cases: int = CASES, points: int = POINTS) -> dict[str, float]:
    rng = np.random.default_rng(0)
    inv = Inversion(rng.uniform(800, 2500, cases), rng.uniform(5, 20, cases),
                    rng.uniform(0.3, 0.9, cases), rng.uniform(0.05, 0.5, cases))
    t = np.linspace(0.0, 0.15, points)
    angles = rng.uniform(0.0, 3.0, (cases, points))
    timings: dict[str, list[float]] = {"numpy.sin": [], "kinematics (a, v, x)": [],
                                       "history (a, v, x, crush, F, phase)": []}
    jobs = {"numpy.sin": lambda: np.sin(angles),
            "kinematics (a, v, x)": lambda: inv.kinematics(t),
            "history (a, v, x, crush, F, phase)": lambda: inv.history(t)}
    for _ in range(rounds):
        for name, job in jobs.items():
            start = time.perf_counter()
            job()
            timings[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in timings.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes, one round: checks that it runs; figures mean nothing")
    args = parser.parse_args()
    cases, points = (SMOKE_CASES, SMOKE_POINTS) if args.smoke else (CASES, POINTS)
    rounds = 1 if args.smoke else args.rounds
    medians = measure(rounds, cases, points)
    samples = cases * points
    base = medians["numpy.sin"]
    print(f"closed form, {cases} cases x {points} times = {samples:.0e} samples, "
          f"median of {rounds} interleaved rounds")
    for name, seconds in medians.items():
        print(f"  {name:<36} {seconds * 1e3:8.1f} ms  {samples / seconds / 1e6:8.1f} "
              f"M samples/s  {seconds / base:5.2f} x numpy.sin")


if __name__ == "__main__":
    main()
