"""``crashfmu compare``: the FMU against the closed form and solve_ivp for one crash."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from .common import (
    VELOCITY_UNIT_HELP,
    add_parameter_options,
    as_given,
    crashpulse_file,
    parameters_from_args,
    quantity,
    writing_into,
)

if TYPE_CHECKING:
    from ..verify.harness import Metric

__all__ = ["add_parsers"]


#: A run announced beforehand with its estimated duration, and shown with a progress bar
#: from half of it on [s].
_LONG_RUN = 10.0


def _time(seconds: float) -> str:
    """A time for people: ms below a second, s from there."""
    return f"{seconds * 1e3:.4g} ms" if seconds < 1.0 else f"{seconds:.4g} s"


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} minutes"


@contextmanager
def _progress_bar(enabled: bool, stop: float) -> Iterator[Callable[[float], None] | None]:
    """A tqdm bar on stderr over the FMU's simulated time [s] up to ``stop``, or None."""
    import importlib.util

    # tqdm comes with the studies extra: without it the run goes on without a bar.
    if not enabled or importlib.util.find_spec("tqdm") is None:
        yield None
        return
    import shutil

    from tqdm import tqdm

    # A terminal of no stated size (a pty of 0 x 0) gets 80 x 24: tqdm would hide the bar.
    size = shutil.get_terminal_size()
    with tqdm(total=stop, unit="s", file=sys.stderr, ncols=size.columns, nrows=size.lines,
              desc="FMU, simulated time", bar_format="{desc}: {percentage:3.0f}%|{bar}| "
              "{n:.4g}/{total:.4g} s [{elapsed}<{remaining}]") as bar:
        def update(time: float) -> None:
            bar.update(min(time, stop) - bar.n)
        yield update


def _max_abs(metric: Metric) -> str:
    """The largest absolute error as printed: at round-off (its relative error below
    ``ROUND_OFF``), a bound of one digit rounded up, ``ROUND_OFF`` times the peak."""
    from ..verify.comparison import ROUND_OFF

    if not metric.max_rel < ROUND_OFF or metric.max_abs == 0.0:
        return f"{metric.max_abs:.3e}"
    bound = ROUND_OFF * metric.max_abs / metric.max_rel  # ROUND_OFF x the reference's peak
    exponent = math.floor(math.log10(bound))
    return f"< {math.ceil(bound / 10.0 ** exponent - 1e-9)}e{exponent}"


