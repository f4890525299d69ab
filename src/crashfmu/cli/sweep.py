"""``crashfmu sweep``: a pulse study on Dask."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..model.parameters import PARAMETERS
from .common import output_folder

__all__ = ["add_parsers"]


def _parameter_units(model: str) -> dict[str, str]:
    """The unit of each parameter a study of ``model`` can vary: CrashPulse's, or for one
    of the project's systems each component's, as ``component.parameter``."""
    if model.endswith(".ssp"):
        from ..registry import system_sources
        from ..systems.run import parameter_tables
        from ..systems.ssp import load_system_source

        for source in system_sources():
            system = load_system_source(source)
            if f"{system.name}.ssp" == Path(model).name:
                return {f"{c}.{n}": p.unit for c, table in parameter_tables(system).items()
                        for n, p in table.items()}
        return {}
    return {n: p.unit for n, p in PARAMETERS.items()}


def _sweep(args: argparse.Namespace) -> int:
    from ..studies.evaluate import metric_units
    from ..studies.runner import progress_bar, run_study
    from ..studies.study import load_study

    study = load_study(args.study)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: give 1 or more worker processes")
    out = output_folder(args.out or f"out/sweep/{Path(args.study).stem}", "--out")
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
        from ..figures import study_figure

        for metric in study.metrics:
            written[f"png {metric}"] = str(study_figure(
                rows, study.varied(), metric, units, out / f"{metric}.png",
                title=f"{Path(args.study).stem}: {metric} ({study.model})"))
    if args.json:
        print(json.dumps({"study": str(args.study), "backend": _build(study),
                          "cases": len(rows),
                          "computed": result.computed, "skipped": result.skipped,
                          "failed": len(failed), "seconds": result.seconds,
                          "units": {m: units.get(m, "") for m in study.metrics},
                          "files": written}, indent=2))
        return 0
    print(f"crashfmu sweep: {args.study} ({study.model}, {_build(study)}): {len(rows)} cases, "
          f"{result.computed} computed now, {result.skipped} already stored, "
          f"{len(failed)} failed; {result.seconds:.1f} s")
    for failure in failed[:5]:
        print(f"  failed: {failure['message']}")
    for kind, path in written.items():
        print(f"  {kind:<8} {path}")
    return 0


def _build(study: Any) -> str:
    """Which build the study ran (its ``backend``), as the summary says it."""
    if study.model == "closed-form":
        return "closed form"
    return {"native": "native build, C run loop", "python": "pythonfmu build, fmpy"}.get(
        study.backend, study.backend)


def add_parsers(sub: Any) -> None:
    """The ``sweep`` subcommand."""
    sweep = sub.add_parser("sweep", help="a pulse study (TOML): a parameter grid or design "
                                         "on Dask, stored so that it resumes",
                           epilog="The study file (its keys, models and metrics), resuming "
                                  "and the measured throughput: docs/studies.md; two studies "
                                  "ship in studies/ (crashfmu examples writes them out)")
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
