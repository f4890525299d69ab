"""A belted occupant coupled to CrashPulse.fmu through F_ext, stepped by hand with fmpy.

The occupant is a point mass held by a belt: no force for the first ``slack`` of forward
travel relative to the vehicle, then a linear spring. The belt pulls the occupant back and
the vehicle forward (toward the barrier), so CrashPulse gets the belt force as F_ext. The
exchange is explicit: each step uses the other side's force from the step before, which is
what a co-simulation master does.

    .venv/bin/python examples/occupant_coupling.py
"""

from __future__ import annotations

import tempfile

import numpy as np

from crashfmu import G_STANDARD
from crashfmu.fmu import build_fmu
from crashfmu.fmu.host import FmuInstance


def main(out_dir: str | None = None, *, occupant_mass: float = 75.0, belt_stiffness: float = 1e5,
         slack: float = 0.05, step: float = 1e-4, stop_time: float = 0.15,
         show: bool = False) -> dict[str, np.ndarray]:
    """Run the coupled crash; return time [s], vehicle and occupant histories (SI units)."""
    fmu = build_fmu("CrashPulse", out_dir or tempfile.mkdtemp())
    speed = 50 / 3.6
    rows = []
    with FmuInstance(fmu, "vehicle") as vehicle:
        vehicle.initialize(speed=speed, x_max=0.636, e=0.157)
        x_occ, v_occ, belt = 0.0, speed, 0.0  # the occupant moves with the car at first
        for _ in range(round(stop_time / step)):
            vehicle.set(F_ext=belt)
            vehicle.step(step)
            car = vehicle.get("x", "v", "a")
            v_occ -= belt / occupant_mass * step  # the belt decelerates the occupant
            x_occ += v_occ * step
            stretch = x_occ - car["x"] - slack
            belt = belt_stiffness * stretch if stretch > 0.0 else 0.0
            rows.append((vehicle.time, car["x"], car["v"], car["a"], x_occ, v_occ,
                         -belt / occupant_mass, belt))
    names = ("time", "x_vehicle", "v_vehicle", "a_vehicle", "x_occupant", "v_occupant",
             "a_occupant", "belt_force")
    out = {n: np.array(col) for n, col in zip(names, zip(*rows, strict=True), strict=True)}
    peak = float(np.max(-out["a_occupant"])) / G_STANDARD
    print(f"occupant peak deceleration {peak:.1f} g, vehicle peak "
          f"{float(np.max(-out['a_vehicle'])) / G_STANDARD:.1f} g, peak belt force "
          f"{float(np.max(out['belt_force'])) / 1e3:.1f} kN")
    if show:
        import matplotlib.pyplot as plt

        plt.plot(out["time"] * 1e3, -out["a_vehicle"] / G_STANDARD, label="vehicle")
        plt.plot(out["time"] * 1e3, -out["a_occupant"] / G_STANDARD, label="occupant")
        plt.xlabel("time [ms]")
        plt.ylabel("deceleration [g]")
        plt.legend()
        plt.show()
    return out


if __name__ == "__main__":
    main(show=True)
