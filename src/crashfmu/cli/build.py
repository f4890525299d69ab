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
    if args.fmi_version == 3:
        kind += ", FMI 3.0"
        print("note: no systems (.ssp) for FMI 3.0: SSP 1.0 covers FMI 1.0 and 2.0 only",
              file=sys.stderr)
    with writing_into(args.out, "--out") as out:
        for path in build_all(out, backend=args.backend, fmi_version=args.fmi_version):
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
    build.set_defaults(run=_build)

