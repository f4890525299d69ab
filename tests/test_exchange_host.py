"""The native FMUs' FMI 2.0 Model Exchange in a C host with no Python in it.

tests/c_host/fmi2_me_host.c instantiates an FMU as fmi2ModelExchange and integrates its
continuous states with explicit Euler, with event handling of its own (an indicator's
change of sign, a time event, a step event: Event Mode, fmi2NewDiscreteStates until no
new discrete states are needed, back to Continuous-Time Mode). It is built for Linux
(dlopen) and, from the same file, for Windows with Debian's mingw-w64 (LoadLibrary, run
under wine). Each run is held against fmpy's explicit Euler on the same FMU and step
(``simulate_fmu(fmi_type="ModelExchange", solver="Euler")``), and the Windows run against
the Linux one. Every registry model that declares continuous states is run, set as its
conformance script sets it for the pair probe (PAIR_SETTINGS), so a model that gains
Model Exchange is covered here without an edit.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from model_tables import load_tables, tables_file

from crashfmu import Inversion
from crashfmu.fmu.exchange import model_exchange_of
from crashfmu.fmu.native import WINDOWS_COMPILER, build_natives, find_compiler, fmi2_headers
from crashfmu.registry import MODELS

HERE = Path(__file__).parent
SOURCE = HERE / "c_host" / "fmi2_me_host.c"
WINE = shutil.which("wine") or shutil.which("wine64")
#: Every registry model with Model Exchange (its entry names continuous states).
EXCHANGE_MODELS = [name for name, entry in MODELS.items()
                   if model_exchange_of(entry) is not None]
#: The step [s]: 1e-4 s, the project's usual communication step.
STEP = 1e-4
#: How long each model runs [s]: a frontal crash and the occupant's ride down.
STOP = 0.15
#: CrashPulse's own check: the paper's vehicle at other numbers (1300 kg at 15 m/s,
#: 0.55 m, e 0.2): the turn at t_max, separation at t_end, then free flight.
CRASHPULSE = {"mass": 1300.0, "speed": 15.0, "x_max": 0.55, "e": 0.2}


def _settings(model: str) -> dict[str, float]:
    """What a model is set to: the values its conformance script gives the pair probe
    (PAIR_SETTINGS, tests/model_tables.py), read from its own folder."""
    settings: dict[str, float] = load_tables(tables_file(MODELS[model]), model).PAIR_SETTINGS
    return settings


# ------------------------------------------------------------------ the hosts and FMUs
def _compile(compiler: str, out: Path, *flags: str) -> Path:
    # -ffp-contract=off: x + dt dx as a multiply and an add, as numpy does it in fmpy's
    # Euler (a fused multiply-add would round once, not twice).
    subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    "-ffp-contract=off", "-I", str(fmi2_headers()), str(SOURCE), *flags,
                    "-o", str(out)], check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def linux_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Model Exchange host built for Linux with the system's compiler."""
    return _compile(find_compiler(), tmp_path_factory.mktemp("me_host") / "fmi2_me_host",
                    "-ldl", "-lm")


@pytest.fixture(scope="module")
def exchange_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each Model Exchange model's native FMI 2.0 FMU, built once, and unpacked."""
    out = tmp_path_factory.mktemp("me_fmus")
    built = build_natives(EXCHANGE_MODELS, out)
    folders = {}
    for name, fmu in zip(EXCHANGE_MODELS, built, strict=True):
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(out / name)
        folders[name] = out / name
    return folders


class _Run:
    """What the host is given for one model: the description's facts and the outputs."""

    def __init__(self, folder: Path, model: str,
                 settings: dict[str, float] | None = None) -> None:
        root = ET.parse(folder / "modelDescription.xml").getroot()
        self.guid = root.get("guid", "")
        self.indicators = root.get("numberOfEventIndicators", "0")
        variables = list(root.iter("ScalarVariable"))
        self.refs = {v.get("name", ""): v.get("valueReference", "") for v in variables}
        structure = root.find("ModelStructure/Derivatives")
        self.states = str(len(structure) if structure is not None else 0)
        outputs = [v for v in variables if v.get("causality") == "output"]
        self.reals = [v.get("name", "") for v in outputs if v.find("Real") is not None]
        self.integers = [v.get("name", "") for v in outputs if v.find("Integer") is not None]
        self.settings = _settings(model) if settings is None else settings
        self.stop = STOP

    def arguments(self, library: str, out: str, states: str | None = None) -> list[str]:
        return [library, self.guid, states or self.states, self.indicators, repr(STEP),
                repr(self.stop), out, ",".join(self.refs[n] for n in self.reals),
                ",".join(self.refs[n] for n in self.integers),
                *(f"{self.refs[k]}={v!r}" for k, v in self.settings.items())]


def _rows(out: Path) -> np.ndarray:
    with out.open() as f:
        return np.array([[float(v) for v in row] for row in csv.reader(f)])


