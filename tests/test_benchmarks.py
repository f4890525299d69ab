"""Every benchmark runs: each at a tiny size (its ``--smoke``), as ``./dev.sh bench`` runs it.

The figures of a smoke run mean nothing (one round, a few cases); what is checked is that
each script runs to its end on this checkout, so that ``./dev.sh bench`` is not found
broken when someone needs its figures.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if p.name != "run_all.py")
#: What each prints last (in its last three lines): seen, the script ran to its end.
LAST = {
    "build_time.py": "--backend native, cached",
    "closed_form.py": "x numpy.sin",
    "fast_runs.py": "crashfmu system BeltedOccupantTwoWay.ssp --json:",
    "five_thirty.py": "ratio:",
    "law_fits.py": "law fits:",
    "fmu_step.py": "pythonfmu build",
    "optimize.py": "crashfmu optimize, 3 parameters, native system, 2 workers",
    "sled_study.py": "cases/s (goal >= 300)",
    "sweep.py": "crashfmu sweep, 1e8 cases, no --max-cases: refused",
    "system_step.py": "stiffer (200 kN/m), no limiter",
}


def test_every_benchmark_has_a_smoke_run_and_is_listed() -> None:
    assert sorted(LAST) == BENCHMARKS
    for name in GIVEN_FMUS:
        assert "--fmus" in (ROOT / "benchmarks" / name).read_text(encoding="utf-8"), name
    listed = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    for name in BENCHMARKS:
        assert f"`benchmarks/{name}`" in listed, name
        assert "--smoke" in (ROOT / "benchmarks" / name).read_text(encoding="utf-8"), name


#: The benchmarks that take the project's FMUs already built (``--fmus DIR``), and the
#: session's folder of them they are given: built once for the whole suite (tests/conftest.py),
#: not again by each benchmark. build_time.py and fmu_step.py build what they measure.
GIVEN_FMUS = {"sweep.py": "fmu_dir", "system_step.py": "fmu_dir", "fast_runs.py": "native_dir",
              "optimize.py": "native_dir",
              "sled_study.py": "native_dir"}


@pytest.mark.slow
@pytest.mark.parametrize("name", BENCHMARKS)
def test_a_benchmark_runs_at_a_tiny_size(name: str, tmp_path: Path,
                                          request: pytest.FixtureRequest) -> None:
    given = ([] if name not in GIVEN_FMUS else
             ["--fmus", str(request.getfixturevalue(GIVEN_FMUS[name]))])
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), "--smoke", *given],
                          cwd=tmp_path, capture_output=True, text=True, timeout=900,
                          check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert LAST[name] in "\n".join(done.stdout.strip().splitlines()[-3:]), done.stdout[-1000:]
