"""The closed-form model of studies: CrashPulse's parameters, evaluated by the closed form.

The metrics it gives directly (``DIRECT_METRICS``) are vectorised over the chunk, no case
ever a Python object; a metric of the pulse's history (the OLC) is computed case by case on
the closed form's history, the direct metrics still vectorised.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..model.parameters import CALCULATED, PARAMETERS
from ..model.spec import G_STANDARD, allowed, out_of_range_message
from .chunk import RUN_FAILURES, empty_results, first_line, pulse_row, run_steps

__all__ = ["CLOSED_FORM", "DIRECT_METRICS", "closed_form_chunk", "direct_metrics",
           "pulse_metric_units"]

#: The closed-form model of studies: CrashPulse's parameters, evaluated by the closed form.
CLOSED_FORM = "closed-form"

#: Metrics the closed form gives directly, vectorised (name -> unit): the peak deceleration
#: and delta-V, and every calculated parameter of CrashPulse.
DIRECT_METRICS = {"peak_deceleration": "g", "delta_v": "m/s",
                  **{name: c.unit for name, c in CALCULATED.items()}}

_HISTORY_STEP = 1e-5  # the closed form's histories are sampled at 10 us [s]
_PULSE_UNITS: dict[str, str] = {}  # the metrics of a pulse and their units, found once


def direct_metrics(inv: Any) -> dict[str, Any]:
    """The ``DIRECT_METRICS`` of a closed-form ``Inversion`` (arrays of its cases)."""
    return {"peak_deceleration": inv.peak_deceleration / G_STANDARD, "delta_v": inv.delta_v,
            **{name: getattr(inv, name) for name in CALCULATED}}


def pulse_metric_units() -> dict[str, str]:
    """Every metric of a pulse (``crashfmu.pulse.metrics``) with its unit."""
    if not _PULSE_UNITS:  # the metrics of a pulse, from one pulse of the table
        from ..paper.closed_form import Inversion
        from ..pulse.metrics import pulse_metrics

        inv = Inversion(1500.0, 13.89, 0.636, 0.157)
        t = np.linspace(0.0, 0.12, 1201)
        _PULSE_UNITS.update({name: unit for name, _, unit, _
                             in pulse_metrics(t, inv.history(t).a, 13.89).rows()})
    return dict(_PULSE_UNITS)


def _crash_values(columns: dict[str, np.ndarray], size: int) -> dict[str, np.ndarray]:
    return {n: np.broadcast_to(np.asarray(columns.get(n, p.default), dtype=float), (size,))
            for n, p in PARAMETERS.items()}


def closed_form_chunk(columns: dict[str, np.ndarray], why: np.ndarray, metrics: list[str],
                 source: Any, step: float, stop: float | None) -> dict[str, Any]:
    """The closed form: the direct metrics vectorised over the chunk (a value out of range
    fails its case alone, in the parameter table's words); a metric of the pulse's history
    case by case, on the closed form sampled at 1e-5 s."""
    from ..paper.closed_form import Inversion

    started = time.perf_counter()
    size = len(why)
    out = empty_results(size, metrics, why)
    ok, messages = out["ok"], out["messages"]
    values = _crash_values(columns, size)
    for name, p in PARAMETERS.items():
        if name == "g":
            continue
        bad = ok & ~allowed(p, values[name])
        for i in np.flatnonzero(bad):
            messages[int(i)] = out_of_range_message(name, float(values[name][i]), PARAMETERS)
        ok &= ~bad
    # Each value may be allowed while together they leave float range (mass = 1e308 at
    # 14 m/s: k overflows): that case fails alone, in the parameter table's words.
    from ..paper.closed_form import unrepresentable

    overflow = ok & unrepresentable(values["mass"], values["speed"], values["x_max"],
                                    values["e"])
    for i in np.flatnonzero(overflow):
        messages[int(i)] = _representable_message(
            *(float(values[n][i]) for n in ("mass", "speed", "x_max", "e")))
    ok &= ~overflow
    safe = values if ok.all() else {n: np.where(ok, v, PARAMETERS[n].default)
                                    for n, v in values.items()}
    direct = direct_metrics(Inversion(safe["mass"], safe["speed"], safe["x_max"], safe["e"]))
    for m in metrics:
        if m in direct:
            column = np.broadcast_to(np.asarray(direct[m], dtype=float), (size,))
            out[m] = column if ok.all() else np.where(ok, column, np.nan)
    history = [m for m in metrics if m not in direct]
    if not history:
        out["seconds"] = np.full(size, (time.perf_counter() - started) / max(size, 1))
        return out
    for i in np.flatnonzero(ok):
        began = time.perf_counter()
        try:
            inv = Inversion(*(float(safe[n][i]) for n in ("mass", "speed", "x_max", "e")))
            end = stop if stop is not None else 1.5 * float(inv.t_end)
            samples = run_steps(end, _HISTORY_STEP, "1.5 t_end", "the closed form's "
                                 "sampling interval", "a metric of the history needs a "
                                 "shorter crash (t_end)") + 1
            t = np.linspace(0.0, end, max(samples, 101))
            found = pulse_row(t, inv.history(t).a, float(safe["speed"][i]), history)
        except RUN_FAILURES:
            raise
        except Exception as error:  # noqa: BLE001 - this case's failure, and its alone
            ok[i] = False
            messages[int(i)] = first_line(error)
            continue
        for m in history:
            out[m][i] = found.get(m, math.nan)
        out["seconds"][i] = time.perf_counter() - began
    return out


def _representable_message(mass: float, speed: float, x_max: float, e: float) -> str:
    from ..model.parameters import check_representable

    try:
        check_representable(mass, speed, x_max, e)
    except ValueError as error:
        return str(error)
    return (f"mass = {mass!r} kg, speed = {speed!r} m/s, x_max = {x_max!r} m and e = "
            f"{e!r} together leave floating-point range")

