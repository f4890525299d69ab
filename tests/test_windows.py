"""The win64 binaries of the native FMUs, run in a Windows C host under wine.

The host is tests/c_host/fmi2_host.c built for Windows with Debian's mingw-w64 cross
compiler (LoadLibrary, the FMI 2.0 calling sequence, CSV out); wine runs it. Each FMU's
run is checked against its closed form and against the same run of its Linux binary in
the same host built for Linux. Without the cross compiler or wine (``.ci/run`` installs
both) these tests skip and say which is missing.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import zipfile
from collections.abc import Callable
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from crashfmu import CrashParameters, Inversion
from crashfmu.fmu.native import WINDOWS_COMPILER, find_compiler, fmi2_headers

HERE = Path(__file__).parent
WINE = shutil.which("wine") or shutil.which("wine64")

pytestmark = [
    pytest.mark.slow,  # wine starts in seconds, and makes its prefix once (~10 s)
    pytest.mark.needs_mingw,
    pytest.mark.needs_wine,
]


@pytest.fixture(scope="session")
def hosts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The C host built for Linux and for Windows, from the same file."""
    folder = tmp_path_factory.mktemp("hosts")
    source, headers = HERE / "c_host" / "fmi2_host.c", fmi2_headers()
    built = {"linux64": folder / "fmi2_host", "win64": folder / "fmi2_host.exe"}
    subprocess.run([find_compiler(), "-std=c99", "-O2", "-I", str(headers), str(source),
                    "-ldl", "-o", str(built["linux64"])], check=True, capture_output=True)
    # mingw's own printf and strtod (not msvcrt's), statically linked: the .exe needs
    # nothing from the Windows side but its system DLLs.
    subprocess.run([WINDOWS_COMPILER, "-std=c99", "-O2", "-D__USE_MINGW_ANSI_STDIO=1", "-I",
                    str(headers), str(source), "-static", "-o", str(built["win64"])],
                   check=True, capture_output=True)
    return built


def _run(command: list[str], out: Path, env: dict[str, str]) -> np.ndarray:
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    with out.open() as f:
        return np.array([[float(v) for v in row] for row in csv.reader(f)])


def _crashpulse(t: np.ndarray) -> np.ndarray:
    history = Inversion.from_parameters(CrashParameters(mass=1300.0, speed=15.0, x_max=0.55,
                                                        e=0.2)).history(t)
    return np.stack([history.x, history.v])


#: model: settings, outputs, what they must be at the host's times, and the scale of each
#: output for the closed-form check.
CASES: dict[str, tuple[dict[str, float], tuple[str, ...],
                       Callable[[np.ndarray], np.ndarray], tuple[float, ...]]] = {
    "CrashPulse": ({"mass": 1300.0, "speed": 15.0, "x_max": 0.55, "e": 0.2}, ("x", "v"),
                   _crashpulse, (0.55, 15.0)),
    # m x'' = -F_belt from x = 0, v = 12.5 m/s: a parabola.
    "Occupant": ({"mass": 80.0, "speed": 12.5, "F_belt": 2000.0}, ("x", "v"),
                 lambda t: np.stack([12.5 * t - 12.5 * t * t, 12.5 - 25.0 * t]),
                 (1.0, 12.5)),
    # Held at 0.1 m of excursion: k (d - slack) until the pretensioner fires.
    "Belt": ({"x_occupant": 0.1, "slack": 0.03, "stiffness": 1e5, "pretension": 0.02,
              "fire_time": 0.00505}, ("F", "excursion"),
             lambda t: np.stack([np.where(t < 0.00505, 7000.0, 9000.0),
                                 np.full_like(t, 0.1)]), (9000.0, 0.1)),
}


