"""CrashPulse.fmu with plain fmpy: build it, run the paper's vehicle crash, read the pulse.

    .venv/bin/python examples/run_with_fmpy.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from crashfmu import G_STANDARD
from crashfmu.fmu import build_fmu


def main(out_dir: str | None = None) -> np.ndarray:
    fmu = build_fmu("CrashPulse", out_dir or tempfile.mkdtemp())
    result = simulate_fmu(str(fmu), stop_time=0.12, output_interval=1e-4,
                          start_values={"speed": 50 / 3.6, "x_max": 0.636, "e": 0.157},
                          output=["x", "v", "a", "crush", "phase"])
    peak = np.argmin(result["a"])
    print(f"peak deceleration {-result['a'][peak] / G_STANDARD:.1f} g at "
          f"{result['time'][peak] * 1e3:.1f} ms; rebound {result['v'][-1]:.2f} m/s; "
          f"residual crush {result['crush'][-1] * 1e3:.0f} mm ({Path(fmu).name})")
    return result


if __name__ == "__main__":
    main()
