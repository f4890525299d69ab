"""Writes Airbag_in.csv and Airbag_out.csv, the airbag's conformance case, from the exact
solution (run: python airbag_conformance.py).

The vehicle still, the occupant moving into the bag at 2 m/s (d = 2 t), the airbag's
defaults (fires at 0.02 s, full 0.03 s later, gap 0.127 m, stiffness 6e4 N/m, damping
1e3 N.s/m, vents at 5 kN). The fill rises from 0.02 s to 0.05 s; the occupant meets the
full bag at 0.0635 s, the law 6e4 p + 2000 then grows to the vent level at 0.0885 s:
    fill = clamp((t - 0.02) / 0.03, 0, 1), p = d - 0.127,
    F = fill min(5000, 6e4 p + 2000) while p > 0, else 0.
The samples keep 0.2 ms away from the contact, where F jumps. Standard library only, and
nothing of crashfmu.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.1  # [s]
FIRE, FILL, GAP = 0.02, 0.030, 0.127  # the defaults (README.md)
STIFFNESS, DAMPING, VENT = 6.0e4, 1.0e3, 5.0e3
RATE = 2.0  # the occupant's speed into the bag [m/s]


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "Airbag_in.csv").open("w") as out:
        out.write("time,x_vehicle,v_vehicle,x_occupant,v_occupant\n")
        for i in range(n + 1):
            t = i * STEP
            out.write(f"{t!r},0.0,0.0,{RATE * t!r},{RATE!r}\n")
    with (out_dir / "Airbag_out.csv").open("w") as out:
        out.write("# Exact: F = fill min(vent_force, k p + c p') while p > 0 "
                  "(airbag_conformance.py)\n"
                  "# tolerance F 1e-6 N: 6e4 N/m times the rounding of d and of the clock\n"
                  "# tolerance penetration 1e-12 the input less the gap, to rounding\n"
                  "# tolerance fill 1e-9 the clock's rounding over 0.03 s\n")
        out.write("time,F,penetration,fill\n")
        for k in range(100):  # 0.3 ms past each millisecond: never on the contact
            t = round(3 + 10 * k) * STEP
            p = RATE * t - GAP
            fill = min(1.0, max(0.0, (t - FIRE) / FILL))
            force = fill * min(VENT, STIFFNESS * p + DAMPING * RATE) if p > 0 else 0.0
            out.write(f"{t!r},{force!r},{p!r},{fill!r}\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter and input values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"x_occupant": 0.2, "v_occupant": 1.0, "fire_time": 0.0, "gap": 0.1},
    {"x_vehicle": 0.1, "x_occupant": 0.5, "gap": 0.2, "vent_force": 1e3}]
#: The pair probe's airbag: fired at 0, full 10 ms later, the occupant held 0.05 m in.
PAIR_SETTINGS: dict[str, float] = {"x_occupant": 0.1, "fire_time": 0.0, "fill_time": 0.01,
                                   "gap": 0.05, "stiffness": 1e5, "damping": 0.0,
                                   "vent_force": 1e6}


def pair_expected(t: float) -> dict[str, float]:
    """Full by 10 ms (t [s] is past that), 0.05 m past its gap, below its vent force."""
    return {"F": 1e5 * (0.1 - 0.05), "penetration": 0.05, "fill": 1.0, "gap": 0.05}


if __name__ == "__main__":
    main()
