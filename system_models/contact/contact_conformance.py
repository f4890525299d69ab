"""Writes Contact_in.csv and Contact_out.csv, the contact's conformance case, from the
exact solution (run: python contact_conformance.py).

The vehicle still, the body moving into the contact at 2 m/s (d = 2 t), the contact's
defaults (gap 0.08 m, stiffness 2e5 N/m, damping 1e3 N.s/m, force limit 6 kN). The body
meets the contact at 0.04 s, where the law 2e5 p + 2000 starts; it reaches the limit at
p = 0.02 m, 0.05 s:
    p = d - 0.08,  F = min(6000, 2e5 p + 2000) while p > 0, else 0,
    contact_time = 0.04 s from then on, -1 before.
The samples keep 0.3 ms away from the contact, where F jumps. Standard library only, and
nothing of crashfmu.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.1  # [s]
GAP, STIFFNESS, DAMPING, LIMIT = 0.08, 2.0e5, 1.0e3, 6.0e3  # the defaults (README.md)
RATE = 2.0  # the body's speed into the contact [m/s]


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "Contact_in.csv").open("w") as out:
        out.write("time,x_vehicle,v_vehicle,x_body,v_body\n")
        for i in range(n + 1):
            t = i * STEP
            out.write(f"{t!r},0.0,0.0,{RATE * t!r},{RATE!r}\n")
    touch = GAP / RATE  # [s]
    with (out_dir / "Contact_out.csv").open("w") as out:
        out.write("# Exact: F = min(force_limit, k p + c p') while p > 0 "
                  "(contact_conformance.py)\n"
                  "# tolerance F 1e-6 N: 2e5 N/m times the rounding of d\n"
                  "# tolerance penetration 1e-12 the input less the gap, to rounding\n"
                  "# tolerance contact_time 1e-12 the clock's rounding over 400 steps\n")
        out.write("time,F,penetration,contact_time\n")
        for k in range(100):  # 0.3 ms past each millisecond: never on the contact
            t = round(3 + 10 * k) * STEP
            p = RATE * t - GAP
            force = min(LIMIT, STIFFNESS * p + DAMPING * RATE) if p > 0 else 0.0
            out.write(f"{t!r},{force!r},{p!r},{touch if t > touch else -1.0!r}\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter and input values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"x_body": 0.2, "v_body": 1.0, "gap": 0.1},
    {"x_vehicle": 0.1, "x_body": 0.5, "gap": 0.2, "force_limit": 1e3}]
#: The pair probe's contact: the body held 0.05 m past its gap.
PAIR_SETTINGS: dict[str, float] = {"x_body": 0.1, "gap": 0.05, "stiffness": 1e5,
                                   "damping": 0.0, "force_limit": 1e6}


def pair_expected(t: float) -> dict[str, float]:
    """0.05 m past its gap (any t [s]), below its force limit: F = k p."""
    return {"F": 1e5 * (0.1 - 0.05), "penetration": 0.05, "gap": 0.05}


if __name__ == "__main__":
    main()
