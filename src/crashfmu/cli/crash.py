"""``crashfmu invert``, ``compare``, ``demo`` and ``build``: one crash, its FMU, the demo."""

from __future__ import annotations

import argparse
import json
import math
import shlex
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
    figure_path,
    fmt,
    output_folder,
    parameters_from_args,
    quantity,
    writing_into,
)
from .pulse import add_pulse_options, invert_pulse

if TYPE_CHECKING:  # imported where used: crashfmu --version needs no numpy
    from ..paper.closed_form import Inversion
    from ..verify.harness import Metric

__all__ = ["add_invert_parser", "add_parsers"]


def _five_thirty_rows(inversion: Inversion, speed: float) -> list[tuple[str, float, str, str]]:
    """The 5-30 rule's rows for the closed-form pulse (none if it never gets there)."""
    from ..pulse.metrics import five_thirty_time

    rule = five_thirty_time(lambda t: float(inversion.kinematics(t)[2]), speed)
    if rule is None:
        return []
    return [("t_5in", rule[0], "s", "5-30 rule: an unrestrained occupant has moved 127 mm "
                                    "(5 in) relative to the vehicle"),
            ("time_to_fire", rule[1], "s", "5-30 rule: required airbag time to fire, "
                                           "t_5in - 30 ms")]


def _invert(args: argparse.Namespace) -> int:
    if args.plot is not None:
        args.plot = figure_path(args.plot)
    if args.pulse is not None:
        return invert_pulse(args)
    from ..paper.closed_form import Inversion

    params = parameters_from_args(args)
    inversion = Inversion.from_parameters(params)
    rows = [(n, float(v), u, d) for n, v, u, d in inversion.summary()]
    notes = []
    if params.g != 0.0:
        # A drop weight: the closed form is its free impact, and the 5-30 rule, an airbag's
        # firing time for an occupant of a vehicle, has no meaning for it.
        notes += [f"g = {params.g:g} m/s2 (a drop weight) is not part of these figures: "
                  f"the closed form is the free impact (g = 0); crashfmu compare runs the "
                  f"drop-weight variant",
                  "no 5-30 rule (t_5in, time_to_fire): it times an airbag for an occupant "
                  "in a vehicle, and means nothing for a drop weight"]
    else:
        rows += _five_thirty_rows(inversion, params.speed)
    if args.json:
        payload: dict[str, Any] = {n: {"value": v, "unit": u, "meaning": d}
                                   for n, v, u, d in rows}
        payload["notes"] = notes
        print(json.dumps(payload, indent=2))
    else:
        print(f"crashfmu invert: {params.mass:g} kg at {params.speed:.4g} m/s "
              f"({params.speed * 3.6:.4g} km/h), x_max {params.x_max * 1000:.4g} mm, "
              f"e {params.e:.4g}")
        width = max(len(n) for n, *_ in rows)
        for name, value, unit, meaning in rows:
            print(f"  {name:<{width}}  {fmt(value):>12}  {unit:<6} {meaning}")
        for note in notes:
            print(f"  note: {note}")
    if args.plot:
        import numpy as np

        from ..figures import crash_figure

        t = np.linspace(0.0, 1.25 * float(inversion.t_end), 1201)
        path = crash_figure(
            {"closed form": inversion.history(t)}, args.plot,
            title=(f"Closed-form crash pulse: {params.mass:g} kg at "
                   f"{params.speed * 3.6:.4g} km/h, x_max {params.x_max * 1000:.4g} mm, "
                   f"e {params.e:.3g}"),
            markers={"t_m": float(inversion.t_max), "t_end": float(inversion.t_end)},
            velocity_unit=args.velocity_unit)
        print(f"figure written to {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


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
    if not enabled:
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


def _demo(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    command = "crashfmu " + " ".join(shlex.quote(a) for a in (args.argv or []))
    with writing_into(args.out, "--out") as folder:
        run_demo(folder, velocity_unit=args.velocity_unit, command=command)
    return 0


def _build(args: argparse.Namespace) -> int:
    from ..project import build_all

    if args.fmi_version == 3 and args.backend != "c":
        raise InputError("--fmi-version 3 builds native FMUs only: add --backend c")
    kind = "native C" if args.backend == "c" else "pythonfmu"
    if args.fmi_version == 3:
        kind += ", FMI 3.0"
        print("note: no systems (.ssp) for FMI 3.0: SSP 1.0 covers FMI 1.0 and 2.0 only",
              file=sys.stderr)
    with writing_into(args.out, "--out") as out:
        for path in build_all(out, backend=args.backend, fmi_version=args.fmi_version):
            print(f"built {path} ({path.stat().st_size / 1e3:.0f} kB, {kind})")
    return 0


#: What ``crashfmu examples`` writes out: (the sources folder, inside it, where it goes).
_EXAMPLES = (("studies", "", "studies"), ("examples", "pulses", "examples/pulses"))


def _examples(args: argparse.Namespace) -> int:
    """Write the shipped studies and sample pulses into a folder (from the checkout, or
    from their copies inside the installed wheel), so that the docs' commands that
    name them run after a ``pip install``. A file already there is kept, and said."""
    import shutil

    from ..registry import sources_root

    out = output_folder(args.out, "--out")
    written = kept = 0
    for root, inside, target in _EXAMPLES:
        source = sources_root(root) / inside
        for path in sorted(p for p in source.rglob("*") if p.is_file()):
            if "__pycache__" in path.parts:
                continue
            destination = out / target / path.relative_to(source)
            if destination.exists():  # perhaps edited: never overwritten
                kept += 1
                continue
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, destination)
            written += 1
        print(f"  {target + '/':<17} {out / target}")
    print(f"crashfmu examples: {written} files written into {out}"
          + (f"; {kept} already there, kept as they were" if kept else ""))
    return 0


def add_invert_parser(sub: Any) -> None:
    """The ``invert`` subcommand (first in the help, as the first thing people do)."""
    invert = sub.add_parser("invert", help="crash course from mass, speed, crush and "
                                           "restitution (the paper's closed form)")
    add_parameter_options(invert)
    invert.add_argument("--json", action="store_true", help="print JSON instead of a table")
    invert.add_argument("--plot", metavar="FILE.png", default=None,
                        help="write acceleration, velocity and crush over time")
    invert.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                        help=VELOCITY_UNIT_HELP)
    add_pulse_options(invert, required=False)
    invert.set_defaults(run=_invert)


