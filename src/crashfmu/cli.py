"""Command line of crashfmu: thin subcommands over the library.

``main(argv)`` parses, calls one library function and prints; a refused input prints one
line on stderr and exits 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import __version__
from .closed_form import Inversion
from .model.parameters import PARAMETERS, CrashParameters
from .registry import MODELS
from .units import PLAUSIBLE_BARE, bare_number_warning, parse_quantity

__all__ = ["main", "measured_label", "parameters_from_args", "quantity"]

_KINDS = MODELS["CrashPulse"].kinds()
_EXAMPLES = {"mass": "1500", "speed": "50km/h", "x_max": "636mm", "e": "0.157", "g": "9.81"}
_VELOCITY_UNIT_HELP = "unit of velocity in the figures: m/s or km/h (default m/s)"


class _Parser(argparse.ArgumentParser):
    """argparse with every refusal on one line, like the rest of crashfmu's messages."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def quantity(text: str | float, kind: str, name: str) -> float:
    """``parse_quantity``, and a warning on stderr when a bare number looks like a unit
    was left out (a crush of 636 m)."""
    warning = bare_number_warning(text, kind, name)
    if warning:
        print(f"crashfmu: warning: {warning}", file=sys.stderr)
    return parse_quantity(text, kind, name)


def _output_folder(path: str, option: str) -> Path:
    """A folder to write into: refused, in one line, if it is a file or cannot be made."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option} {path}: is a file; give a folder to write into")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"{option} {path}: cannot be created ({error.strerror})") from None
    return folder


def _crashpulse_file(path: str) -> Path:
    """An existing, readable CrashPulse FMU, or a one-line refusal saying what it is."""
    from xml.etree import ElementTree as ET

    fmu = Path(path)
    if not fmu.exists():
        raise ValueError(f"--fmu {path}: no such file")
    if fmu.is_dir():
        raise ValueError(f"--fmu {path}: is a folder; give the .fmu file")
    try:
        with fmu.open("rb") as f:
            f.read(4)
        with zipfile.ZipFile(fmu) as archive:
            description = ET.fromstring(archive.read("modelDescription.xml"))
    except OSError as error:
        raise ValueError(f"--fmu {path}: cannot be read ({error.strerror})") from None
    except (zipfile.BadZipFile, KeyError, ET.ParseError):
        raise ValueError(f"--fmu {path}: is not an FMU (an FMU is a zip archive with a "
                         f"modelDescription.xml)") from None
    name = description.get("modelName")
    if name != "CrashPulse":
        raise ValueError(f"--fmu {path}: is an FMU of the model {name!r}; crashfmu compare "
                         f"runs CrashPulse (build one with crashfmu build)")
    return fmu


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """Options for the model parameters, derived from the one parameter table."""
    group = parser.add_argument_group("crash parameters (defaults: the paper's vehicle)")
    for name, p in PARAMETERS.items():
        group.add_argument(
            f"--{name.replace('_', '-')}", dest=name, default=None, metavar="VALUE",
            help=f"{p.description} [{p.unit}], allowed {p.allowed}; default {p.default:g}"
                 f" (e.g. {_EXAMPLES[name]})")
    group.add_argument("--rebound", default=None, metavar="SPEED",
                       help="measured rebound speed |v'| instead of --e [m/s, km/h or "
                            "mph], e.g. 2.18")


def parameters_from_args(args: argparse.Namespace) -> CrashParameters:
    """Validated parameters from parsed options (units read from the text)."""
    values: dict[str, float] = {}
    for name, p in PARAMETERS.items():
        raw = getattr(args, name)
        values[name] = p.default if raw is None else quantity(raw, _KINDS[name], name)
    if args.rebound is not None:
        if args.e is not None:
            raise ValueError("give either --e or --rebound, not both")
        rebound = quantity(args.rebound, "speed", "rebound")
        return CrashParameters.from_rebound(values["mass"], values["speed"],
                                            values["x_max"], rebound, g=values["g"])
    return CrashParameters(**values)


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _as_given(args: argparse.Namespace, params: CrashParameters) -> str:
    """The case as the user wrote it: their numbers and units, defaults in SI."""
    def shown(name: str, unit: str, value: float) -> str:
        raw = getattr(args, name, None)
        if raw is None:
            return f"{value:.4g} {unit}".strip()
        text = str(raw).strip()
        try:
            float(text)
        except ValueError:
            return text  # written with its unit
        return f"{text} {unit}".strip()  # a bare number is SI
    case = (f"{shown('mass', 'kg', params.mass)} at {shown('speed', 'm/s', params.speed)}, "
            f"x_max {shown('x_max', 'm', params.x_max)}, ")
    if getattr(args, "rebound", None) is not None:
        case += f"v' {shown('rebound', 'm/s', abs(params.v_rebound))}"
    else:
        case += f"e {shown('e', '', params.e)}"
    if params.g:
        case += f", g {shown('g', 'm/s2', params.g)}"
    return case


def _read_pulse_args(args: argparse.Namespace) -> tuple[Any, float, str, str]:
    """The pulse named on the command line, filtered as asked (the whole record, samples
    before time zero included), its impact speed, where that came from, and a note of
    the filter."""
    from .pulse.filters import cfc_filter
    from .pulse.readers import read_pulse

    pulse = read_pulse(args.pulse, time_unit=args.time_unit, accel_unit=args.accel_unit,
                       channel=args.channel, time_column=_column(args.time_column),
                       accel_column=_column(args.accel_column))
    if args.flip_sign:
        pulse.acceleration = -pulse.acceleration
    _check_sign(pulse.time, pulse.acceleration, args.flip_sign)
    if args.speed is not None:
        v0, v0_source = quantity(args.speed, "speed", "speed"), "--speed"
    elif pulse.v0 is not None:
        v0, v0_source = pulse.v0, pulse.v0_source
        if v0 > PLAUSIBLE_BARE["speed"]:
            print(f"crashfmu: warning: the file states an impact speed of {v0:g} m/s "
                  f"({v0_source}); over {PLAUSIBLE_BARE['speed']:g} m/s is unusual for a "
                  f"crash test: if it means km/h, give --speed {v0:g}km/h", file=sys.stderr)
    else:
        raise ValueError(f"{args.pulse} does not state the impact speed: give --speed "
                         f"(e.g. --speed 50km/h)")
    if args.cfc != "none":
        if pulse.filtered and not args.refilter:
            raise ValueError(
                f"{pulse.source}: the channel is already filtered ({pulse.filter_note}); "
                f"CFC {args.cfc} on top makes a steeper filter than any J211 class and "
                f"changes peaks and clips. Leave out --cfc, or add --refilter to filter "
                f"it anyway")
        pulse.acceleration = cfc_filter(pulse.time, pulse.acceleration, int(args.cfc))
        note = f"CFC {args.cfc} applied" + (
            f" over data already filtered ({pulse.filter_note}), as --refilter asked"
            if pulse.filtered else "")
    elif pulse.filtered:
        note = f"{pulse.filter_note} in the data" if pulse.cfc is None else \
            f"CFC {pulse.cfc} in the data"
    elif pulse.filtered is False:
        note = "none (unfiltered, as the file states)"
    else:
        note = "none (as read; the file does not say whether it was filtered)"
    if pulse.choice_note:
        print(f"crashfmu: {pulse.choice_note}", file=sys.stderr)
    return pulse, v0, v0_source, note


def _column(text: str) -> str | int:
    """A CSV column by 0-based number, or by its header name."""
    return int(text) if text.isdigit() else text


def _check_sign(time: np.ndarray, acceleration: np.ndarray, flipped: bool) -> None:
    """Refuse a record that speeds the vehicle up: the sign convention is the other one."""
    after = time >= 0.0
    if np.count_nonzero(after) < 2:
        return
    gained = float(np.trapezoid(acceleration[after], time[after]))
    if gained > 0.0:
        hint = ("you gave --flip-sign: leave it out, this file is already forward-positive"
                if flipped else "if the file has deceleration positive, add --flip-sign")
        raise ValueError(f"the acceleration is mostly positive (it adds {gained:.3g} m/s "
                         f"toward the barrier), but a frontal crash pulse slows the vehicle "
                         f"and is negative forward-positive; {hint}")


def _offset_warning(metrics: Any) -> None:
    warning = metrics.offset_warning()
    if warning:
        print(f"crashfmu: warning: {warning}", file=sys.stderr)


def _metrics(args: argparse.Namespace) -> int:
    from .pulse.metrics import pulse_metrics

    pulse, v0, v0_source, note = _read_pulse_args(args)
    m = pulse_metrics(pulse.time, pulse.acceleration, v0, clip_mode=args.clip)
    _offset_warning(m)
    rows = m.rows()
    if args.json:
        print(json.dumps({"source": pulse.source, "channel": pulse.channel, "filter": note,
                          "v0_source": v0_source,
                          "metrics": {n: {"value": v, "unit": u, "meaning": d}
                                      for n, v, u, d in rows}}, indent=2))
        return 0
    print(f"crashfmu metrics: {pulse.source} [{pulse.channel}], {pulse.time.size} samples "
          f"from {pulse.time[0] * 1e3:.4g} to {pulse.time[-1] * 1e3:.4g} ms; filter: {note}")
    print(f"  metrics from time zero; v0 {v0:.5g} m/s ({v0 * 3.6:.5g} km/h) from "
          f"{v0_source}")
    width = max(len(n) for n, *_ in rows)
    for name, value, unit, meaning in rows:
        shown = "not in record" if value is None else _fmt(value)
        print(f"  {name:<{width}}  {shown:>13}  {unit:<4} {meaning}")
    return 0


def measured_label(filter_note: str) -> str:
    """The legend of a measured trace, with the filter it went through ("measured, CFC
    60"), from the note ``_read_pulse_args`` makes."""
    if filter_note.startswith("none"):
        return "measured, unfiltered" if "unfiltered" in filter_note else \
            "measured, as read"
    return "measured, " + filter_note.replace(" applied", "")


def _inversion_payload(pulse: Any, note: str, mass: tuple[float, str],
                       v0: tuple[float, str], result: Any) -> dict[str, Any]:
    """``invert --pulse --json``: every number with its unit, and where mass and speed came
    from."""
    def r2(fit: Any) -> dict[str, float]:
        return {"acceleration": fit.r2_acceleration, "velocity": fit.r2_velocity,
                "displacement": fit.r2_displacement}

    fitted = result.fitted
    return {
        "source": pulse.source, "channel": pulse.channel, "filter": note,
        "mass": {"value": mass[0], "unit": "kg", "source": mass[1]},
        "v0": {"value": v0[0], "unit": "m/s", "source": v0[1]},
        "t_zero_velocity_record": {"value": result.t_zero_velocity, "unit": "s"},
        "read_off": {n: {"value": float(v), "unit": u, "meaning": d}
                     for n, v, u, d in result.read_off.summary()},
        "r2_read_off": r2(result),
        "least_squares": None if fitted is None else {
            "x_max": {"value": float(fitted.model.x_max), "unit": "m"},
            "e": {"value": float(fitted.model.e), "unit": "1"}, "r2": r2(fitted)},
        "metrics": {n: {"value": v, "unit": u, "meaning": d}
                    for n, v, u, d in result.metrics.rows()},
    }


def _invert_pulse(args: argparse.Namespace) -> int:
    from .pulse.inversion import invert_pulse

    pulse, v0, v0_source, note = _read_pulse_args(args)
    if args.mass is not None:
        mass, mass_source = quantity(args.mass, "mass", "mass"), "--mass"
    elif pulse.mass is not None:
        mass, mass_source = pulse.mass, pulse.mass_source
    else:
        mass = PARAMETERS["mass"].default
        mass_source = "the default: the file does not state the mass, give --mass"
        print(f"crashfmu: warning: {pulse.source} does not state the test mass; the "
              f"stiffnesses, forces and energies below are for {mass:g} kg (give --mass)",
              file=sys.stderr)
    result = invert_pulse(pulse.time, pulse.acceleration, mass, v0)
    _offset_warning(result.metrics)
    model, fitted = result.read_off, result.fitted
    if args.json:
        print(json.dumps(_inversion_payload(pulse, note, (mass, mass_source),
                                            (v0, v0_source), result), indent=2))
    else:
        print(f"crashfmu invert --pulse: {pulse.source} [{pulse.channel}]; filter: {note}")
        print(f"  mass {mass:g} kg from {mass_source}; v0 {v0:.5g} m/s "
              f"({v0 * 3.6:.5g} km/h) from {v0_source}")
        print(f"  read off the record: x_max {float(model.x_max) * 1e3:.5g} mm, rebound "
              f"{float(model.v_rebound):.4g} m/s, e {float(model.e):.4g}")
        print(f"  spring-mass model: omega {float(model.omega):.5g} rad/s, omega' "
              f"{float(model.omega_unload):.5g} rad/s, t_m {float(model.t_max) * 1e3:.4g} ms "
              f"(record: {result.t_zero_velocity * 1e3:.4g} ms), t_end "
              f"{float(model.t_end) * 1e3:.4g} ms, k {float(model.k):.5g} N/m")
        print(f"  R^2 (Eq 10), record vs model: velocity {result.r2_velocity * 100:.4f} %, "
              f"displacement {result.r2_displacement * 100:.4f} %, acceleration "
              f"{result.r2_acceleration * 100:.2f} % (the paper: 98.35 % and 97.47 % in "
              f"velocity and displacement against its FE model)")
        if fitted is not None:
            print(f"  least-squares fit of (x_max, e) to the velocity: x_max "
                  f"{float(fitted.model.x_max) * 1e3:.5g} mm, e {float(fitted.model.e):.4g}; "
                  f"R^2 velocity {fitted.r2_velocity * 100:.4f} %, displacement "
                  f"{fitted.r2_displacement * 100:.4f} %, acceleration "
                  f"{fitted.r2_acceleration * 100:.2f} %")
    if args.plot:
        from .figures import crash_figure
        from .harness import as_records

        t0 = result.time[0]
        measured = as_records(result.time - t0, a=np.interp(result.time, pulse.time,
                                                          pulse.acceleration),
                            v=result.measured_v, x=result.measured_x)
        series: dict[str, Any] = {measured_label(note): measured,
                                  "read-off model": model.history(result.time - t0)}
        if fitted is not None:
            series["least-squares fit"] = fitted.model.history(result.time - t0)
        path = crash_figure(series, args.plot, signals=("a", "v", "x"),
                            title=f"Pulse inversion: {Path(pulse.source).name}, {mass:g} kg"
                                  + (f"\n{pulse.info['Title']}" if pulse.info.get("Title")
                                     else ""),
                            markers={"t_m": float(model.t_max), "t_end": float(model.t_end)},
                            phase_from="read-off model", velocity_unit=args.velocity_unit)
        print(f"  figure written to {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _figure_path(path: str) -> str:
    """A file to write a figure to; a folder is refused, not silently written beside."""
    if Path(path).is_dir():
        raise ValueError(f"--plot {path}: is a folder; give a file name such as "
                         f"{Path(path) / 'pulse.png'}")
    return path


def _invert(args: argparse.Namespace) -> int:
    if args.plot is not None:
        args.plot = _figure_path(args.plot)
    if args.pulse is not None:
        return _invert_pulse(args)
    params = parameters_from_args(args)
    inversion = Inversion.from_parameters(params)
    rows = [(n, float(v), u, d) for n, v, u, d in inversion.summary()]
    if args.json:
        payload: dict[str, Any] = {n: {"value": v, "unit": u, "meaning": d}
                                   for n, v, u, d in rows}
        print(json.dumps(payload, indent=2))
    else:
        print(f"crashfmu invert: {params.mass:g} kg at {params.speed:.4g} m/s "
              f"({params.speed * 3.6:.4g} km/h), x_max {params.x_max * 1000:.4g} mm, "
              f"e {params.e:.4g}")
        width = max(len(n) for n, *_ in rows)
        for name, value, unit, meaning in rows:
            print(f"  {name:<{width}}  {_fmt(value):>12}  {unit:<6} {meaning}")
        if params.g != 0.0:
            print("  (g is ignored here: the closed form above is the free impact; "
                  "see crashfmu compare for the drop-weight variant)")
    if args.plot:
        from .figures import crash_figure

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


def _compare(args: argparse.Namespace) -> int:
    from .harness import run_comparison as run
    from .harness import write_comparison
    from .project import ensure_fmus

    if args.tol is not None and not (math.isfinite(args.tol) and args.tol >= 0.0):
        raise ValueError(f"--tol {args.tol!r} is not allowed: the tolerance is a relative "
                         f"error, a finite number >= 0 (e.g. 1e-9)")
    params = parameters_from_args(args)
    step = quantity(args.step, "time", "step")
    stop = None if args.stop_time is None else quantity(args.stop_time, "time", "stop-time")
    fmu = _crashpulse_file(args.fmu) if args.fmu else None
    out = _output_folder(args.out, "--out")
    if fmu is None:
        fmu = ensure_fmus(out / "fmus")["CrashPulse"]
    comparison = run(fmu, params, step=step, stop_time=stop)
    case = _as_given(args, params)
    paths = write_comparison(comparison, out, velocity_unit=args.velocity_unit,
                             title=f"FMU vs closed form vs solve_ivp: {case}")
    samples = comparison.series["FMU"].size
    print(f"crashfmu compare: {case}; step {comparison.step * 1e3:g} ms, "
          f"stop {comparison.stop_time * 1e3:.4g} ms, {samples} samples")
    print(f"  {'pair':<26} {'signal':<6} {'R^2 (Eq 10)':>12} {'1 - R^2':>9} "
          f"{'max |error|':>12} {'unit':<5} {'max rel':>9}")
    for m in comparison.metrics:
        print(f"  {m.first + ' vs ' + m.second:<26} {m.signal:<6} {m.r2:12.9f} "
              f"{m.one_minus_r2:9.1e} {m.max_abs:12.3e} {m.unit:<5} {m.max_rel:9.2e}")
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
    from .demo import run_demo

    folder = _output_folder(args.out, "--out")
    command = "crashfmu " + " ".join(shlex.quote(a) for a in (args.argv or []))
    run_demo(folder, velocity_unit=args.velocity_unit, command=command)
    return 0


def _build(args: argparse.Namespace) -> int:
    from .project import build_all

    out = _output_folder(args.out, "--out")
    kind = "native C" if args.backend == "c" else "pythonfmu"
    for path in build_all(out, backend=args.backend):
        print(f"built {path} ({path.stat().st_size / 1e3:.0f} kB, {kind})")
    return 0


def _assignment(text: str, models: dict[str, str]) -> tuple[str, float]:
    """COMPONENT.PARAM=VALUE from --set, checked against the component's parameter table
    (``models``: component -> registered model); the value may carry its unit, of the kind
    the parameter's unit measures."""
    from .model.spec import check_parameter, close_match

    name, sep, value = (part.strip() for part in text.partition("="))
    if not sep or "." not in name:
        raise ValueError(f"--set {text!r}: write COMPONENT.PARAMETER=VALUE, e.g. "
                         f"belt.slack=30mm or vehicle.speed=56km/h")
    component, _, param = name.partition(".")
    entries = {c: MODELS[m] for c, m in models.items() if m in MODELS}
    if component not in entries or param not in entries[component].spec.parameters:
        known = [f"{c}.{p}" for c, e in entries.items() for p in e.spec.parameters]
        raise ValueError(f"--set {name}: the system has no such parameter"
                         f"{close_match(name, known)}; it has {', '.join(known)}")
    model = entries[component]
    number = quantity(value, model.kinds()[param], name)
    check_parameter(param, number, model.spec.parameters)  # refused here, not mid-run
    return name, number


def _system(args: argparse.Namespace) -> int:
    from .systems.run import metrics_payload, run_system, write_system_run
    from .systems.ssp import read_ssp

    system = read_ssp(args.ssp)  # a file that is no .ssp is refused before anything runs
    overrides = dict(_assignment(text, system.components) for text in args.set or [])
    step = quantity(args.step, "time", "step") if args.step is not None else None
    stop = quantity(args.stop, "time", "stop") if args.stop is not None else None
    out = _output_folder(args.out, "--out")
    run = run_system(args.ssp, engine=args.engine, scheme=args.scheme, step=step, stop=stop,
                     overrides=overrides)
    paths = write_system_run(run, out)
    if args.json:
        print(json.dumps(metrics_payload(run), indent=2))
        return 0
    print(f"crashfmu system: {run.system.name} ({run.system.description}); {run.engine}, "
          f"{run.scheme} coupling, step {run.step * 1e3:g} ms")
    for note in run.notes:
        print(f"  note: {note}")
    from .systems.metrics import SYSTEM_METRICS

    width = max(len(n) for n in SYSTEM_METRICS)
    for name, (unit, meaning) in SYSTEM_METRICS.items():
        value = run.metrics[name]
        shown = "not in run" if value is None else _fmt(value)
        print(f"  {name:<{width}}  {shown:>12}  {unit:<3} {meaning}")
    for kind, path in paths.items():
        print(f"  {kind:<4} {path}")
    return 0


def _parameter_units(model: str) -> dict[str, str]:
    """The unit of each parameter a study of ``model`` can vary: CrashPulse's, or for one
    of the project's systems each component's, as ``component.parameter``."""
    if model.endswith(".ssp"):
        from .registry import system_sources
        from .systems.run import parameter_tables
        from .systems.ssp import load_system_source

        for source in system_sources():
            system = load_system_source(source)
            if f"{system.name}.ssp" == Path(model).name:
                return {f"{c}.{n}": p.unit for c, table in parameter_tables(system).items()
                        for n, p in table.items()}
        return {}
    return {n: p.unit for n, p in PARAMETERS.items()}


def _sweep(args: argparse.Namespace) -> int:
    from .studies.evaluate import metric_units
    from .studies.runner import progress_bar, run_study
    from .studies.study import load_study

    study = load_study(args.study)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: give 1 or more worker processes")
    out = _output_folder(args.out or f"out/sweep/{Path(args.study).stem}", "--out")
    quiet = args.json or not sys.stderr.isatty()
    result = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                       progress=progress_bar(not quiet))
    rows = result.table.to_pylist()
    units = {**_parameter_units(study.model), **metric_units(study.model)}
    failed = [r for r in rows if r["status"] != "ok"]
    written = {"parquet": str(result.path)}
    if args.csv:
        import pyarrow.csv as pacsv

        csv_path = out / "results.csv"
        pacsv.write_csv(result.table, csv_path)
        written["csv"] = str(csv_path)
    if args.plot:
        from .figures import study_figure

        for metric in study.metrics:
            written[f"png {metric}"] = str(study_figure(
                rows, study.varied(), metric, units, out / f"{metric}.png",
                title=f"{Path(args.study).stem}: {metric} ({study.model})"))
    if args.json:
        print(json.dumps({"study": str(args.study), "cases": len(rows),
                          "computed": result.computed, "skipped": result.skipped,
                          "failed": len(failed), "seconds": result.seconds,
                          "units": {m: units.get(m, "") for m in study.metrics},
                          "files": written}, indent=2))
        return 0
    print(f"crashfmu sweep: {args.study} ({study.model}): {len(rows)} cases, "
          f"{result.computed} computed now, {result.skipped} already stored, "
          f"{len(failed)} failed; {result.seconds:.1f} s")
    for failure in failed[:5]:
        print(f"  failed: {failure['message']}")
    for kind, path in written.items():
        print(f"  {kind:<8} {path}")
    return 0


def add_pulse_options(parser: argparse.ArgumentParser, required: bool) -> None:
    """Options for reading a measured pulse (CSV or ISO-MME)."""
    group = parser.add_argument_group("measured pulse")
    if required:
        group.add_argument("pulse", metavar="FILE",
                           help="CSV file, ISO-MME test (.mme file or its folder) or "
                                "NHTSA test (.EV5 file or its folder); either test may "
                                "also be a .zip")
    else:
        group.add_argument("--pulse", default=None, metavar="FILE",
                           help="invert a measured pulse (CSV, ISO-MME or NHTSA) instead; "
                                "--mass and --speed override the test's own values")
    group.add_argument("--time-unit", choices=("s", "ms"), default=None,
                       help="unit of the CSV time column, if its header does not say")
    group.add_argument("--accel-unit", choices=("g", "m/s2"), default=None,
                       help="unit of the CSV acceleration column, if its header does not say")
    group.add_argument("--time-column", default="0", metavar="NAME|N",
                       help="CSV column of time, by header name or 0-based number "
                            "(default 0, the first)")
    group.add_argument("--accel-column", default="1", metavar="NAME|N",
                       help="CSV column of acceleration, by header name or 0-based number "
                            "(default 1, the second)")
    group.add_argument("--channel", default=None, metavar="CODE",
                       help="ISO-MME channel code (or part of it), or NHTSA curve number "
                            "(default: the vehicle's X acceleration, at the CG first)")
    group.add_argument("--cfc", choices=("none", "60", "180", "600", "1000"), default="none",
                       help="SAE J211 filter to apply to the whole record first (default "
                            "none); refused on a channel whose code says it is filtered")
    group.add_argument("--refilter", action="store_true",
                       help="filter with --cfc even a channel already filtered (off by "
                            "default)")
    group.add_argument("--flip-sign", action="store_true",
                       help="the file has deceleration positive; this tool expects "
                            "forward-positive acceleration (a frontal pulse negative)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``crashfmu`` and its subcommands."""
    parser = _Parser(
        prog="crashfmu",
        description="Spring-mass frontal crash pulse: closed-form inversion and FMU.")
    parser.add_argument("--version", action="version", version=f"crashfmu {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    invert = sub.add_parser("invert", help="crash course from mass, speed, crush and "
                                           "restitution (the paper's closed form)")
    add_parameter_options(invert)
    invert.add_argument("--json", action="store_true", help="print JSON instead of a table")
    invert.add_argument("--plot", metavar="FILE.png", default=None,
                        help="write acceleration, velocity and crush over time")
    invert.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                        help=_VELOCITY_UNIT_HELP)
    add_pulse_options(invert, required=False)
    invert.set_defaults(run=_invert)

    metrics = sub.add_parser("metrics", help="pulse metrics of a measured record: delta-V, "
                                             "t_m, crush, ESW, TESW, 3 ms clip, OLC")
    add_pulse_options(metrics, required=True)
    metrics.add_argument("--speed", default=None, metavar="SPEED",
                         help="impact speed [m/s, km/h or mph]; default: the test's own "
                              "(ISO-MME Velocity test object 1), if it states one")
    metrics.add_argument("--clip", choices=("cumulative", "continuous"),
                         default="cumulative",
                         help="3 ms clip definition (default cumulative)")
    metrics.add_argument("--json", action="store_true", help="print JSON")
    metrics.set_defaults(run=_metrics)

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
                         help=_VELOCITY_UNIT_HELP)
    compare.set_defaults(run=_compare)

    demo = sub.add_parser("demo", help="the paper's examples end to end: build, run through "
                                       "fmpy, compare, report (the main job)")
    demo.add_argument("--out", default="out/demo", metavar="DIR",
                      help="folder for the report, figures, CSV and JSON (default out/demo)")
    demo.add_argument("--velocity-unit", choices=("m/s", "km/h"), default="m/s",
                      help=_VELOCITY_UNIT_HELP)
    demo.set_defaults(run=_demo)

    build = sub.add_parser("build", help="build the project's FMUs (CrashPulse, Occupant, "
                                         "Belt) and its systems (.ssp)")
    build.add_argument("--out", default="build", metavar="DIR",
                       help="folder to write the .fmu and .ssp files into (default: ./build)")
    build.add_argument("--backend", choices=("python", "c"), default="python",
                       help="python: pythonfmu, for Python hosts (fmpy, libcosimpy); c: "
                            "native builds compiled with the system's C compiler, for any "
                            "FMI host (default python)")
    build.set_defaults(run=_build)

    system = sub.add_parser("system", help="run a coupled system (.ssp): vehicle, belt and "
                                           "occupant; metrics, CSV and a figure")
    system.add_argument("ssp", metavar="FILE.ssp",
                        help="an SSP 1.0 system, e.g. build/BeltedOccupantTwoWay.ssp")
    system.add_argument("--set", action="append", metavar="COMPONENT.PARAM=VALUE",
                        help="change a bound parameter (repeatable), e.g. belt.slack=30mm")
    system.add_argument("--step", default=None, metavar="TIME",
                        help="communication step [s or ms]; default the system's (0.1 ms)")
    system.add_argument("--stop", default=None, metavar="TIME",
                        help="end of the run [s or ms]; default the system's (150 ms)")
    system.add_argument("--engine", choices=("libcosim", "fmpy"), default="libcosim",
                        help="libcosim (applies the .ssp's bindings itself) or the project's "
                             "master on fmpy (default libcosim)")
    system.add_argument("--scheme", choices=("jacobi", "resolved"), default=None,
                        help="coupling: jacobi (every engine's) or resolved (the belt sees "
                             "the new motion; --engine fmpy only); default jacobi")
    system.add_argument("--json", action="store_true", help="print the metrics as JSON")
    system.add_argument("--out", default="out/system", metavar="DIR",
                        help="folder for the CSV, JSON and figure (default out/system)")
    system.set_defaults(run=_system)

    sweep = sub.add_parser("sweep", help="a pulse study (TOML): a parameter grid or design "
                                         "on Dask, stored so that it resumes")
    sweep.add_argument("study", metavar="STUDY.toml", help="the study file (see studies/)")
    sweep.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the local Dask cluster (default: the "
                            "number of cores)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing Dask cluster's scheduler, e.g. tcp://host:8786 "
                            "(default: start a local cluster)")
    sweep.add_argument("--out", default=None, metavar="DIR",
                       help="folder for the results (default out/sweep/STUDY); a rerun "
                            "with the same study resumes there")
    sweep.add_argument("--plot", action="store_true",
                       help="a figure per metric over the varied parameters")
    sweep.add_argument("--csv", action="store_true", help="also write results.csv")
    sweep.add_argument("--json", action="store_true",
                       help="print a summary as JSON (and no progress bar)")
    sweep.set_defaults(run=_sweep)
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


if __name__ == "__main__":
    sys.exit(main())
