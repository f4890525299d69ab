"""Writes Occupant_in.csv and Occupant_out.csv, the occupant's conformance case, from the
exact solution (run: python occupant_conformance.py).

Constant forces F_belt = 2000 N and F_airbag = 500 N on the default occupant (77.7 kg,
13.89 m/s): a constant deceleration, so x = v0 t - F t^2 / (2 m), v = v0 - F t / m and
a = -F / m, F = F_belt + F_airbag. Standard library only, and nothing of crashfmu: the
expected values do not come from the model under test.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.1  # [s]
MASS, SPEED = 77.7, 13.89  # the defaults [kg], [m/s] (README.md)
F_BELT, F_AIRBAG = 2000.0, 500.0  # [N]


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "Occupant_in.csv").open("w") as out:
        out.write("time,F_belt,F_airbag\n")
        for i in range(n + 1):
            out.write(f"{i * STEP!r},{F_BELT!r},{F_AIRBAG!r}\n")
    force = F_BELT + F_AIRBAG
    with (out_dir / "Occupant_out.csv").open("w") as out:
        out.write("# Exact: constant forces, x = v0 t - F t^2/(2 m), v = v0 - F t/m, "
                  "a = -F/m (occupant_conformance.py)\n"
                  "# tolerance x 1e-9 rounding of 1000 exact parabola steps of a 1.4 m path\n"
                  "# tolerance v 1e-9 rounding of 1000 steps of 13.89 m/s\n"
                  "# tolerance a 1e-9 one division, to rounding\n"
                  "# tolerance F_restraint 1e-9 one sum, to rounding\n")
        out.write("time,x,v,a,F_restraint\n")
        for k in range(100):  # 0.3 ms past each millisecond, a step after the start
            t = round(3 + 10 * k) * STEP
            x = SPEED * t - force * t * t / (2 * MASS)
            v = SPEED - force * t / MASS
            out.write(f"{t!r},{x!r},{v!r},{-force / MASS!r},{force!r}\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter and input values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"mass": 80.0, "speed": 12.5, "F_belt": 2000.0}, {"speed": -1.0}]
#: The pair probe's occupant: 80 kg at 12.5 m/s, held by 2 kN.
PAIR_SETTINGS: dict[str, float] = {"mass": 80.0, "speed": 12.5, "F_belt": 2000.0}


def pair_expected(t: float) -> dict[str, float]:
    """m x'' = -F_belt at t [s]: x = v t - F t^2 / (2 m)."""
    return {"x": 12.5 * t - 2000.0 / 80.0 * t * t / 2.0, "v": 12.5 - 2000.0 / 80.0 * t,
            "mass": 80.0}


if __name__ == "__main__":
    main()
