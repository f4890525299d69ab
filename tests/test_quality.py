"""The strict tool configuration of pyproject.toml holds: ruff and mypy find nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("tool", [
    pytest.param(["ruff", "check", "."], id="ruff"),  # 0.7-1.6 s: the fast tier keeps it
    # Strict mypy over the package and the tests takes 40 s from a fresh clone (125 s on a
    # loaded machine; 5 s with its cache warm): the slow tier, as CONTRIBUTING says.
    pytest.param(["mypy"], id="mypy", marks=pytest.mark.slow),
])
def test_tool_finds_nothing(tool: list[str]) -> None:
    done = subprocess.run([sys.executable, "-m", *tool], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_wheel_carries_the_licence_and_the_fmu_sources(tmp_path: Path) -> None:
    # What `pip install .` gives a user: the package, the FMU sources it builds from,
    # and the licence. Built offline with the hatchling the test extras install.
    import zipfile

    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                           "--no-build-isolation", "-q", "-w", str(tmp_path), str(ROOT)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    (wheel,) = tmp_path.glob("crashfmu-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "crashfmu/_fmu_src/crashpulse/crashpulse_slave.py" in names
    assert "crashfmu/_fmu_src/slavekit/crashfmu_slavekit.py" in names
    assert "crashfmu/_system_models/belt/belt_slave.py" in names
    assert "crashfmu/_system_models/systems/BeltedOccupantTwoWay.toml" in names
    assert "crashfmu/cli/__init__.py" in names
    assert "crashfmu/_c/runloop.c" in names  # the C run loop, compiled on first use
