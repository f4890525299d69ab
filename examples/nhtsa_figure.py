"""The real test of docs/pulse.md: NHTSA test 10146 (2018 Toyota Camry, NCAP full frontal,
57.09 km/h, 1719 kg), inverted into the spring-mass model. Makes the figure
docs/images/pulse_nhtsa_10146.png and prints the table beside it.

It needs the test, which is not in the repository: by default the data folder
../shared/data/nhtsa/10146 beside the clone, or give another folder, a .zip, or
nhtsa:10146 to download it from NHTSA once (crashfmu fetch):
    python examples/nhtsa_figure.py [TEST] [--out FILE.png]
The figure is what ``crashfmu invert --pulse TEST --channel 93 --cfc 60 --plot`` draws.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path
from typing import Any

from crashfmu.cli import main as crashfmu

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "nhtsa" / "10146"
FIGURE = ROOT / "docs" / "images" / "pulse_nhtsa_10146.png"
CHANNELS = {"93": "left rear seat crossmember", "94": "right rear seat crossmember",
            "93+94": "mean of both"}


def invert(test: str, channel: str, plot: Path | None = None) -> dict[str, Any]:
    """``crashfmu invert --pulse TEST --channel CHANNEL --cfc 60 --json``, as a dict."""
    argv = ["invert", "--pulse", test, "--channel", channel, "--cfc", "60", "--json"]
    if plot is not None:
        argv += ["--plot", str(plot)]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = crashfmu(argv)
    if status != 0:
        raise SystemExit(f"crashfmu {' '.join(argv)} failed (exit {status})")
    result: dict[str, Any] = json.loads(out.getvalue())
    return result


def table(results: dict[str, dict[str, Any]]) -> str:
    """R^2 of a, v and x of both models, x_max and e, and the static crush three ways,
    one column per channel (Markdown, as docs/pulse.md shows it)."""
    def r2(which: str, signal: str) -> str:
        fits = [r[which] if which == "r2_read_off" else r["least_squares"]["r2"]
                for r in results.values()]
        return " | ".join(f"{fit[signal] * 100:.2f} %" for fit in fits)

    def value(get: Any, scale: float = 1e3, digits: int = 1) -> str:
        return " | ".join(f"{get(r) * scale:.{digits}f}" for r in results.values())

    head = "| | " + " | ".join(f"curve {c} ({CHANNELS[c]})" for c in results) + " |"
    rows = [head, "|---" * (len(results) + 1) + "|"]
    for which, label in (("r2_read_off", "read-off model"), ("least", "least-squares fit")):
        for signal in ("acceleration", "velocity", "displacement"):
            rows.append(f"| R² {signal}, {label} | {r2(which, signal)} |")
    rows += [
        f"| x_max read off [mm] | {value(lambda r: r['read_off']['x_max']['value'])} |",
        f"| e read off | {value(lambda r: r['read_off']['e']['value'], 1, 4)} |",
        "| x_max, e least squares [mm, 1] | " + " | ".join(
            f"{r['least_squares']['x_max']['value'] * 1e3:.1f}, "
            f"{r['least_squares']['e']['value']:.4f}" for r in results.values()) + " |",
        f"| static crush measured (mean DPD1-DPD6) [mm] | "
        f"{value(lambda r: r['static_crush']['measured']['value'])} |",
        f"| static crush of the pulse, at separation [mm] | "
        f"{value(lambda r: r['static_crush']['pulse']['value'])} |",
        f"| model's C = x_max (1 - e²), read off [mm] | "
        f"{value(lambda r: r['static_crush']['model_read_off']['value'])} |",
    ]
    return "\n".join(rows)


def main(test: str | None = None, out: Path = FIGURE) -> dict[str, dict[str, Any]]:
    if test is None:
        if not DATA.is_dir():
            raise SystemExit(f"this needs NHTSA test 10146, and {DATA} is not there: give "
                             f"its folder or zip, or nhtsa:10146 to download it")
        test = str(DATA)
    results = {c: invert(test, c, plot=out if c == "93" else None) for c in CHANNELS}
    print(f"figure: {out}")
    print(table(results))
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("test", nargs="?", default=None,
                        help=f"the test: folder, .EV5, .zip or nhtsa:10146 (default {DATA})")
    parser.add_argument("--out", type=Path, default=FIGURE, help=f"default {FIGURE}")
    options = parser.parse_args()
    main(options.test, options.out)
    sys.exit(0)
