"""Shared fixtures: the project's FMUs, built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from crashfmu.project import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every FMU the project builds (built by the real build, not a copy)."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def crashpulse(fmu_dir: Path) -> Path:
    """Path of the freshly built CrashPulse.fmu."""
    return fmu_dir / "CrashPulse.fmu"


@pytest.fixture(scope="session")
def crashpulse_dir(crashpulse: Path, tmp_path_factory: pytest.TempPathFactory
                   ) -> tuple[Path, Path]:
    """CrashPulse.fmu and one extracted copy, shared by many short-lived instances."""
    from fmpy import extract

    return crashpulse, Path(extract(str(crashpulse), str(tmp_path_factory.mktemp("unz"))))


@pytest.fixture(scope="session")
def native_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every FMU and system as native C builds (the real build, the system's compiler)."""
    out = tmp_path_factory.mktemp("native")
    build_all(out, backend="native")
    return out


@pytest.fixture(scope="session")
def native_crashpulse(native_dir: Path) -> Path:
    """CrashPulse.fmu as a native C build."""
    return native_dir / "CrashPulse.fmu"


@pytest.fixture(scope="session", params=["python", "native"])
def any_fmu_dir(request: pytest.FixtureRequest) -> Path:
    """The folder of FMUs and systems of each backend in turn."""
    return Path(request.getfixturevalue("fmu_dir" if request.param == "python"
                                        else "native_dir"))


@pytest.fixture(scope="session", params=["python", "native"])
def any_crashpulse(request: pytest.FixtureRequest) -> Path:
    """CrashPulse.fmu from each backend in turn: the tests of its physics run on both."""
    name = "crashpulse" if request.param == "python" else "native_crashpulse"
    return Path(request.getfixturevalue(name))
