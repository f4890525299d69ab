"""Command line of crashfmu: thin subcommands over the library.

``main(argv)`` parses, calls one library function and prints; a refused input prints one
line on stderr and exits 2, never a traceback. Each subcommand lives in a module of its
own (``crash``: invert, compare, demo, build; ``pulse``: metrics and invert --pulse;
``system``; ``sweep``; ``fetch``), which adds its parser and its function.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from ..model import __version__
from . import crash, fetch, pulse, sweep, system
from .common import parameters_from_args, quantity
from .pulse import measured_label

__all__ = ["build_parser", "main", "measured_label", "parameters_from_args", "quantity"]


class _Parser(argparse.ArgumentParser):
    """argparse with every refusal on one line, like the rest of crashfmu's messages."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``crashfmu`` and its subcommands."""
    parser = _Parser(
        prog="crashfmu",
        description="Spring-mass frontal crash pulse: closed-form inversion and FMU.")
    parser.add_argument("--version", action="version", version=f"crashfmu {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    crash.add_invert_parser(sub)
    pulse.add_parsers(sub)
    crash.add_parsers(sub)
    system.add_parsers(sub)
    sweep.add_parsers(sub)
    fetch.add_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``crashfmu`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return int(args.run(args))
    except BrokenPipeError:  # the reader went away (e.g. | head): not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        # What was finished is kept (a sweep stores every batch as it comes): say so.
        print(f"crashfmu {args.command}: interrupted; what was finished is kept "
              f"(a sweep resumes when run again with the same --out)", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError) as error:
        print(f"crashfmu {args.command}: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a file or folder the user named that cannot be used
        where = f" {error.filename}" if error.filename else ""
        print(f"crashfmu {args.command}:{where} {error.strerror or error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a build or an integration that could not finish
        print(f"crashfmu {args.command}: {error}", file=sys.stderr)
        return 1
    except Exception as error:
        # fmpy raises FMICallException when the FMU refuses a call; its own log messages,
        # printed above it, say why.
        if type(error).__name__ != "FMICallException":
            raise
        print(f"crashfmu {args.command}: the FMU refused: {error}", file=sys.stderr)
        return 1