def add_parsers(sub: Any) -> None:
    """The ``compare``, ``demo`` and ``build`` subcommands."""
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

    demo = sub.add_parser("demo", help="the paper's examples end to end: build, run through "
                                       "fmpy, compare, report (the main job)")
    demo.add_argument("--out", default="out/demo", metavar="DIR",
                      help="folder for the report, figures, CSV and JSON (default out/demo)")
    demo.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                      help=VELOCITY_UNIT_HELP)
    demo.set_defaults(run=_demo)

    from ..registry import MODELS, system_sources

    # Both lists from the registry, so that the help names what a build writes.
    build = sub.add_parser("build", help=f"build the project's FMUs ({', '.join(MODELS)}) "
                                         f"and its systems as .ssp "
                                         f"({', '.join(p.stem for p in system_sources())})")
    build.add_argument("--out", default="build", metavar="DIR",
                       help="folder to write the .fmu and .ssp files into (default: ./build)")
    build.add_argument("--backend", choices=("python", "c"), default="python",
                       help="python: pythonfmu, for Python hosts (fmpy, libcosimpy); c: "
                            "native builds compiled with the system's C compiler, for any "
                            "FMI host (default python)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                       help="2: FMI 2.0 FMUs and systems (default); 3: FMI 3.0 co-simulation "
                            "FMUs of the models, native only (with --backend c)")
    build.set_defaults(run=_build)

    examples = sub.add_parser("examples", help="write the shipped studies (studies/) and "
                                               "sample pulses (examples/pulses/) into a "
                                               "folder, for the commands of the docs")
    examples.add_argument("--out", default=".", metavar="DIR",
                          help="folder to write studies/ and examples/pulses/ into "
                               "(default: the current folder); files already there are "
                               "kept")
    examples.set_defaults(run=_examples)
