"""A chunk of a study's cases as its evaluators give it back, and what they share.

A chunk's results are columns: each metric as a float array, each case's status as a mask,
the messages of the cases that failed by index, and the seconds each case took. A **case
failure** is that case's result; a **run failure** (``RUN_FAILURES``) is raised out of the
chunk, so that nothing of it is stored (crashfmu.studies.evaluate says more).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Errors that say the run, not the case, went wrong: raised out of a chunk, never stored.
RUN_FAILURES: tuple[type[BaseException], ...] = (OSError, ImportError, MemoryError)


def empty_results(size: int, metrics: list[str], why: np.ndarray) -> dict[str, Any]:
    """A chunk's results before any case ran: NaN metrics, and the cases ``why`` refuses
    (a non-empty reason) failed with it."""
    ok = np.asarray(why == "", dtype=bool)
    return {**{m: np.full(size, np.nan) for m in metrics}, "ok": ok,
            "messages": {int(i): str(why[i]) for i in np.flatnonzero(~ok)},
            "seconds": np.full(size, np.nan)}


def run_steps(end: float, step: float, end_name: str, step_name: str = "step",
              hint: str = "give the study a larger step, or a stop") -> int:
    """The steps of one run to ``end`` [s] at ``step`` [s], refused as the case's failure
    when more than a run may take (``MAX_STEPS_PER_RUN``, as ``crashfmu system``)."""
    from ..errors import InputError
    from ..systems.master import MAX_STEPS_PER_RUN

    steps = end / step
    if not steps <= MAX_STEPS_PER_RUN:
        raise InputError(f"{end_name} = {end:g} s at {step_name} {step:g} s is {steps:,.0f} "
                         f"steps, more than the {MAX_STEPS_PER_RUN:,} a run may take; "
                         f"{hint}")
    return int(end / step)


def pulse_row(time_s: np.ndarray, accel: np.ndarray, speed: float,
              wanted: list[str]) -> dict[str, float]:
    """The ``wanted`` metrics of a pulse (acceleration [m/s^2] at ``time_s`` [s], from
    ``speed`` [m/s]); NaN where a metric is undefined for it."""
    from ..pulse.metrics import pulse_metrics

    rows = {name: value for name, value, _, _ in pulse_metrics(time_s, accel, speed).rows()}
    return {name: math.nan if rows.get(name) is None else float(rows[name])  # type: ignore[arg-type]
            for name in wanted}


def first_line(error: BaseException) -> str:
    """A failed case's message: the first line of its error, at most 500 characters."""
    text = str(error) or type(error).__name__
    return text.splitlines()[0][:500]
