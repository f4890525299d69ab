"""Writes Belt_in.csv and Belt_out.csv, the belt's conformance case, from the exact
solution (run: python belt_conformance.py).

The vehicle still, the occupant moving into the belt at 0.5 m/s (d = 0.5 t), the belt's
defaults (slack 0.025 m, stiffness 1.5e5 N/m, damping 1400 N.s/m, load limit 2e4 N, the
pretensioner taking up 0.02 m at 0.012 s). The belt is slack until the pretensioner fires
(d < 0.006 m < 0.025 m); from then on the stretch is s = d - 0.005 > 0 and the tension
F = 1.5e5 s + 1400 x 0.5 stays below 7.5 kN, so the limiter never pays out. The samples
keep 0.3 ms away from the firing. Standard library only, and nothing of crashfmu.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.1  # [s]
SLACK, STIFFNESS, DAMPING = 0.025, 1.5e5, 1.4e3  # the defaults (README.md)
FIRE_TIME, PRETENSION = 0.012, 0.02
RATE = 0.5  # the occupant's speed into the belt [m/s]


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "Belt_in.csv").open("w") as out:
        out.write("time,x_vehicle,v_vehicle,x_occupant,v_occupant\n")
        for i in range(n + 1):
            t = i * STEP
            out.write(f"{t!r},0.0,0.0,{RATE * t!r},{RATE!r}\n")
    with (out_dir / "Belt_out.csv").open("w") as out:
        out.write("# Exact: slack before the firing, then F = k (d - slack + pretension) + c d' "
                  "below the load limit (belt_conformance.py)\n"
                  "# tolerance F 1e-6 N: 1.5e5 N/m times the rounding of d and of the clock\n"
                  "# tolerance excursion 1e-12 the input itself, to rounding\n"
                  "# tolerance payout 0 the limiter never yields: exactly none\n")
        out.write("time,F,excursion,payout\n")
        for k in range(100):  # 0.3 ms past each millisecond: never on the firing
            t = round(3 + 10 * k) * STEP
            d = RATE * t
            free = SLACK - (PRETENSION if t >= FIRE_TIME else 0.0)
            force = STIFFNESS * (d - free) + DAMPING * RATE if d > free else 0.0
            out.write(f"{t!r},{force!r},{d!r},0.0\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter and input values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"x_occupant": 0.1, "v_occupant": 1.0, "slack": 0.03, "fire_time": 0.0},
    {"x_vehicle": 0.2, "x_occupant": 0.5, "damping": 50.0, "load_limit": 1e3}]
#: The pair probe's belt: held at 0.1 m of excursion, fired at 0.
PAIR_SETTINGS: dict[str, float] = {"x_occupant": 0.1, "slack": 0.03, "stiffness": 1e5,
                                   "pretension": 0.02, "fire_time": 0.0}


def pair_expected(t: float) -> dict[str, float]:
    """The belt held at 0.1 m of excursion (any t [s]): k (d - slack + pretension) once
    fired at 0."""
    return {"F": 1e5 * (0.1 - 0.03 + 0.02), "excursion": 0.1, "slack": 0.03}


if __name__ == "__main__":
    main()
