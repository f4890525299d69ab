"""R^2 of each vehicle law fitted to each real test: the table in docs/pulse.md.

    python benchmarks/law_fits.py [--data DIR] [--smoke]

Fits ``paper``, ``bilinear`` and ``table`` (``crashfmu.pulse.laws.fit_law``, what
``crashfmu invert --pulse FILE --law LAW`` runs) to NHTSA tests 10146 (curve 93), 7504 and
7751 (curve 94), each filtered at CFC 60 over the whole record, and prints R^2 of
acceleration, velocity and displacement as a Markdown table, with the seconds each fit
took. ``--data`` is the folder of the real tests (default: the shared data folder beside
the clone, ``../shared/data``); a test not there is left out, saying so. ``--smoke`` fits
the table law alone.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from crashfmu.model.vehicle_laws import LAWS
from crashfmu.pulse.filters import cfc_filter
from crashfmu.pulse.laws import fit_law
from crashfmu.pulse.readers import read_pulse

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"

#: test, its file under the data folder, channel, mass [kg] and speed [km/h] (None: the
#: file's own), as the data folders' READMEs give them.
TESTS = (
    ("NHTSA 10146 (curve 93)", "nhtsa/10146/v10146.EV5", "93", None, None),
    ("NHTSA 7504 (curve 94)", "crash-sim/nhtsa7504_curve94.csv", None, 1330.0, 56.2),
    ("NHTSA 7751 (curve 94)", "crash-sim/nhtsa7751_curve94.csv", None, 1377.0, 56.1),
)


def law_rows(data: Path, laws: tuple[str, ...] = LAWS) -> list[tuple[str, str, dict[str, float],
                                                                     float]]:
    """(test, law, R^2 by signal, seconds) for every test present under ``data``."""
    rows = []
    for name, file, channel, mass, speed in TESTS:
        path = data / file
        if not path.is_file():
            print(f"{name}: not here ({path}), left out")
            continue
        pulse = read_pulse(str(path), channel=channel)
        acceleration = cfc_filter(pulse.time, pulse.acceleration, 60)
        m = mass if mass is not None else pulse.mass
        v0 = speed / 3.6 if speed is not None else pulse.v0
        if m is None or v0 is None:
            raise SystemExit(f"{name}: {path} states no mass or no impact speed")
        for law in laws:
            start = time.perf_counter()
            fit = fit_law(pulse.time, acceleration, m, v0, law)
            rows.append((name, law, fit.r2, time.perf_counter() - start))
    return rows


def markdown(rows: list[tuple[str, str, dict[str, float], float]]) -> list[str]:
    """The table of docs/pulse.md: R^2 in %, acceleration to 0.1, the others to 0.01."""
    lines = ["| test | law | R² acceleration | R² velocity | R² displacement |",
             "|---|---|---|---|---|"]
    for name, law, r2, _ in rows:
        lines.append(f"| {name} | `{law}` | {r2['acceleration'] * 100:.1f} % | "
                     f"{r2['velocity'] * 100:.2f} % | {r2['displacement'] * 100:.2f} % |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA,
                        help="folder of the real tests (default: ../shared/data beside "
                             "the clone)")
    parser.add_argument("--smoke", action="store_true", help="the table law alone")
    args = parser.parse_args(argv)
    rows = law_rows(args.data, ("table",) if args.smoke else LAWS)
    print("\n".join(markdown(rows)))
    for name, law, _, seconds in rows:
        print(f"  {name}, {law}: fitted in {seconds:.2f} s")
    print(f"law fits: {len({r[0] for r in rows})} tests, {len({r[1] for r in rows})} laws")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