def _host(command: list[str], env: dict[str, str] | None = None
          ) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, capture_output=True, text=True, check=False, timeout=300,
                          env=env or {"PATH": os.defpath})


def _linux(host: Path, folder: Path, model: str, tmp_path: Path,
           settings: dict[str, float] | None = None) -> tuple[_Run, np.ndarray, str]:
    run = _Run(folder, model, settings)
    out = tmp_path / f"{model}.csv"
    done = _host([str(host), *run.arguments(
        str(folder / "binaries" / "linux64" / f"{model}.so"), str(out))])
    assert done.returncode == 0, done.stderr[-2000:]
    return run, _rows(out), done.stdout


def _fmpy(folder: Path, run: _Run, record_events: bool) -> np.ndarray:
    """fmpy's explicit Euler on the same FMU and step (one step per output interval)."""
    result = fmpy.simulate_fmu(
        str(folder), fmi_type="ModelExchange", solver="Euler", step_size=STEP,
        output_interval=STEP, stop_time=run.stop, start_values=run.settings,
        output=run.reals + run.integers, record_events=record_events)
    return np.stack([result[n] for n in ("time", *run.reals, *run.integers)], axis=1)


# ------------------------------------------------------------------ Linux
@pytest.mark.parametrize("model", EXCHANGE_MODELS)
def test_the_c_host_gives_fmpys_euler_bit_for_bit(linux_host: Path,
                                                  exchange_fmus: dict[str, Path],
                                                  tmp_path: Path, model: str) -> None:
    run, rows, _ = _linux(linux_host, exchange_fmus[model], model, tmp_path)
    regular = np.delete(rows[rows[:, 1] == 0], 1, axis=1)  # the rows after each step
    fmpys = _fmpy(exchange_fmus[model], run, record_events=False)
    # The same grid (start + n h, as fmpy computes it), the same calls in the same order
    # and the same arithmetic (x + h der(x), a multiply and an add) on the same binary:
    # the same numbers to the last bit, no tolerance. A difference is a difference of
    # the loops (a missed or extra event, another step end), not of rounding.
    assert regular.shape == fmpys.shape == (round(run.stop / STEP) + 1,
                                            1 + len(run.reals) + len(run.integers))
    assert np.array_equal(regular, fmpys), np.max(np.abs(regular - fmpys), axis=0)


@pytest.mark.parametrize("model", EXCHANGE_MODELS)
def test_the_c_hosts_events_are_fmpys(linux_host: Path, exchange_fmus: dict[str, Path],
                                      tmp_path: Path, model: str) -> None:
    # With record_events fmpy records a row just before each event update and one after
    # it, as the host does (its event column says which). fmpy's Euler does not read the
    # indicators again after an event, so where an event changes the law an indicator
    # follows (CrashPulse's first indicator is v while loading, the spring's extension
    # after the turn) it sees a second sign change one step later: an event the FMU
    # answers with no change. The host reads them again. So each of the host's events is
    # one of fmpy's, and each other one of fmpy's changed nothing.
    run, rows, said = _linux(linux_host, exchange_fmus[model], model, tmp_path)
    fmpys = _fmpy(exchange_fmus[model], run, record_events=True)
    host_events = rows[rows[:, 1] == 1][:, 0]
    fmpy_events = {i: t for i, t in enumerate(fmpys[:-1, 0]) if fmpys[i + 1, 0] == t}
    assert set(host_events) <= set(fmpy_events.values()), (host_events, fmpy_events)
    for i, t in fmpy_events.items():
        if t not in host_events:  # before and after the update: the same values
            assert np.array_equal(fmpys[i], fmpys[i + 1]), (t, fmpys[i], fmpys[i + 1])
    counts = dict(item.rsplit(" ", 1) for item in said.strip().split(", "))
    assert sum(int(n) for n in counts.values()) == len(host_events)


