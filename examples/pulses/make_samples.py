"""Make the sample pulses in this folder: a synthetic 56 km/h rigid-barrier record as an
ISO-MME test (SYNTH56/) and as a CSV (synthetic_56kmh.csv).

They are NOT measured tests. The pulse is crashfmu's closed form for 1650 kg at 56 km/h
with 700 mm of dynamic crush and a restitution of 0.12, sampled at 10 kHz from 50 ms before
impact (as NHTSA records start), with a 0.5 g ringing at 400 Hz and 1.5 g of white noise
added (seeded, so the files are the same every time). They exist so that the README's
commands run on a fresh clone; the numbers they give can be checked against the closed form
that made them. Run: python examples/pulses/make_samples.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from crashfmu import Inversion
from crashfmu.paper.closed_form import G_STANDARD
from crashfmu.pulse.filters import cfc_filter
from crashfmu.pulse.writers import MmeChannel, write_iso_mme

HERE = Path(__file__).resolve().parent
MASS, SPEED, X_MAX, E = 1650.0, 56 / 3.6, 0.700, 0.12  # kg, m/s, m, 1
DT, LEAD_IN, DURATION = 1e-4, 0.05, 0.25               # s


def sample_record() -> tuple[np.ndarray, np.ndarray]:
    """Time [s] from -50 ms and the noisy acceleration [m/s^2], forward positive."""
    t = np.arange(round(-LEAD_IN / DT), round(DURATION / DT) + 1) * DT
    clean = np.where(t < 0.0, 0.0,
                     Inversion(MASS, SPEED, X_MAX, E).history(np.maximum(t, 0.0)).a)
    rng = np.random.default_rng(56)
    noise = G_STANDARD * (0.5 * np.sin(2 * np.pi * 400.0 * t) + rng.normal(0.0, 1.5, t.size))
    return t, clean + noise


def main(folder: Path = HERE) -> None:
    t, a = sample_record()
    in_g = a / G_STANDARD
    title = "SYNTHETIC: crashfmu closed form with noise, not a measured test"
    test = folder / "SYNTH56"
    if test.exists():
        for file in sorted(test.rglob("*"), reverse=True):
            file.rmdir() if file.is_dir() else file.unlink()
        test.rmdir()
    write_iso_mme(folder, "SYNTH56", [
        MmeChannel("10VEHCCG0000ACXP", in_g, "g", float(t[0]), DT,
                   "vehicle CG acceleration X, as recorded"),
        MmeChannel("10VEHCCG0000ACXD", cfc_filter(t, a, 60) / G_STANDARD, "g",
                   float(t[0]), DT, "vehicle CG acceleration X, CFC 60"),
    ], {"Title": title, "Laboratory name": "crashfmu (synthetic)",
        "Velocity test object 1": f"{SPEED:.6f}", "Mass test object 1": f"{MASS:g}",
        "Comments": "time zero: first contact; speed in m/s, mass in kg"})
    rows = [f"{ti * 1e3:.1f},{ai:.6f}" for ti, ai in zip(t, in_g, strict=True)]
    (folder / "synthetic_56kmh.csv").write_text(
        f"# {title}\n# {MASS:g} kg at 56 km/h, x_max {X_MAX * 1e3:g} mm, e {E:g}\n"
        "time [ms],acceleration [g]\n" + "\n".join(rows) + "\n")
    print(f"wrote {test} and {folder / 'synthetic_56kmh.csv'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
