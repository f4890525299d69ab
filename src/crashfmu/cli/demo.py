"""``crashfmu demo``: the paper's examples end to end, with a report."""

from __future__ import annotations

import argparse
import shlex
from typing import Any

from ..errors import require_extra
from .common import VELOCITY_UNIT_HELP, writing_into

__all__ = ["add_parsers"]


def _demo(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    require_extra("libcosim", "crashfmu demo")  # its two-way system runs on libcosim too

    command = "crashfmu " + " ".join(shlex.quote(a) for a in (args.argv or []))
    with writing_into(args.out, "--out") as folder:
        run_demo(folder, velocity_unit=args.velocity_unit, command=command)
    return 0



def add_parsers(sub: Any) -> None:
    """The ``demo`` subcommand."""
    demo = sub.add_parser("demo", help="the paper's examples end to end: build, run through "
                                       "fmpy, compare, report (the main job)")
    demo.add_argument("--out", default="out/demo", metavar="DIR",
                      help="folder for the report, figures, CSV and JSON (default out/demo)")
    demo.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                      help=VELOCITY_UNIT_HELP)
    demo.set_defaults(run=_demo)

