"""The package as a user installs it: the wheel, in a fresh virtual environment outside the
repository, with only what pyproject.toml declares.

The wheel's dependencies come from the package registry through pip as the machine has it
set up (on CI's fresh machine, the registry itself): a missing dependency fails here, as
it would for a user. Nothing of the checkout is on the path of the commands run here: they
run in a folder of their own, with the environment's own ``crashfmu``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(argv: list[str], cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, check=False)
    assert done.returncode == 0, f"{' '.join(argv)}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel built from this checkout installed into it."""
    where = tmp_path_factory.mktemp("wheel")
    # hatchling is in the test extra: the wheel builds without a download.
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
          "--no-build-isolation", "--wheel-dir", str(where / "dist"), str(ROOT)], cwd=where)
    wheel = next((where / "dist").glob("crashfmu-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for shipped in ("crashfmu/_studies/restitution_over_speed.toml",
                    "crashfmu/_examples/pulses/synthetic_56kmh.csv",
                    "crashfmu/_fmu_src/crashpulse/README.md",
                    # The models' laws, which the demo's monolithic model composes.
                    "crashfmu/_fmu_src/crashpulse/crashpulse_law.py",
                    "crashfmu/_system_models/belt/belt_law.py"):
        assert shipped in names, f"{shipped} is not in {wheel.name}"
    _run([sys.executable, "-m", "venv", str(where / "venv")], cwd=where)
    # --no-compile: pip byte-compiles nothing of the dependencies (scipy, matplotlib, dask,
    # pyarrow...), most of which no command here imports; what is imported is compiled then.
    # The install is the same otherwise: the same resolver, the same wheels, the same files.
    _run([str(where / "venv/bin/python"), "-m", "pip", "install", "--quiet", "--no-compile",
          "--disable-pip-version-check", str(wheel)], cwd=where)
    return where


def test_the_installed_package_is_the_wheel_not_the_checkout(installed: Path) -> None:
    done = _run([str(installed / "venv/bin/python"), "-c",
                 "import crashfmu; print(crashfmu.__file__)"], cwd=installed)
    assert Path(done.stdout.strip()).is_relative_to(installed / "venv")


def test_default_commands_run_from_the_wheel(installed: Path) -> None:
    # The base install (no extra): the FMUs, their builds, the closed form and the pulses.
    crashfmu = str(installed / "venv/bin/crashfmu")
    work = installed / "work"
    work.mkdir()
    built = _run([crashfmu, "build", "--out", "build"], cwd=work).stdout
    assert "BeltedOccupantTwoWay.ssp" in built
    # The README's studies and sample pulses, written out of the wheel.
    _run([crashfmu, "examples"], cwd=work)
    assert (work / "studies/restitution_over_speed.toml").is_file()
    metrics = _run([crashfmu, "metrics", "examples/pulses/synthetic_56kmh.csv",
                    "--speed", "56km/h", "--cfc", "60"], cwd=work).stdout
    assert "delta_v" in metrics
    fmpy = _run([crashfmu, "system", "build/BeltedOccupantTwoWay.ssp", "--engine", "fmpy"],
                cwd=work).stdout
    assert "occupant_peak_deceleration" in fmpy
    # The default engine (auto) on pythonfmu builds is libcosim where that extra is
    # installed; here it is not, so the master that needs none runs it, and says so.
    auto = _run([crashfmu, "system", "build/BeltedOccupantTwoWay.ssp"], cwd=work)
    assert "occupant_peak_deceleration" in auto.stdout
    assert "pip install 'crashfmu[libcosim]'" in auto.stdout + auto.stderr


#: Commands of an extra, and the extra each names when it is not installed.
NEEDS_AN_EXTRA = {
    ("sweep", "studies/restitution_over_speed.toml", "--workers", "1", "--out",
     "sweep"): "studies",
    ("demo", "--out", "demo"): "libcosim",
    ("fetch", "nhtsa", "10146", "--base-url", "http://127.0.0.1:9/"): "fetch",
}


def test_a_command_of_an_extra_that_is_not_installed_says_which(installed: Path) -> None:
    # Issue 28 §8, in a venv that has only the base wheel's requirements: one line naming
    # the extra to install, exit 1, no ImportError traceback, nothing begun.
    crashfmu = str(installed / "venv/bin/crashfmu")
    work = installed / "work"
    for argv, extra in NEEDS_AN_EXTRA.items():
        done = subprocess.run([crashfmu, *argv], cwd=work, capture_output=True, text=True,
                              timeout=300, check=False)
        assert done.returncode == 1, (argv, done.stdout, done.stderr)
        (line,) = done.stderr.splitlines()
        assert line.startswith(f"crashfmu {argv[0]}: "), line
        assert line.endswith(f"pip install 'crashfmu[{extra}]'"), line
    assert not (work / "sweep").exists()
    assert not (work / "demo").exists() or not list((work / "demo").iterdir())


def test_the_extras_bring_their_commands(installed: Path) -> None:
    # After pip install 'crashfmu[all]' (the same wheel, with every extra).
    wheel = next((installed / "dist").glob("crashfmu-*.whl"))
    _run([str(installed / "venv/bin/python"), "-m", "pip", "install", "--quiet",
          f"{wheel}[all]"], cwd=installed)
    crashfmu = str(installed / "venv/bin/crashfmu")
    work = installed / "work"
    system = _run([crashfmu, "system", "build/BeltedOccupantTwoWay.ssp"], cwd=work).stdout
    assert "libcosim, jacobi coupling" in system
    assert "occupant_peak_deceleration" in system
    sweep = _run([crashfmu, "sweep", "studies/restitution_over_speed.toml", "--workers",
                  "1", "--out", "sweep"], cwd=work).stdout
    assert "11 cases" in sweep
    assert "0 failed" in sweep
    demo = _run([crashfmu, "demo", "--out", "demo"], cwd=work)
    assert (work / "demo/report.md").is_file(), demo.stdout
    # Its coupled case ran the monolithic model, from the laws the wheel carries.
    assert "monolithic solve_ivp" in (work / "demo/report.md").read_text()
