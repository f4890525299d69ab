"""The speed goal of crashfmu optimize (issue 33): a 3-parameter restraint optimisation of
a native system finishes in under 60 s on 2 workers.

The shipped example (studies/optimize_belt_airbag.toml: the belt's load limit, the
airbag's fire time and the belt's slack of the two-way belt-and-airbag system, the
occupant's peak deceleration under a 0.45 m excursion bound) is run by
``crashfmu optimize`` in a fresh process, start to exit, on a LocalCluster of 2 workers,
the native FMUs built before the clock starts (as a rerun finds them); then again on the
same --out, where every evaluation is stored (the resume: read, not run).

    .venv/bin/python benchmarks/optimize.py [--smoke] [--fmus DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "optimize_belt_airbag.toml"
GOAL_S = 60.0


def _run(study: Path, out: Path) -> tuple[float, dict[str, object]]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "optimize", str(study),
                           "--workers", "2", "--out", str(out), "--json"],
                          capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"crashfmu optimize failed ({done.returncode}): {done.stderr[-2000:]}")
    return seconds, json.loads(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true",
                        help="a budget of 60 evaluations: checks that it runs; figures "
                             "mean nothing")
    parser.add_argument("--fmus", type=Path, metavar="DIR",
                        help="a folder of the project's native builds already made "
                             "(crashfmu build --backend native): used, not built again")
    args = parser.parse_args()
    from crashfmu.project import build_all, ensure_fmus

    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        study = STUDY
        if args.smoke:
            study = folder / STUDY.name
            study.write_text(STUDY.read_text().replace("budget = 1500", "budget = 60"))
        built = args.fmus
        if built is None:
            built = folder / "built"
            build_all(built, backend="native")
        out = folder / "out"
        shutil.copytree(built, out / "fmus-native",
                        ignore=lambda _, names: [n for n in names
                                                 if not n.endswith((".fmu", ".ssp"))])
        ensure_fmus(out / "fmus-native", backend="native")  # up to date: nothing built
        load = os.getloadavg()[0]
        seconds, summary = _run(study, out)
        again, resumed = _run(study, out)
        best = summary["best"]
        assert isinstance(best, dict)
        params = ", ".join(f"{n} = {p['value']:.4g} {p['unit']}"
                           for n, p in best["parameters"].items()
                           if n in ("belt.load_limit", "airbag.fire_time", "belt.slack"))
        metrics = best["metrics"]
        print(f"{STUDY.name}: {summary['evaluations']} evaluations "
              f"({summary['computed']} computed), best occupant peak "
              f"{metrics['occupant_peak_deceleration']['value']:.4g} g at excursion "
              f"{metrics['occupant_excursion']['value']:.4g} m: {params}")
        print(f"  the same again (every evaluation stored): {again:.2f} s, "
              f"{resumed['computed']} computed [load average {load:.1f} on "
              f"{os.cpu_count()} cores]")
        print(f"crashfmu optimize, 3 parameters, native system, 2 workers, start to exit: "
              f"{seconds:.1f} s (goal < {GOAL_S:.0f} s), "
              f"{'met' if seconds < GOAL_S else 'NOT met'}")


if __name__ == "__main__":
    main()
