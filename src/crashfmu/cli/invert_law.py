"""``crashfmu invert --pulse FILE --law paper|bilinear|table``: a vehicle law fitted to a
measured record (crashfmu.pulse.laws), its parameters and its R^2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .common import fmt
from .pulse import measured_label, pulse_mass, read_pulse_args

__all__ = ["LAW_HELP", "invert_law"]

LAW_HELP = ("with --pulse: fit this vehicle law to the record from first contact to "
            "separation and print its parameters and R^2 (paper: the least-squares "
            "spring-mass model; bilinear: two loading stiffnesses and a knee; table: the "
            "record's own loading curve; docs/pulse.md)")


def invert_law(args: argparse.Namespace) -> int:
    """Fit ``args.law`` to the pulse ``args.pulse``; print it (or JSON) and draw it."""
    from ..pulse.laws import fit_law, parameters_payload

    pulse, v0, v0_source, note = read_pulse_args(args)
    mass, mass_source = pulse_mass(args, pulse, "stiffnesses and forces")
    fit = fit_law(pulse.time, pulse.acceleration, mass, v0, args.law)
    impact = fit.impact
    if args.json:
        print(json.dumps({
            "source": pulse.source, "channel": pulse.channel, "filter": note,
            "mass": {"value": mass, "unit": "kg", "source": mass_source},
            "v0": {"value": v0, "unit": "m/s", "source": v0_source},
            "fit": {"law": args.law, "parameters": parameters_payload(fit), "r2": fit.r2,
                    "t_max": {"value": impact.t_max, "unit": "s"},
                    "t_end": {"value": impact.t_end, "unit": "s"},
                    "x_peak": {"value": impact.x_peak, "unit": "m"},
                    "crush_at_separation": {"value": impact.crush_at_separation,
                                            "unit": "m"},
                    "v_rebound": {"value": impact.v_rebound, "unit": "m/s"}},
        }, indent=2))
    else:
        print(f"crashfmu invert --pulse --law {args.law}: {pulse.source} "
              f"[{pulse.channel}]; filter: {note}")
        print(f"  mass {mass:g} kg from {mass_source}; v0 {v0:.5g} m/s "
              f"({v0 * 3.6:.5g} km/h) from {v0_source}")
        width = max(len(n) for n in fit.parameters)
        for name, (value, unit, meaning) in fit.parameters.items():
            print(f"  {name:<{width}}  {fmt(value):>12}  {unit:<4} {meaning}")
        print(f"  t_m {impact.t_max * 1e3:.4g} ms, t_end {impact.t_end * 1e3:.4g} ms, "
              f"peak crush {impact.x_peak * 1e3:.4g} mm, crush at separation "
              f"{impact.crush_at_separation * 1e3:.4g} mm, rebound "
              f"{impact.v_rebound:.4g} m/s")
        print(f"  R^2 (Eq 10), record vs law: acceleration "
              f"{fit.r2['acceleration'] * 100:.2f} %, velocity "
              f"{fit.r2['velocity'] * 100:.4f} %, displacement "
              f"{fit.r2['displacement'] * 100:.4f} %")
    if args.plot:
        from ..figures import crash_figure
        from ..verify.harness import as_records

        series: dict[str, Any] = {
            measured_label(note): as_records(fit.time, **fit.measured),
            f"{args.law} law": as_records(fit.time, a=fit.model["a"], v=fit.model["v"],
                                          x=fit.model["x"])}
        names = " + ".join(Path(part).name for part in pulse.source.split(" + "))
        r2 = fit.r2
        path = crash_figure(
            series, args.plot, signals=("a", "v", "x"),
            title=f"The {args.law} law fitted to {names}, {mass:g} kg",
            markers={"t_m": impact.t_max, "t_end": impact.t_end},
            velocity_unit=args.velocity_unit,
            note=(f"R² acceleration {r2['acceleration'] * 100:.1f} %, velocity "
                  f"{r2['velocity'] * 100:.2f} %, displacement "
                  f"{r2['displacement'] * 100:.2f} %"))
        print(f"  figure written to {path}", file=sys.stderr if args.json else sys.stdout)
    return 0
