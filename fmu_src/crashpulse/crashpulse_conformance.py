"""Writes CrashPulse_in.csv and CrashPulse_out.csv, CrashPulse's conformance case, from
the paper's closed form (run: python crashpulse_conformance.py, with crashfmu installed).

The default vehicle (1500 kg at 13.89 m/s into a barrier, x_max 0.636 m, e 0.157) with no
external force: loading, unloading and separation as ``crashfmu.paper.closed_form.Inversion``
writes them in closed form (harmonic arcs), which the FMU does not use: it steps its own
equations. Its tables for the conformance tests (at the end) need the standard library only.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.12  # [s]


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    # Imported here, not above: the tables below are read by a process that loads FMUs
    # with nothing of crashfmu in it (tests/fmi2_raw.py).
    from crashfmu.model.parameters import PARAMETERS
    from crashfmu.paper.closed_form import Inversion

    n = round(STOP / STEP)
    with (out_dir / "CrashPulse_in.csv").open("w") as out:
        out.write("time,F_ext\n")
        for i in range(n + 1):
            out.write(f"{i * STEP!r},0.0\n")
    vehicle = Inversion(*(PARAMETERS[n].default for n in ("mass", "speed", "x_max", "e")))
    times = [round(3 + 10 * k) * STEP for k in range(120)]
    h = vehicle.history(times)
    scale = float(vehicle.peak_force)
    with (out_dir / "CrashPulse_out.csv").open("w") as out:
        out.write("# Closed form: crashfmu.paper.closed_form.Inversion "
                  "(crashpulse_conformance.py)\n"
                  "# tolerance x 1e-9 m: the contract, 1e-9 of x_max (exact stepping "
                  "leaves rounding)\n"
                  "# tolerance crush 1e-9 m: as x\n"
                  "# tolerance v 1e-8 m/s: 1e-9 of the impact speed\n"
                  f"# tolerance F {1e-9 * scale:.3g} N: 1e-9 of the peak force\n"
                  f"# tolerance a {1e-9 * scale / PARAMETERS['mass'].default:.3g} m/s2: "
                  "1e-9 of the peak deceleration\n")
        out.write("time,x,v,a,crush,F\n")
        for i, t in enumerate(times):
            row = (h.x[i], h.v[i], h.a[i], h.crush[i], h.F[i])
            out.write(f"{t!r}," + ",".join(repr(float(v)) for v in row) + "\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter sets away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"mass": 1000.0, "speed": 10.0, "x_max": 0.5},
    {"mass": 1300.0, "speed": 15.0, "x_max": 0.55, "e": 0.2, "g": 9.81},
    {"mass": 0.25, "speed": 3.0, "x_max": 0.01, "e": 1.0, "g": -9.81},
    {"mass": 5e4, "speed": 40.0, "x_max": 2.5, "e": 1e-3},
]
#: The pair probe's vehicle: 1300 kg at 15 m/s, x_max 0.55 m.
PAIR_SETTINGS: dict[str, float] = {"mass": 1300.0, "speed": 15.0, "x_max": 0.55, "e": 0.2}


def pair_expected(t: float) -> dict[str, float]:
    """A free impact, still loading at t [s]: x = (v / w) sin(w t), w = v / x_max."""
    w = 15.0 / 0.55
    return {"x": 15.0 / w * math.sin(w * t), "v": 15.0 * math.cos(w * t), "mass": 1300.0}


if __name__ == "__main__":
    main()
