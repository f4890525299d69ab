"""``crashfmu system``: a coupled system (.ssp) run and its restraint metrics."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..registry import MODELS
from .common import fmt, output_folder, quantity

__all__ = ["add_parsers"]


def _assignment(text: str, models: dict[str, str]) -> tuple[str, float]:
    """COMPONENT.PARAM=VALUE from --set, checked against the component's parameter table
    (``models``: component -> registered model); the value may carry its unit, of the kind
    the parameter's unit measures."""
    from ..model.spec import check_parameter, close_match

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
    from ..systems.run import metrics_payload, run_system, write_system_run
    from ..systems.ssp import read_ssp

    system = read_ssp(args.ssp)  # a file that is no .ssp is refused before anything runs
    overrides = dict(_assignment(text, system.components) for text in args.set or [])
    step = quantity(args.step, "time", "step") if args.step is not None else None
    stop = quantity(args.stop, "time", "stop") if args.stop is not None else None
    out = output_folder(args.out, "--out")
    run = run_system(args.ssp, engine=args.engine, scheme=args.scheme, step=step, stop=stop,
                     overrides=overrides, hold_stiffness=args.hold_stiffness)
    paths = write_system_run(run, out, figure=not args.json)  # --json: numbers only
    if args.json:
        print(json.dumps(metrics_payload(run), indent=2))
        return 0
    print(f"crashfmu system: {run.system.name} ({run.system.description}); {run.engine}, "
          f"{run.scheme} coupling, step {run.step * 1e3:g} ms")
    for note in run.notes:
        print(f"  note: {note}")
    from ..systems.metrics import SYSTEM_METRICS

    width = max(len(n) for n in SYSTEM_METRICS)
    for name, (unit, meaning) in SYSTEM_METRICS.items():
        value = run.metrics[name]
        shown = "not in run" if value is None else fmt(value)
        print(f"  {name:<{width}}  {shown:>12}  {unit:<3} {meaning}")
    for kind, path in paths.items():
        print(f"  {kind:<4} {path}")
    return 0


def add_parsers(sub: Any) -> None:
    """The ``system`` subcommand."""
    system = sub.add_parser("system", help="run a coupled system (.ssp): vehicle, belt, "
                                           "airbag and occupant; metrics, CSV and a figure")
    system.add_argument("ssp", metavar="FILE.ssp",
                        help="an SSP 1.0 system, e.g. build/BeltedOccupantTwoWay.ssp")
    system.add_argument("--set", action="append", metavar="COMPONENT.PARAM=VALUE",
                        help="change a bound parameter (repeatable), e.g. belt.slack=30mm")
    system.add_argument("--step", default=None, metavar="TIME",
                        help="communication step [s or ms]; default the system's (0.1 ms)")
    system.add_argument("--stop", default=None, metavar="TIME",
                        help="end of the run [s or ms]; default the system's (150 ms)")
    system.add_argument("--engine", choices=("libcosim", "fmpy", "native"), default=None,
                        help="libcosim (applies the .ssp's bindings itself), the project's "
                             "master on fmpy, or the same master in C (native builds only); "
                             "default native where every FMU is a native build and a C "
                             "compiler is found, else libcosim")
    system.add_argument("--scheme", choices=("jacobi", "resolved"), default=None,
                        help="coupling: jacobi (every engine's) or resolved (the belt sees "
                             "the new motion; the project's master only: --engine fmpy or "
                             "native); default jacobi")
    system.add_argument("--hold-stiffness", action="store_true",
                        help="a changed vehicle speed or mass keeps the bound structure's "
                             "stiffness (x_max = v sqrt(m / k), the paper's Eq 5) instead "
                             "of its x_max")
    system.add_argument("--json", action="store_true",
                        help="print the metrics as JSON (and write no figure)")
    system.add_argument("--out", default="out/system", metavar="DIR",
                        help="folder for the CSV, JSON and figure (default out/system)")
    system.set_defaults(run=_system)
