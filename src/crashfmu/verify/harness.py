"""The comparison harness: the FMU against the closed form and an independent integration.

Three computations of the same crash (see "Verification" in docs/library.md):

* ``FMU``: CrashPulse.fmu stepped by fmpy, the FMU's own dynamics;
* ``closed form``: the paper's inversion (with g != 0, the exact closed form with gravity,
  valid until the second contact);
* ``solve_ivp``: scipy's solve_ivp with event location.

These three names are used everywhere: legends, titles, tables, CSV and JSON.

Every reported figure pairs two of them: R^2 (paper Eq 10), the largest absolute error and
the largest error relative to the reference signal's peak, for x, v, a and F.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..model.parameters import OUTPUTS, CrashParameters
from ..paper.closed_form import Inversion
from ..paper.drop_weight import (
    GravityComparison,
    compare_gravity_solutions,
    exact_drop_weight,
    paper_drop_weight,
)
from .comparison import max_abs_error, max_rel_error, unexplained_fraction

__all__ = [
    "COMPARED",
    "MAX_STEPS",
    "SECONDS_PER_STEP",
    "Comparison",
    "Metric",
    "compare_series",
    "comparison_steps",
    "figure_notes",
    "run_comparison",
    "write_comparison",
]

#: The CrashPulse outputs the harness compares, with their SI units (from the spec).
COMPARED = {name: OUTPUTS[name].unit for name in ("x", "v", "a", "F")}
FMU, CLOSED, SOLVE_IVP = "FMU", "closed form", "solve_ivp"


@dataclass(frozen=True)
class Metric:
    """Agreement of one signal between two computations; relative errors are taken
    against ``first``'s peak."""

    first: str
    second: str
    signal: str
    r2: float
    one_minus_r2: float  #: 1 - R^2 computed directly (keeps the digits R^2 rounds away)
    max_abs: float
    max_rel: float
    samples: int

    @property
    def unit(self) -> str:
        return COMPARED[self.signal]


@dataclass
class Comparison:
    """Histories of one crash by several computations, and their agreement."""

    params: CrashParameters
    step: float
    stop_time: float
    series: dict[str, np.ndarray]
    metrics: list[Metric]
    markers: dict[str, float]
    gravity: GravityComparison | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def worst(self) -> Metric:
        """The metric with the largest ``max_rel`` over every pair and signal."""
        return max(self.metrics, key=lambda m: m.max_rel)


def compare_series(series: dict[str, np.ndarray],
                   pairs: list[tuple[str, str]]) -> list[Metric]:
    """Metrics for each (first, second) pair and each signal, on common samples.

    Samples where either history is NaN (a closed form outside its validity) are left out.
    """
    out: list[Metric] = []
    for ref_name, other_name in pairs:  # errors relative to the first one's peak
        ref, other = series[ref_name], series[other_name]
        if ref.shape != other.shape or not np.array_equal(ref["time"], other["time"]):
            raise InputError(f"{ref_name} and {other_name} are not sampled at the same times")
        for signal in COMPARED:
            a, b = np.asarray(ref[signal], float), np.asarray(other[signal], float)
            ok = np.isfinite(a) & np.isfinite(b)
            rest = unexplained_fraction(a[ok], b[ok])
            out.append(Metric(ref_name, other_name, signal, 1.0 - rest, rest,
                              max_abs_error(a[ok], b[ok]), max_rel_error(a[ok], b[ok]),
                              int(ok.sum())))
    return out


def as_records(time: np.ndarray, **columns: np.ndarray) -> np.ndarray:
    names = ["time", *columns]
    out = np.empty(time.size, dtype=[(n, np.int32 if n == "phase" else np.float64)
                                     for n in names])
    out["time"] = time
    for name, values in columns.items():
        out[name] = values
    return out


#: The most communication steps a comparison runs: at ``SECONDS_PER_STEP`` about two
#: minutes, and three histories of 2e6 samples each fit in memory with room to spare.
MAX_STEPS = 2e6
#: What one communication step of a comparison costs here [s], the three computations
#: together, nearly all of it the FMU's step and recording through fmpy's simulate_fmu
#: (measured by ``crashfmu compare --speed 0.1``: 1.7e5 steps, 11 s of CPU and 22 s on
#: the clock of the project's 2-core machine shared with other work). It only sizes the
#: estimate a long run is announced with.
SECONDS_PER_STEP = 1.0e-4


def comparison_steps(params: CrashParameters, *, step: float = 1e-4,
                     stop_time: float | None = None) -> tuple[float, float]:
    """The stop time [s] and the number of communication steps a comparison would run,
    checked: a step or stop time that is not a finite positive number, or more than
    ``MAX_STEPS`` steps, is refused before anything runs."""
    if not (step > 0 and np.isfinite(step)):
        raise InputError(f"step = {step!r} s is not allowed: the communication step must "
                         f"be a finite number > 0 s")
    stop = 1.5 * params.t_end if stop_time is None else float(stop_time)
    if not (stop > 0 and np.isfinite(stop)):
        raise InputError(f"stop_time = {stop_time!r} s is not allowed: it must be a finite "
                         f"number > 0 s")
    steps = stop / step
    if steps > MAX_STEPS:
        raise InputError(f"stop_time / step = {stop:.4g} s / {step:.3g} s = {steps:.3g} "
                         f"steps is more than the harness runs ({MAX_STEPS:.0e}, about "
                         f"{MAX_STEPS * SECONDS_PER_STEP / 60:.0f} minutes); take a larger "
                         f"step or a shorter stop time")
    return stop, steps


