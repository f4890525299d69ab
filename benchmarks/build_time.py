"""``crashfmu build --backend c`` against ``crashfmu build`` (pythonfmu), side by side.

Each round runs the two commands, in alternating order, each in a fresh process into a
fresh folder (as a user runs them: Python's start, the imports, every model and system);
the ratio of the medians over the rounds is reported, so that the machine's load affects
both alike. Goal (issue 28 §2): the native build takes at most the pythonfmu build's time
(ratio <= 1).

    .venv/bin/python benchmarks/build_time.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The command line, run by this Python (the project's environment).
_CLI = "from crashfmu.cli import main; raise SystemExit(main())"
BACKENDS = ("python", "c")


def build_seconds(backend: str) -> float:
    """Wall time of one ``crashfmu build --backend <backend>`` into a fresh folder [s]."""
    with tempfile.TemporaryDirectory(prefix="crashfmu_bench_") as tmp:
        command = [sys.executable, "-c", _CLI, "build", "--backend", backend,
                   "--out", str(Path(tmp) / "build")]
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        return time.perf_counter() - start


def measure(rounds: int) -> dict[str, float]:
    """The median wall time of each backend's build over ``rounds`` alternating rounds [s]."""
    timings: dict[str, list[float]] = {backend: [] for backend in BACKENDS}
    for index in range(rounds):
        order = BACKENDS if index % 2 == 0 else BACKENDS[::-1]
        for backend in order:
            timings[backend].append(build_seconds(backend))
    return {backend: statistics.median(values) for backend, values in timings.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="rounds (default 5)")
    args = parser.parse_args(argv)
    build_seconds("c")  # the C run loop is compiled once and cached: not part of a build
    medians = measure(args.rounds)
    print(f"crashfmu build, median of {args.rounds} alternating rounds "
          f"(goal: --backend c <= 1.0x pythonfmu)")
    for backend, seconds in medians.items():
        print(f"  --backend {backend:<7} {seconds:6.2f} s")
    print(f"  ratio c / python: {medians['c'] / medians['python']:.2f} x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
