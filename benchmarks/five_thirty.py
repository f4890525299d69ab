"""The cost per study case of the 5-30 rule's fire time, before and after its closed form
and cache, measured side by side in one run.

A study calls ``with_overrides`` for every case (crashfmu.studies.evaluate), and the
airbag's fire time follows the 5-30 rule. Here the cases change only the belt's damping,
as a restraint study does. "search": the rule as it was, a bisection over the vectorised
closed form (``five_thirty_time`` on ``Inversion.kinematics``, 51 calls a case) plus the
rest of ``with_overrides``; "now": ``with_overrides`` as it is (the loading phase's
equation solved by Newton's method, cached on the vehicle). The ratio of the medians is
reported, so that the machine's load affects both alike.

    .venv/bin/python benchmarks/five_thirty.py [--cases 200] [--rounds 5] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from crashfmu import CrashParameters, Inversion
from crashfmu.pulse.metrics import five_thirty_time
from crashfmu.systems.run import with_overrides
from crashfmu.systems.ssp import load_system_source

SYSTEM = (Path(__file__).resolve().parents[1] / "system_models" / "systems"
          / "BeltAirbagOccupantTwoWay.toml")


def measure(cases: int, rounds: int) -> dict[str, float]:
    """Median seconds per case of each way, over ``rounds`` rounds of ``cases`` cases."""
    system = load_system_source(SYSTEM)
    vehicle = system.bound("vehicle")
    params = CrashParameters(mass=vehicle["mass"], speed=vehicle["speed"],
                             x_max=vehicle["x_max"], e=vehicle["e"])
    dampings = [500.0 + 10.0 * i for i in range(cases)]

    def search() -> None:
        for damping in dampings:
            inversion = Inversion.from_parameters(params)

            def displacement(t: float, inversion: Inversion = inversion) -> float:
                return float(inversion.kinematics(t)[2])
            five_thirty_time(displacement, params.speed)
            with_overrides(system, {"belt.damping": damping})

    def now() -> None:
        for damping in dampings:
            with_overrides(system, {"belt.damping": damping})

    timings: dict[str, list[float]] = {"search": [], "now": []}
    for _ in range(rounds):
        for name, job in (("search", search), ("now", now)):
            start = time.perf_counter()
            job()
            timings[name].append((time.perf_counter() - start) / cases)
    return {name: statistics.median(values) for name, values in timings.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--smoke", action="store_true", help="3 cases, 1 round")
    args = parser.parse_args()
    cases, rounds = (3, 1) if args.smoke else (args.cases, args.rounds)
    result = measure(cases, rounds)
    print(f"with_overrides per case, {cases} cases changing belt.damping, "
          f"median of {rounds} rounds")
    print(f"  5-30 by search (before): {result['search'] * 1e3:8.3f} ms")
    print(f"  now (closed form, cached): {result['now'] * 1e3:8.3f} ms")
    print(f"  ratio: {result['search'] / result['now']:.0f}x")


if __name__ == "__main__":
    main()