def run_comparison(fmu: str | Path, params: CrashParameters, *, step: float = 1e-4,
                   stop_time: float | None = None,
                   progress: Callable[[float], None] | None = None) -> Comparison:
    """Run the FMU, the closed form and the reference for one crash and compare them.

    ``stop_time`` defaults to 1.5 t_end of the free impact (long enough to see separation).
    ``progress``, if given, is called with the FMU's time [s] every thousand steps or so
    (the FMU's run is nearly all of the work).
    """
    from ..fmu.simulate import simulate_crashpulse
    from .reference import integrate

    stop, steps = comparison_steps(params, step=step, stop_time=stop_time)
    options: dict[str, Any] = {}
    if progress is not None:
        every = max(1, int(steps // 1000))
        count = [0]

        def step_finished(time: float, _recorder: Any) -> bool:
            count[0] += 1
            if count[0] % every == 0:
                progress(time)
            return True  # go on
        options["step_finished"] = step_finished
    fmu_result = simulate_crashpulse(fmu, params, stop_time=stop, step=step, calculated=True,
                                     **options)
    if progress is not None:
        progress(stop)
    t = np.asarray(fmu_result["time"], dtype=float)
    series: dict[str, np.ndarray] = {FMU: fmu_result}
    extra: dict[str, np.ndarray] = {}
    gravity = None
    if params.g == 0.0:
        h = Inversion.from_parameters(params).history(t)
        markers = {"t_m": params.t_max, "t_end": params.t_end}
    else:
        h, events = exact_drop_weight(params, t)
        markers = {"t_turn": events.t_turn, "t_separation": events.t_separation}
        gravity = compare_gravity_solutions(params)
        window = t[t <= params.t_end]
        paper = paper_drop_weight(params, window)
        extra["paper Eqs 11-12"] = paper.to_records()
    series[CLOSED] = h.to_records()
    series[SOLVE_IVP] = integrate(params, t)
    pairs = [(CLOSED, FMU), (SOLVE_IVP, FMU), (CLOSED, SOLVE_IVP)]
    return Comparison(params, step, stop, series, compare_series(series, pairs), markers,
                      gravity, extra)


def _case_title(params: CrashParameters) -> str:
    gravity = f", g {params.g:g} m/s2" if params.g else ""
    return (f"{params.mass:g} kg at {params.speed * 3.6:.4g} km/h, x_max "
            f"{params.x_max * 1000:.4g} mm, e {params.e:.3g}{gravity}")


def figure_notes(comparison: Comparison) -> tuple[dict[str, str], str | None]:
    """What a comparison figure must say in words: why a series stops early, and what
    the shading of a second impact means."""
    if not comparison.params.g:
        return {}, None
    ends = {CLOSED: "its exact solution covers one impact,\nup to the second contact",
            "paper Eqs 11-12": "printed for 0 to t_end only"}
    phase = np.asarray(comparison.series[FMU]["phase"])
    note = None
    if np.any((phase[:-1] == 0) & (phase[1:] != 0)):  # free, then in contact again
        note = ("the weight falls back and hits again: that impact runs along the "
                "unloading branch k' and leaves no new crush")
    return ends, note


def write_comparison(comparison: Comparison, out_dir: str | Path, stem: str = "compare",
                     *, velocity_unit: str = "m/s", title: str | None = None
                     ) -> dict[str, Path]:
    """Write the comparison as JSON, CSV (all histories side by side) and a PNG figure."""
    from ..figures import crash_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / f"{stem}.json", "csv": out / f"{stem}.csv",
             "png": out / f"{stem}.png"}
    payload: dict[str, Any] = {
        "parameters": {n: getattr(comparison.params, n) for n in ("mass", "speed", "x_max",
                                                                  "e", "g")},
        "units": {"mass": "kg", "speed": "m/s", "x_max": "m", "e": "1", "g": "m/s2",
                  **{f"max_abs[{s}]": u for s, u in COMPARED.items()}},
        "step_s": comparison.step, "stop_time_s": comparison.stop_time,
        "metrics": [{"first": m.first, "second": m.second, "signal": m.signal,
                     "unit": m.unit, "r2": m.r2, "one_minus_r2": m.one_minus_r2,
                     "max_abs": m.max_abs, "max_rel": m.max_rel,
                     "samples": m.samples} for m in comparison.metrics],
    }
    if comparison.gravity is not None:
        payload["paper_eqs_11_12_vs_exact"] = vars(comparison.gravity)
    paths["json"].write_text(json.dumps(payload, indent=2, default=float) + "\n")
    with paths["csv"].open("w", newline="") as f:
        writer = csv.writer(f)
        names = list(comparison.series)
        header = ["time [s]"] + [f"{sig} {name} [{unit}]" for name in names
                                 for sig, unit in COMPARED.items()]
        writer.writerow(header)
        time = comparison.series[FMU]["time"]
        for i, t in enumerate(time):
            writer.writerow([f"{t:.9g}"] + [f"{comparison.series[n][s][i]:.15g}"
                                            for n in names for s in COMPARED])
    # The closed form first: the differences panel shows each computation minus it.
    series = {name: comparison.series[name] for name in (CLOSED, FMU, SOLVE_IVP)}
    series.update(comparison.extra)
    ends, note = figure_notes(comparison)
    crash_figure(series, paths["png"], title=title or ("FMU vs closed form vs solve_ivp: "
                                                       + _case_title(comparison.params)),
                 markers=comparison.markers, velocity_unit=velocity_unit,
                 phase_from=FMU, differences=True, signals=tuple(COMPARED), ends=ends,
                 note=note)
    return paths
