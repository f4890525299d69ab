"""The two ways a study fails: refused before it runs, or a run that could not finish."""

from __future__ import annotations

from ..errors import CrashfmuError, InputError

__all__ = ["StudyError", "StudyRunError"]


class StudyError(InputError):
    """A study that cannot be run as written: one line naming the file and the key."""


class StudyRunError(CrashfmuError, RuntimeError):
    """Some chunks could not run (a file missing on a worker, a worker or the scheduler
    lost, a timeout): nothing of them is stored, and a rerun tries them again."""