def _compare(args: argparse.Namespace) -> int:
    from ..project import ensure_fmus
    from ..verify.comparison import as_bound
    from ..verify.harness import SECONDS_PER_STEP, comparison_steps, write_comparison
    from ..verify.harness import run_comparison as run

    if args.tol is not None and not (math.isfinite(args.tol) and args.tol >= 0.0):
        raise InputError(f"--tol {args.tol!r} is not allowed: the tolerance is a relative "
                         f"error, a finite number >= 0 (e.g. 1e-9)")
    params = parameters_from_args(args)
    step = quantity(args.step, "time", "step")
    stop = None if args.stop_time is None else quantity(args.stop_time, "time", "stop-time")
    fmu = crashpulse_file(args.fmu) if args.fmu else None
    stop, steps = comparison_steps(params, step=step, stop_time=stop)  # refused up front
    seconds = steps * SECONDS_PER_STEP
    if seconds > _LONG_RUN:
        print(f"crashfmu compare: warning: {steps:.3g} steps ({stop:.4g} s at a step of "
              f"{step * 1e3:g} ms) take about {_duration(seconds)} here; a larger --step or "
              f"a shorter --stop-time is quicker", file=sys.stderr)
    with writing_into(args.out, "--out") as out:
        if fmu is None:
            fmu = ensure_fmus(out / "fmus")["CrashPulse"]
        with _progress_bar(seconds > _LONG_RUN / 2 and sys.stderr.isatty(), stop) as bar:
            comparison = run(fmu, params, step=step, stop_time=stop, progress=bar)
        case = as_given(args, params)
        paths = write_comparison(comparison, out, velocity_unit=args.velocity_unit,
                                 title=f"FMU vs closed form vs solve_ivp: {case}")
    samples = comparison.series["FMU"].size
    print(f"crashfmu compare: {case}; step {comparison.step * 1e3:g} ms, "
          f"stop {_time(comparison.stop_time)}, {samples} samples")
    print(f"  {'pair':<26} {'signal':<6} {'R^2 (Eq 10)':>12} {'1 - R^2':>9} "
          f"{'max |error|':>12} {'unit':<5} {'max rel':>9}")
    for m in comparison.metrics:  # round-off as bounds: the same on every machine
        print(f"  {m.first + ' vs ' + m.second:<26} {m.signal:<6} {m.r2:12.9f} "
              f"{as_bound(m.one_minus_r2):>9} {_max_abs(m):>12} {m.unit:<5} "
              f"{as_bound(m.max_rel, spec='.2e'):>9}")
    if comparison.gravity is not None:
        gap = comparison.gravity
        print("  the paper's Eqs 11-12 (as printed) vs the exact solution with gravity:")
        print(f"    peak crush {gap.peak_crush_paper * 1e3:.4f} mm vs "
              f"{gap.peak_crush_exact * 1e3:.4f} mm; zero velocity at "
              f"{gap.t_turn_paper * 1e3:.3f} ms vs {gap.t_turn_exact * 1e3:.3f} ms "
              f"(printed v there: {gap.velocity_at_t_turn_paper:.4f} m/s); "
              f"max |dx| {gap.max_abs_dx * 1e3:.4f} mm, max |dv| {gap.max_abs_dv:.4f} m/s")
    for kind, path in paths.items():
        print(f"  {kind:<4} {path}")
    if args.tol is not None:
        # NaN (a signal a step too coarse to sample) cannot be within any tolerance.
        failed = [m for m in comparison.metrics
                  if not (math.isfinite(m.max_rel) and math.isfinite(m.r2))
                  or m.max_rel > args.tol]
        if failed:
            worst = max(failed, key=lambda m: m.max_rel if math.isfinite(m.max_rel)
                        else math.inf)
            pair = f"({worst.first} vs {worst.second}, {worst.signal})"
            if math.isfinite(worst.max_rel) and math.isfinite(worst.r2):
                why = f"max relative error {worst.max_rel:.3g} {pair} exceeds"
            else:
                why = (f"R^2 {worst.r2:.3g} and max relative error {worst.max_rel:.3g} "
                       f"{pair} are not numbers (is the step too coarse?), which fails")
            print(f"crashfmu compare: FAILED: {why} --tol {args.tol:g}", file=sys.stderr)
            return 1
        print(f"  all max relative errors <= --tol {args.tol:g}")
    return 0



def add_parsers(sub: Any) -> None:
    """The ``compare`` subcommand."""
    compare = sub.add_parser("compare", help="FMU vs closed form vs solve_ivp for one crash: "
                                             "R^2, errors, CSV, JSON and a figure")
    add_parameter_options(compare)
    compare.add_argument("--step", default="1e-4", metavar="TIME",
                         help="communication step [s or ms], default 1e-4 (0.1 ms)")
    compare.add_argument("--stop-time", default=None, metavar="TIME",
                         help="end of the run [s or ms]; default 1.5 x t_end")
    compare.add_argument("--fmu", default=None, metavar="FILE",
                         help="CrashPulse.fmu to test (default: build it into OUT/fmus)")
    compare.add_argument("--out", default="out/compare", metavar="DIR",
                         help="folder for compare.json, compare.csv, compare.png "
                              "(default out/compare)")
    compare.add_argument("--tol", type=float, default=None, metavar="REL",
                         help="exit 1 if any max relative error exceeds REL (e.g. 1e-9)")
    compare.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                         help=VELOCITY_UNIT_HELP)
    compare.set_defaults(run=_compare)

