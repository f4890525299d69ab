"""Running CrashPulse.fmu with fmpy: results shaped like ``fmpy.simulate_fmu``'s."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..model import parameters as crashpulse
from ..model.parameters import CALCULATED, PARAMETERS, CrashParameters

__all__ = ["OUTPUTS", "simulate_crashpulse"]

#: The outputs of CrashPulse (its spec's), in the order of the result's columns after
#: ``time``.
OUTPUTS = tuple(crashpulse.OUTPUTS)


def simulate_crashpulse(fmu: str | Path, params: CrashParameters | None = None, *,
                        stop_time: float = 0.12, step: float = 1e-4, f_ext: float = 0.0,
                        calculated: bool = False, **fmpy_options: Any) -> np.ndarray:
    """Run CrashPulse through ``fmpy.simulate_fmu`` with a fixed communication step.

    Parameters
    ----------
    fmu : path of CrashPulse.fmu.
    params : crash parameters (default: the FMU's own defaults, the paper's vehicle).
    stop_time : end of the run [s].
    step : communication step [s]; also the output interval.
    f_ext : constant external force on the mass [N], positive toward the barrier.
    calculated : also record the FMU's calculated parameters (k, omega, t_max, ...).
    fmpy_options : passed on to ``fmpy.simulate_fmu`` (e.g. ``logger``, ``debug_logging``).

    Returns
    -------
    numpy structured array with ``time`` [s] and ``OUTPUTS`` (SI units).
    """
    from fmpy import simulate_fmu

    start_values: dict[str, float] = {"F_ext": float(f_ext)}
    if params is not None:
        start_values.update({name: float(getattr(params, name)) for name in PARAMETERS})
    result = simulate_fmu(str(fmu), start_time=0.0, stop_time=stop_time, step_size=step,
                          output_interval=step, start_values=start_values,
                          output=list(OUTPUTS) + (list(CALCULATED) if calculated else []),
                          fmi_type="CoSimulation", **fmpy_options)
    return np.asarray(result)
