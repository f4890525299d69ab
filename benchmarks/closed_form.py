"""Closed-form throughput against bare numpy.sin, measured side by side in one run.

1,000 cases x 10,000 time points. Each round times numpy.sin over an array of the same
size, then the closed form; the ratio of the medians over the rounds is reported, so that
the machine's load affects both alike. Goal (issue [core]): within 3x of numpy.sin.

    .venv/bin/python benchmarks/closed_form.py [--rounds 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from crashfmu import Inversion

CASES, POINTS = 1000, 10_000


def measure(rounds: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    inv = Inversion(rng.uniform(800, 2500, CASES), rng.uniform(5, 20, CASES),
                    rng.uniform(0.3, 0.9, CASES), rng.uniform(0.05, 0.5, CASES))
    t = np.linspace(0.0, 0.15, POINTS)
    angles = rng.uniform(0.0, 3.0, (CASES, POINTS))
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
    args = parser.parse_args()
    medians = measure(args.rounds)
    samples = CASES * POINTS
    base = medians["numpy.sin"]
    print(f"closed form, {CASES} cases x {POINTS} times = {samples:.0e} samples, "
          f"median of {args.rounds} interleaved rounds")
    for name, seconds in medians.items():
        print(f"  {name:<36} {seconds * 1e3:8.1f} ms  {samples / seconds / 1e6:8.1f} "
              f"M samples/s  {seconds / base:5.2f} x numpy.sin")


if __name__ == "__main__":
    main()
