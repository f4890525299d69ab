"""Command line of crashfmu: thin subcommands over the library.

``main(argv)`` parses, calls one library function and prints. A refusal of crashfmu's (a
``CrashfmuError``) prints one line on stderr, never a traceback: exit 2 for a refused input
(``InputError``), 1 for the others (an FMU that refused a call, a build that failed).
Each subcommand lives in a module of its own, named for it (``invert``, ``compare``,
``demo``, ``build``, ``examples``, ``system``, ``sweep``, ``fetch``; ``pulse``: metrics and
invert --pulse), which adds its parser and its function.
"""

from __future__ import annotations

import argparse
import difflib
import logging
import re
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NoReturn

from ..errors import CrashfmuError, InputError
from ..model import __version__
from ..units import is_unit
from . import (
    build,
    compare,
    demo,
    examples,
    fetch,
    invert,
    optimize,
    pulse,
    sensitivity,
    sweep,
    system,
)
from .common import parameters_from_args, quantity
from .pulse import measured_label

_NUMBER = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")

__all__ = ["build_parser", "main", "measured_label", "parameters_from_args", "quantity"]


class _Parser(argparse.ArgumentParser):
    """argparse with every refusal on one line, like the rest of crashfmu's messages.

    A value that starts with a minus and a digit is a value, not an option: argparse
    alone takes ``--speed -56km/h`` for an unknown option ``-56km/h``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _unrecognized(parser: argparse.ArgumentParser, argv: list[str], extras: list[str]
                  ) -> NoReturn:
    """Refuse what no option took, from the subcommand's parser (so the message points to
    its help); a unit written apart from its number is said to be that."""
    subparsers = next(a for a in parser._actions
                      if isinstance(a, argparse._SubParsersAction))
    command = next((a for a in argv if a in subparsers.choices), None)
    where = subparsers.choices[command] if command else parser
    for extra in extras:
        at = argv.index(extra)
        if at > 0 and is_unit(extra) and _NUMBER.match(argv[at - 1]):
            where.error(f"unrecognized argument {extra!r} after {argv[at - 1]}: write a "
                        f"number and its unit without a space, e.g. {argv[at - 1]}{extra}")
    where.error(f"unrecognized arguments: {' '.join(extras)}{_did_you_mean(where, extras)}")
    raise AssertionError("argparse's error() exits")  # pragma: no cover


def _did_you_mean(parser: argparse.ArgumentParser, extras: list[str]) -> str:
    """``"; did you mean --speed?"`` for the first unknown option (``--speeed`` or
    ``--speeed=50km/h``) that is close to one of the parser's own, else ""."""
    # Matched without the dashes, which every long option shares: with them, --bogus
    # looks like --out.
    options = [o[2:] for o in parser._option_string_actions if o.startswith("--")]
    for extra in extras:
        if extra.startswith("--"):
            found = difflib.get_close_matches(extra[2:].partition("=")[0], options, n=1,
                                              cutoff=0.6)
            if found:
                return f"; did you mean --{found[0]}?"
    return ""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``crashfmu`` and its subcommands."""
    parser = _Parser(
        prog="crashfmu",
        description="Spring-mass frontal crash pulse: closed-form inversion and FMU.")
    parser.add_argument("--version", action="version", version=f"crashfmu {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    invert.add_parsers(sub)
    pulse.add_parsers(sub)
    compare.add_parsers(sub)
    demo.add_parsers(sub)
    build.add_parsers(sub)
    examples.add_parsers(sub)
    system.add_parsers(sub)
    sweep.add_parsers(sub)
    optimize.add_parsers(sub)
    sensitivity.add_parsers(sub)
    fetch.add_parsers(sub)
    return parser


@contextmanager
def _notes_on_stderr(command: str) -> Iterator[None]:
    """The library's notes (``logging`` under ``crashfmu``, warning and above) printed as
    ``crashfmu CMD: note: ...`` while a command runs; the library itself prints nothing."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"crashfmu {command}: note: %(message)s"))
    handler.setLevel(logging.WARNING)
    logger = logging.getLogger("crashfmu")
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``crashfmu`` command; returns the exit status."""
    parser = build_parser()
    given = list(sys.argv[1:] if argv is None else argv)
    args, extras = parser.parse_known_args(given)
    if extras:
        _unrecognized(parser, given, extras)
    args.argv = given
    try:
        with _notes_on_stderr(args.command):
            return int(args.run(args))
    except BrokenPipeError:  # the reader went away (e.g. | head): not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        # What was finished is kept (a sweep stores every batch as it comes): say so.
        print(f"crashfmu {args.command}: interrupted; what was finished is kept "
              f"(a sweep resumes when run again with the same --out)", file=sys.stderr)
        return 130
    except (InputError, FileNotFoundError) as error:
        # Only crashfmu's own refusals of input: any other ValueError is a bug and keeps its
        # traceback, rather than looking like bad input.
        print(f"crashfmu {args.command}: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a file or folder the user named that cannot be used
        where = f" {error.filename}" if error.filename else ""
        print(f"crashfmu {args.command}:{where} {error.strerror or error}", file=sys.stderr)
        return 2
    except CrashfmuError as error:
        # An FMU that refused a call, a build that could not be made, a check that could
        # not finish: said in one line. Anything else (a RuntimeError too) is a bug and
        # keeps its traceback.
        print(f"crashfmu {args.command}: {error}", file=sys.stderr)
        return 1