def test_crashpulse_turns_and_separates_in_the_c_host(linux_host: Path,
                                                      exchange_fmus: dict[str, Path],
                                                      tmp_path: Path) -> None:
    # Two state events, the turn (v = 0 past x_peak: loading to unloading) and the
    # separation (the spring's extension back to zero), each at the end of the step that
    # crosses it. Euler's trajectory crosses where the closed form does, less its phase
    # lag ((omega h)^2 / 3 of each arc: under 1 us for the 11.5 ms of unloading at
    # omega_unload = 136 rad/s), so each event lies in [t, t + h + 1 us) of the closed
    # form's t_max and t_end (seen: 0.04 h and 0.85 h after them).
    run, rows, said = _linux(linux_host, exchange_fmus["CrashPulse"], "CrashPulse", tmp_path,
                             CRASHPULSE)
    assert said.strip() == "state events 2, time events 0, step events 0"
    closed = Inversion(*CRASHPULSE.values())
    turn, separation = rows[rows[:, 1] == 1][:, 0]
    assert 0.0 <= turn - float(closed.t_max) < STEP + 1e-6
    assert 0.0 <= separation - float(closed.t_end) < STEP + 1e-6
    phase = rows[:, 2 + len(run.reals) + run.integers.index("phase")]
    after = {t: p for t, e, p in zip(rows[:, 0], rows[:, 1], phase, strict=True) if e == 0}
    assert (after[turn], after[separation]) == (2, 0)  # unloading, then free
    # Explicit Euler gains energy on a spring: each step multiplies the amplitude by
    # sqrt(1 + (omega h)^2), so over a quarter period (pi / (2 omega h) steps) by
    # exp(pi omega h / 4). The mass leaves at -e v0 (the closed form's v_rebound) times
    # that gain of the loading and of the unloading arc: 1.3 % at this step. Held to
    # 1e-4 of it: the next order ((omega_unload h)^2 per arc, and x_peak taken up to a
    # step past the turn) leaves 9e-6 (seen); a wrong law moves it by per cent.
    gain = math.exp(math.pi * STEP * (float(closed.omega) + float(closed.omega_unload)) / 4)
    v = rows[-1, 2 + run.reals.index("v")]
    assert v == pytest.approx(float(closed.v_rebound) * gain, rel=1e-4)


def test_the_c_host_refuses_bad_arguments_in_one_line(linux_host: Path,
                                                      exchange_fmus: dict[str, Path],
                                                      tmp_path: Path) -> None:
    folder = exchange_fmus["CrashPulse"]
    run = _Run(folder, "CrashPulse")
    library = str(folder / "binaries" / "linux64" / "CrashPulse.so")
    good = run.arguments(library, str(tmp_path / "out.csv"))
    for index, value, said in ((4, "0", "STEP = 0 is not allowed: it must be a finite "
                                         "number > 0 s"),
                               (5, "inf", "STOP = inf is not allowed"),
                               (2, "two", "NX = two is not allowed: it must be a whole "
                                          "number from 0 to 64"),
                               (7, "6;7", "6;7 is not allowed: value references are")):
        done = _host([str(linux_host), *good[:index], value, *good[index + 1:]])
        assert done.returncode == 2, done
        assert done.stderr.count("\n") == 1, done.stderr
        assert said in done.stderr, done.stderr
    # A wrong count of states is the FMU's to refuse: the host stops with its message
    # and keeps the row it had (t = 0).
    done = _host([str(linux_host), *run.arguments(library, str(tmp_path / "three.csv"),
                                                  states="3")])
    assert done.returncode == 1
    assert ("fmi2GetContinuousStates refused: 3 continuous states were asked for: "
            "CrashPulse has 2") in done.stderr
    kept = _rows(tmp_path / "three.csv")
    assert kept.shape == (1, 2 + len(run.reals) + len(run.integers))
    assert kept[0, 0] == 0.0


# ------------------------------------------------------------------ Windows, under wine
@pytest.fixture(scope="module")
def windows_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same host built for Windows: mingw's own printf and strtod, statically linked
    (the .exe needs nothing from the Windows side but its system DLLs)."""
    return _compile(WINDOWS_COMPILER, tmp_path_factory.mktemp("me_host") / "fmi2_me_host.exe",
                    "-D__USE_MINGW_ANSI_STDIO=1", "-static")


@pytest.mark.slow  # wine makes its prefix once (~20 s)
@pytest.mark.needs_mingw
@pytest.mark.needs_wine
@pytest.mark.parametrize("model", EXCHANGE_MODELS)
def test_the_win64_host_under_wine_gives_the_linux_hosts_numbers(
        linux_host: Path, windows_host: Path, exchange_fmus: dict[str, Path],
        wine_env: dict[str, str], tmp_path: Path, model: str) -> None:
    folder = exchange_fmus[model]
    run, linux, _ = _linux(linux_host, folder, model, tmp_path)
    dll = folder / "binaries" / "win64" / f"{model}.dll"
    assert dll.is_file(), "the native build made no win64 binary"
    done = _host([str(WINE), str(windows_host),
                  *run.arguments(f"Z:{dll}", f"Z:{tmp_path}/w.csv")], wine_env)
    assert done.returncode == 0, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    windows = _rows(tmp_path / "w.csv")
    # The same C and the same loop; the model's derivatives and indicators are sums and
    # products (and square roots), correctly rounded on both platforms: bit for bit (seen:
    # identical files). A difference would be a libm function rounding otherwise on
    # mingw, to be named here with its size.
    assert windows.shape == linux.shape
    assert np.array_equal(windows, linux), np.max(np.abs(windows - linux), axis=0)
    assert math.isclose(windows[-1, 0], run.stop, rel_tol=1e-9)
    # and so fmpy's Euler (on the Linux binary), to the bit, at every step.
    fmpys = _fmpy(folder, run, record_events=False)
    assert np.array_equal(np.delete(windows[windows[:, 1] == 0], 1, axis=1), fmpys)
