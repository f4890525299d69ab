"""Shared fixtures: the project's FMUs, built once per test session into a temporary folder.

And the markers of what a test needs beyond the project's environment (registered in
pyproject.toml): a test carries ``@pytest.mark.needs_wine`` (or another of ``NEEDS``) and
the hook below skips it, saying what is missing and how to get it, where that is not here.
A test file carries no skipif of its own for these (tests/test_layout.py checks that).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from crashfmu.fmu.native import WINDOWS_COMPILER
from crashfmu.project import build_all

#: The real crash test the tests read, kept beside the clone (a user's clone has none).
NHTSA_10146 = Path(__file__).resolve().parents[2] / "shared" / "data" / "nhtsa" / "10146"
#: NHTSA tests 7504 and 7751 as CSV files, beside the clone likewise.
CRASH_SIM = Path(__file__).resolve().parents[2] / "shared" / "data" / "crash-sim"
WINDOWS_OBJDUMP = "x86_64-w64-mingw32-objdump"
#: NHTSA tests 7504 and 7751 as CSVs (units only as header suffixes), beside the clone.
CRASH_SIM = Path(__file__).resolve().parents[2] / "shared" / "data" / "crash-sim"


def _nhtsa_missing() -> str | None:
    if (NHTSA_10146 / "v10146.EV5").is_file():
        return None
    return (f"NHTSA test 10146 is not at {NHTSA_10146} (the shared data folder beside the "
            f"clone); these tests read the real test from there")


def _crash_sim_missing() -> str | None:
    absent = [name for name in ("nhtsa7504_curve94.csv", "nhtsa7751_curve94.csv")
              if not (CRASH_SIM / name).is_file()]
    if not absent:
        return None
    return (f"{', '.join(absent)} not in {CRASH_SIM} (the shared data folder beside the "
            f"clone); these tests read NHTSA tests 7504 and 7751 from there")


def _program_missing(programs: tuple[str, ...], how: str) -> Callable[[], str | None]:
    def missing() -> str | None:
        absent = [p for p in programs if shutil.which(p) is None]
        return None if not absent else f"no {' or '.join(absent)} on PATH: {how}"
    return missing


def _wine_missing() -> str | None:
    if shutil.which("wine") or shutil.which("wine64"):
        return None
    return "no wine to run win64 programs: apt-get install wine64 wine"


def _mingw_missing() -> str | None:
    compiler = os.environ.get("CROSS_CC_WIN64", WINDOWS_COMPILER)
    absent = [p for p in (compiler, WINDOWS_OBJDUMP) if shutil.which(p) is None]
    if not absent:
        return None
    return (f"no {' or '.join(absent)} (the mingw-w64 cross compiler, so the native builds "
            f"carry no win64 binary): apt-get install gcc-mingw-w64-x86-64")


def _pyisomme_missing() -> str | None:
    if os.environ.get("CRASHFMU_PYISOMME"):
        return None  # a name that is not a Python fails in test_pyisomme.py, not skips
    return ("CRASHFMU_PYISOMME is not set: run the tests with ./dev.sh test, which makes "
            "pyisomme's environment (.venv-pyisomme) and names its Python there")


def _proc_fd_missing() -> str | None:
    if Path("/proc/self/fd").is_dir():
        return None
    return "no /proc/self/fd (Linux's list of the files a process holds open)"


#: Each marker, and what says why a test that carries it cannot run here (None: it can).
NEEDS: dict[str, Callable[[], str | None]] = {
    "needs_nhtsa": _nhtsa_missing,
    "needs_crash_sim": _crash_sim_missing,
    "needs_wine": _wine_missing,
    "needs_mingw": _mingw_missing,
    "needs_cmake": _program_missing(("cmake",), "fmpy's source build needs it "
                                                "(apt-get install cmake)"),
    "needs_valgrind": _program_missing(("valgrind",), "apt-get install valgrind"),
    "needs_pyisomme": _pyisomme_missing,
    "needs_proc_fd": _proc_fd_missing,
}


def missing(marker: str) -> str | None:
    """Why a test marked ``marker`` cannot run here, or None when it can."""
    return NEEDS[marker]()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip each test whose ``needs_*`` markers are not all met, with every reason."""
    verdicts: dict[str, str | None] = {}
    for item in items:
        reasons: list[str] = []
        for marker in NEEDS:
            if item.get_closest_marker(marker) is not None:
                if marker not in verdicts:
                    verdicts[marker] = missing(marker)
                why = verdicts[marker]
                if why is not None:
                    reasons.append(why)
        if reasons:
            item.add_marker(pytest.mark.skip(reason="; ".join(reasons)))


@pytest.fixture(scope="session")
def wine_env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The environment of a wine prefix of the session's own, made once and quiet: every
    win64 run of the session shares it. A prefix made by the first program run in it
    (wineboot, as wine does on its own) failed once under load, with exit status 1 and
    nothing said; made here, before any test's program, a failure says what wine said."""
    import subprocess

    wine = shutil.which("wine") or shutil.which("wine64")
    assert wine is not None  # (the tests that ask for it carry needs_wine)
    env = {"PATH": os.defpath, "HOME": str(tmp_path_factory.mktemp("home")),
           "WINEPREFIX": str(tmp_path_factory.mktemp("wine")), "WINEDEBUG": "-all"}
    made = subprocess.run([wine, "wineboot", "--init"], env=env, capture_output=True,
                          text=True, check=False, timeout=600)
    assert made.returncode == 0, f"wineboot --init: exit {made.returncode}: {made.stderr}"
    server = shutil.which("wineserver")
    if server is not None:  # wait until the prefix is written and its server has ended
        subprocess.run([server, "--wait"], env=env, capture_output=True, check=False,
                       timeout=600)
    return env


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
