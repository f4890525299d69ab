"""crashfmu's one family of errors (standard library only, so the physics can raise them).

``crashfmu.errors`` is where the rest of the project and its users import them from; they
live here, in the physics package, because the models refuse parameters too and this
package imports nothing above itself.

- ``CrashfmuError``: every refusal crashfmu makes on purpose. The command line turns these,
  and only these, into a one-line message; anything else is a bug and keeps its traceback.
- ``InputError``: an input that is refused (a parameter out of range, a file that cannot be
  read as what it claims to be, a study key that does not exist). It is also a
  ``ValueError``, so code that caught ValueError before goes on working.
- ``FmuRefused``: an FMU refused a call. It carries the component, the FMI call and the
  FMU's own message, and every engine raises it alike.
- ``BuildError``: something crashfmu compiles or packs (an FMU, the C run loop) could not
  be made: no C compiler, a compiler that failed, a tool or its headers missing, a
  platform the build does not support.
- ``IntegrationFailed``: an independent check's own integration (solve_ivp,
  python-control) did not finish, so there is nothing to compare against.

``FmuRefused``, ``BuildError`` and ``IntegrationFailed`` are also ``RuntimeError``, so code
that caught RuntimeError before goes on working; nothing in crashfmu raises a bare one.
"""

from __future__ import annotations

__all__ = ["BuildError", "CrashfmuError", "FmuRefused", "InputError", "IntegrationFailed"]


class CrashfmuError(Exception):
    """A refusal of crashfmu's: the message says what is wrong and what is allowed."""


class InputError(CrashfmuError, ValueError):
    """An input crashfmu refuses: a value, a name, a unit or a file."""


class FmuRefused(CrashfmuError, RuntimeError):  # noqa: N818 (the name the issue gives)
    """An FMU refused a call.

    Parameters
    ----------
    message
        What the FMU said (its own log message where it gave one).
    component
        The component (instance) name in its system, or the FMU's model name.
    call
        The FMI function that was refused, e.g. ``fmi2DoStep``; empty when unknown.
    rows
        How many rows of results were recorded before the refusal.
    """

    def __init__(self, message: str, component: str = "", call: str = "",
                 rows: int = 0) -> None:
        super().__init__(message)
        self.component = component
        self.call = call
        self.rows = rows


class BuildError(CrashfmuError, RuntimeError):
    """An FMU or the C run loop could not be built: the message names the tool that is
    missing or what it said when it failed, and how to get it."""


class IntegrationFailed(CrashfmuError, RuntimeError):  # noqa: N818 (says what happened)
    """A reference integration (solve_ivp, python-control) gave up before the end: the
    message says where and why."""