@pytest.mark.parametrize("model", list(CASES))
def test_the_win64_binary_runs_under_wine_like_the_linux_one(
        native_dir: Path, hosts: dict[str, Path], wine_env: dict[str, str], tmp_path: Path,
        model: str) -> None:
    folder = tmp_path / model
    with zipfile.ZipFile(native_dir / f"{model}.fmu") as archive:
        archive.extractall(folder)
    root = ET.parse(folder / "modelDescription.xml").getroot()
    refs = {v.get("name", ""): v.get("valueReference", "") for v in root.iter("ScalarVariable")}
    settings, outputs, expected, scales = CASES[model]
    args = [root.get("guid", ""), "1e-4", "1200"]
    tail = [",".join(refs[o] for o in outputs), "",
            *(f"{refs[k]}={v!r}" for k, v in settings.items())]
    dll = folder / "binaries" / "win64" / f"{model}.dll"
    assert dll.is_file(), "the native build made no win64 binary"
    windows = _run([str(WINE), str(hosts["win64"]), f"Z:{dll}", *args, f"Z:{tmp_path}/w.csv",
                    *tail], tmp_path / "w.csv", wine_env)
    linux = _run([str(hosts["linux64"]), str(folder / "binaries" / "linux64" / f"{model}.so"),
                  *args, str(tmp_path / "l.csv"), *tail], tmp_path / "l.csv",
                 {"PATH": os.defpath})
    assert windows.shape == linux.shape == (1200, 1 + len(outputs))
    # The same C on two platforms' libm (glibc, and mingw's msvcrt): 1e-12 of each
    # output's scale (seen: bit-identical, all three models).
    for i, scale in enumerate(scales, start=1):
        assert np.max(np.abs(windows[:, i] - linux[:, i])) / scale < 1e-12, outputs[i - 1]
    # And the closed form: the exact stepper to rounding (1e-9 of scale, as test_native;
    # the belt's law and the parabola are exact to 1e-12).
    tolerance = 1e-9 if model == "CrashPulse" else 1e-12
    want = expected(windows[:, 0])
    for i, scale in enumerate(scales, start=1):
        gap = np.max(np.abs(windows[:, i] - want[i - 1])) / scale
        assert gap < tolerance, (outputs[i - 1], gap)
    assert math.isclose(windows[-1, 0], 0.12, rel_tol=1e-12)


def test_a_model_that_reads_its_resources_runs_under_wine_like_the_linux_one(
        native_dir: Path, hosts: dict[str, Path], wine_env: dict[str, str],
        tmp_path: Path) -> None:
    # MeasuredPulse reads its record from resources/, whose URI the host gives from the
    # library's path. Under wine that path has a drive (Z:/...): the host wrote it as
    # file://Z:/..., which is no file URI, and the FMU refused to start; it is
    # file:///Z:/... now (tests/c_host/fmi2_host_kit.h, both C hosts). The two platforms
    # then drive the vehicle by the same record.
    folder = tmp_path / "MeasuredPulse"
    with zipfile.ZipFile(native_dir / "MeasuredPulse.fmu") as archive:
        archive.extractall(folder)
    assert any((folder / "resources").iterdir())  # (the record it reads)
    root = ET.parse(folder / "modelDescription.xml").getroot()
    refs = {v.get("name", ""): v.get("valueReference", "") for v in root.iter("ScalarVariable")}
    args = [root.get("guid", ""), "1e-4", "1200"]
    tail = [",".join(refs[o] for o in ("x", "v", "a")), ""]
    dll = folder / "binaries" / "win64" / "MeasuredPulse.dll"
    windows = _run([str(WINE), str(hosts["win64"]), f"Z:{dll}", *args, f"Z:{tmp_path}/w.csv",
                    *tail], tmp_path / "w.csv", wine_env)
    linux = _run([str(hosts["linux64"]), str(folder / "binaries" / "linux64" /
                                             "MeasuredPulse.so"),
                  *args, str(tmp_path / "l.csv"), *tail], tmp_path / "l.csv",
                 {"PATH": os.defpath})
    assert windows.shape == linux.shape == (1200, 4)
    # The record moves the vehicle: 0.12 s into a crash it has slowed by metres a second.
    assert linux[-1, 2] < linux[0, 2] - 1.0
    # The same C and the same record on two platforms' libm: 1e-12 of each output's scale
    # (its largest value in the Linux run).
    for i, name in enumerate(("x", "v", "a"), start=1):
        scale = np.max(np.abs(linux[:, i]))
        assert np.max(np.abs(windows[:, i] - linux[:, i])) <= 1e-12 * scale, name
