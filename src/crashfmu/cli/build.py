"""``crashfmu build``: every registered model's FMU and every system, as files."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import InputError
from .common import writing_into

__all__ = ["add_parsers"]


def _build(args: argparse.Namespace) -> int:
    from ..fmu.choices import OLD_BACKEND_NAMES
    from ..project import build_all

    if args.backend in OLD_BACKEND_NAMES:  # said here, and the library is given the new name
        new = OLD_BACKEND_NAMES[args.backend]
        print(f"crashfmu build: note: --backend {args.backend} is now --backend {new}; "
              f"{args.backend} is accepted until crashfmu 0.3", file=sys.stderr)
        args.backend = new
    if args.fmi_version == 3 and args.backend != "native":
        raise InputError("--fmi-version 3 builds native FMUs only: add --backend native")
    kind = "native C" if args.backend == "native" else "pythonfmu"
    if args.pulse is not None:
        return _build_pulse(args, kind)
    if args.fmi_version == 3:
        kind += ", FMI 3.0"
        print("note: no systems (.ssp) for FMI 3.0: SSP 1.0 covers FMI 1.0 and 2.0 only",
              file=sys.stderr)
    with writing_into(args.out, "--out") as out:
        for path in build_all(out, backend=args.backend, fmi_version=args.fmi_version):
            print(f"built {path} ({path.stat().st_size / 1e3:.0f} kB, {kind})")
    return 0


def _build_pulse(args: argparse.Namespace, kind: str) -> int:
    """``crashfmu build --pulse FILE``: the MeasuredPulse FMU of a measured pulse and the
    one-way systems with it."""
    from ..project import build_pulse_systems
    from .common import quantity
    from .pulse import read_pulse_args

    pulse, v0, v0_source, note = read_pulse_args(args)
    mass = quantity(args.mass, "mass", "mass") if args.mass is not None else pulse.mass
    if args.fmi_version == 3:
        kind += ", FMI 3.0"
        print("note: no systems (.ssp) for FMI 3.0: SSP 1.0 covers FMI 1.0 and 2.0 only",
              file=sys.stderr)
    with writing_into(args.out, "--out") as out:
        built = build_pulse_systems(pulse, out, backend=args.backend,
                                    fmi_version=args.fmi_version, speed=v0, mass=mass)
    print(f"MeasuredPulse of {pulse.source}{f' ({pulse.channel})' if pulse.channel else ''}: "
          f"speed {v0:.4g} m/s ({v0_source}), filter: {note}")
    for path in built:
        print(f"built {path} ({path.stat().st_size / 1e3:.0f} kB, {kind})")
    return 0


def add_parsers(sub: Any) -> None:
    """The ``build`` subcommand."""
    from ..fmu.choices import BACKENDS, OLD_BACKEND_NAMES
    from ..registry import MODELS, system_sources

    # Both lists from the registry, so that the help names what a build writes.
    build = sub.add_parser("build", help=f"build the project's FMUs ({', '.join(MODELS)}) "
                                         f"and its systems as .ssp "
                                         f"({', '.join(p.stem for p in system_sources())})")
    build.add_argument("--out", default="build", metavar="DIR",
                       help="folder to write the .fmu and .ssp files into (default: ./build)")
    # The old names are accepted (and said to be old) but not offered in the help.
    build.add_argument("--backend", choices=(*BACKENDS, *OLD_BACKEND_NAMES), default="python",
                       metavar="{" + ",".join(BACKENDS) + "}",
                       help="native: builds compiled with the system's C compiler, for any "
                            "FMI host; python: pythonfmu, for Python hosts (fmpy, "
                            "libcosimpy) (default python; c, the old name of native, is "
                            "accepted until 0.3)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                       help="2: FMI 2.0 FMUs and systems (default); 3: FMI 3.0 co-simulation "
                            "FMUs of the models, native only (with --backend native)")
    pulse = build.add_argument_group("a measured pulse (the MeasuredPulse FMU and the one-way "
                                     "systems with it, instead of every model)")
    pulse.add_argument("--pulse", default=None, metavar="FILE",
                       help="CSV file, ISO-MME or NHTSA test (a folder, or a .zip of one), or "
                            "nhtsa:NUMBER: build MeasuredPulse.fmu of its record and every "
                            "one-way system with it (<System>MeasuredPulse.ssp)")
    pulse.add_argument("--channel", default=None, metavar="CODE",
                       help="ISO-MME channel code or NHTSA curve number (as crashfmu metrics)")
    pulse.add_argument("--cfc", choices=("none", "60", "180", "600", "1000"), default="none",
                       help="SAE J211 filter applied to the whole record first (default none)")
    pulse.add_argument("--refilter", action="store_true",
                       help="filter with --cfc even a channel already filtered")
    pulse.add_argument("--time-unit", choices=("s", "ms"), default=None,
                       help="unit of the CSV time column, if its header does not say")
    pulse.add_argument("--accel-unit", choices=("g", "m/s2"), default=None,
                       help="unit of the CSV acceleration column, if its header does not say")
    pulse.add_argument("--flip-sign", action="store_true",
                       help="the file has deceleration positive (this tool expects "
                            "forward-positive acceleration)")
    pulse.add_argument("--speed", default=None, metavar="SPEED",
                       help="impact speed [m/s, km/h or mph]; default: the test's own")
    pulse.add_argument("--mass", default=None, metavar="MASS",
                       help="vehicle mass [kg, reported only]; default: the test's own")
    # What read_pulse_args reads of a CSV's columns: the reader's own choice here.
    build.set_defaults(run=_build, time_column="0", accel_column=None)

