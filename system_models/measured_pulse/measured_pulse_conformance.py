"""Writes MeasuredPulse_in.csv and MeasuredPulse_out.csv, the MeasuredPulse's conformance
case, from the exact integral of its default record (run: python
measured_pulse_conformance.py).

The FMU built without a record carries the default of README.md: a half sine of 100 ms
sampled every 2 ms, a_i = -A sin(pi t_i / 0.1) with A = 17 pi / 0.2 m/s2, from 56 km/h
(15.56 m/s), scale 1. Between samples a is linear, so v and x are the polynomials of
README.md; here they are summed interval by interval in exact rational arithmetic
(fractions.Fraction, from the samples' float values), and rounded once at the end. The
case runs to 0.15 s, past the record's end (a = 0 there). The samples sit 0.3 ms past each
millisecond, off the record's sample times. Standard library only, and nothing of crashfmu.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.15  # [s]
SPEED = 15.56  # the default speed [m/s]
DURATION, PEAK, SAMPLES = 0.1, 17.0 * math.pi / 0.2, 51  # the default record (README.md)


def record() -> tuple[list[float], list[float]]:
    """The default record's times [s] and accelerations [m/s2], as floats."""
    times = [i * DURATION / (SAMPLES - 1) for i in range(SAMPLES)]
    return times, [-PEAK * math.sin(math.pi * t / DURATION) for t in times]


def exact(t: float, speed: float = SPEED, scale: float = 1.0) -> tuple[float, float, float]:
    """x [m], v [m/s] and a [m/s2] at t [s] from ``speed`` [m/s], the record's
    acceleration times ``scale``, each the exact value rounded once."""
    times, accelerations = record()
    T = [Fraction(v) for v in times]
    A = [Fraction(v) * Fraction(scale) for v in accelerations]
    when = Fraction(t)
    v, x = Fraction(speed), Fraction(0)
    for i in range(len(T) - 1):
        if when <= T[i]:
            break
        h = min(when, T[i + 1]) - T[i]
        slope = (A[i + 1] - A[i]) / (T[i + 1] - T[i])
        x += v * h + A[i] * h**2 / 2 + slope * h**3 / 6
        v += A[i] * h + slope * h**2 / 2
        a = A[i] + slope * h
    if when > T[-1]:
        x += v * (when - T[-1])
        a = Fraction(0)
    return float(x), float(v), float(a)


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "MeasuredPulse_in.csv").open("w") as out:
        out.write("time\n")
        for i in range(n + 1):
            out.write(f"{i * STEP!r}\n")
    with (out_dir / "MeasuredPulse_out.csv").open("w") as out:
        out.write("# Exact: the piecewise-linear record integrated in rational arithmetic "
                  "(measured_pulse_conformance.py)\n"
                  "# tolerance x 1e-12 m: the FMU's clock adds 1e-4 s 1500 times (1e-16 s "
                  "of drift at 17 m/s) and sums in floats\n"
                  "# tolerance v 1e-12 m/s: float sums over 50 intervals of 15 m/s\n"
                  "# tolerance a 1e-10 m/s2: 267 m/s2 at a clock that drifts by 1e-16 s\n"
                  "# tolerance crush 1e-12 m: crush is x\n")
        out.write("time,x,v,a,crush\n")
        for k in range(150):  # 0.3 ms past each millisecond: off the samples (every 2 ms)
            t = round(3 + 10 * k) * STEP
            x, v, a = exact(t)
            out.write(f"{t!r},{x!r},{v!r},{a!r},{x!r}\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"speed": 12.0, "mass": 900.0, "scale": 0.7}, {"scale": 0.0}]
#: The pair probe's vehicle: the default record from 12 m/s at half its acceleration.
PAIR_SETTINGS: dict[str, float] = {"speed": 12.0, "scale": 0.5}


def pair_expected(t: float) -> dict[str, float]:
    """x and v at t [s] of the default record from 12 m/s at scale 0.5, exactly."""
    x, v, _ = exact(t, speed=12.0, scale=0.5)
    return {"x": x, "v": v, "scale": 0.5}


if __name__ == "__main__":
    main()
