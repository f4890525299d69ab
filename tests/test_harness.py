"""The comparison harness and the demo: they must see errors, and report the paper's values."""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from crashfmu import CrashParameters
from crashfmu.demo import run_demo
from crashfmu.verify.harness import CLOSED, FMU, compare_series, run_comparison

VEHICLE = CrashParameters.from_rebound(1500.0, 50 / 3.6, 0.636, 2.18)


def test_a_planted_one_percent_error_shows(crashpulse: Path) -> None:
    comparison = run_comparison(crashpulse, VEHICLE, step=1e-4, stop_time=0.12)
    faulty = comparison.series[FMU].copy()
    faulty["x"] *= 1.01
    metrics = {(m.first, m.second, m.signal): m for m in compare_series(
        {CLOSED: comparison.series[CLOSED], "faulty": faulty}, [(CLOSED, "faulty")])}
    x = metrics[(CLOSED, "faulty", "x")]
    # 1 % of x everywhere: the largest error is 1 % of the peak crush, and R^2 falls by
    # sum((0.01 x)^2) / sum((x - mean)^2), which for this crush history is ~3e-4.
    assert x.max_rel == pytest.approx(0.01, rel=1e-6)
    assert x.max_abs == pytest.approx(0.01 * float(np.max(comparison.series[CLOSED]["x"])),
                                      rel=1e-6)
    expected = np.sum((0.01 * faulty["x"] / 1.01) ** 2) / np.sum(
        (comparison.series[CLOSED]["x"] - comparison.series[CLOSED]["x"].mean()) ** 2)
    assert x.one_minus_r2 == pytest.approx(expected, rel=1e-6)
    assert x.r2 < 1 - 1e-4
    # The untouched signals still agree to rounding.
    for signal in ("v", "a", "F"):
        assert metrics[(CLOSED, "faulty", signal)].max_rel < 1e-12


def _faulty_fmu(good: Path, target: Path) -> Path:
    """A copy of CrashPulse.fmu whose bundled physics reports the acceleration 1 % high."""
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "resources/crashfmu_crashpulse_model/hysteresis.py":
                text = data.decode()
                line = "self.a = (self.weight + self.f_ext - force) / self.mass"
                assert line in text  # the plant must really be planted
                data = text.replace(line, line + " * 1.01").encode()
            dst.writestr(item, data)
    return target


def _compare(*args: str) -> subprocess.CompletedProcess[str]:
    # A fresh process each: two FMUs with the same slave script must not meet in one.
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", "compare", *args],
                          capture_output=True, text=True, check=False)


@pytest.mark.slow
def test_tol_fails_on_a_faulty_fmu_and_passes_on_the_real_one(crashpulse: Path,
                                                              tmp_path: Path) -> None:
    faulty = _faulty_fmu(crashpulse, tmp_path / "Faulty.fmu")
    bad = _compare("--fmu", str(faulty), "--tol", "1e-6", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "FAILED" in bad.stderr
    assert ", a) exceeds --tol 1e-06" in bad.stderr
    good = _compare("--fmu", str(crashpulse), "--tol", "1e-9", "--out",
                    str(tmp_path / "good"))
    assert good.returncode == 0, good.stdout + good.stderr
    assert "all max relative errors <= --tol 1e-09" in good.stdout


def test_compare_writes_table_json_csv_and_figure(crashpulse: Path, tmp_path: Path) -> None:
    done = _compare("--fmu", str(crashpulse), "--speed", "40km/h", "--e", "0.2",
                    "--g", "9.81", "--step", "0.2ms", "--stop-time", "150ms",
                    "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert "paper's Eqs 11-12 (as printed) vs the exact solution" in done.stdout
    data = json.loads((tmp_path / "compare.json").read_text())
    pairs = {(m["first"], m["second"], m["signal"]) for m in data["metrics"]}
    assert len(pairs) == 12  # three pairs x four signals
    assert data["parameters"]["g"] == 9.81
    with (tmp_path / "compare.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time [s]"
    assert "x FMU [m]" in rows[0]
    assert "x solve_ivp [m]" in rows[0]
    assert len(rows) == 1 + round(0.150 / 0.2e-3) + 1
    assert (tmp_path / "compare.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("argv", "message"), [
    (["--step", "0"], "step = 0.0 s is not allowed"),
    (["--stop-time", "-1"], "stop_time = -1.0 s is not allowed"),
    (["--fmu", "/nonexistent/CrashPulse.fmu"], "no such file"),
])
def test_compare_refuses_bad_input_in_one_line(argv: list[str], message: str,
                                               tmp_path: Path) -> None:
    done = _compare(*argv, "--out", str(tmp_path))
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_demo_end_to_end(tmp_path: Path, fmu_dir: Path) -> None:
    # The session's FMUs where the demo looks for them, newer than the sources: the demo
    # must use them as they are, not build them again (a second run of the whole demo
    # checked that before; the demo's building into a fresh folder is test_wheel's
    # crashfmu demo, and the README's).
    shutil.copytree(fmu_dir, tmp_path / "fmus")
    fmu = tmp_path / "fmus" / "CrashPulse.fmu"
    stamp = fmu.stat().st_mtime_ns
    printed = io.StringIO()
    report = run_demo(tmp_path, out=printed)
    text = printed.getvalue()
    # The corrected values of the paper's examples (see docs/paper-notes.md), beside the
    # printed ones they correct.
    for value in ("21.838", "71.93", "139.13", "620.33", "-2.18", "-139.15",   # vehicle
                  "95.69", "16.416", "274.46", "10.19", "-0.387", "-274.707"):  # bumper
        assert value in text, value
    assert text.count("ERRATA") >= 4
    pairs = ("closed form vs FMU", "solve_ivp vs FMU", "closed form vs solve_ivp")
    r2_rows = [line.split() for line in text.splitlines() if line.strip().startswith(pairs)]
    assert len(r2_rows) == 36  # three pairs x four signals in each of three cases
    for row in r2_rows:
        r2 = float(row[row.index("vs") + 3])  # pair (2 or 3 words), vs, ..., signal, R^2
        # Exact stepper, closed form and solve_ivp at rtol 1e-12 agree to ~1e-13 of the
        # peak; R^2 then differs from 1 by its square, far below 1e-12: both 1 - R^2 and
        # the relative error print as the bound of round-off.
        assert r2 > 1 - 1e-12, row
        assert " ".join(row).endswith("< 1e-12 < 1e-12"), row
    assert "largest gap over the paper's window" in text
    # Metrics for every case; the vehicle's OLC is the paper pulse's, ~28.07 g.
    olcs = [line.split() for line in text.splitlines() if line.split()[:1] == ["olc"]]
    assert len(olcs) == 3
    assert float(olcs[0][1]) == pytest.approx(28.07, abs=0.005)
    # Each step reports its own time when it ends.
    steps = [line for line in text.splitlines() if line.startswith("[")]
    assert len(steps) == 6
    assert all(line.endswith(" s") for line in steps), steps
    # The coupled system: both engines and the monolithic model, side by side.
    excursion = next(line.split() for line in text.splitlines()
                     if line.split()[:1] == ["occupant_excursion"])
    by_cosim, by_master, monolithic = (float(v) for v in excursion[2:5])
    # At 0.1 ms the coupling errs by 0.4 % (jacobi) and 0.13 % (resolved): see
    # test_systems for the convergence; 0.5 % is the bound held there.
    assert by_cosim == pytest.approx(monolithic, rel=5e-3)
    assert by_master == pytest.approx(monolithic, rel=5e-3)
    body = report.read_text()
    assert "(belted_occupant.png)" in body
    from importlib.metadata import version

    assert f"Made by crashfmu {version('crashfmu')} with `crashfmu.demo.run_demo(" in body
    assert body.count("| closed form vs solve_ivp |") == 12
    for si_unit in ("[s]", "| s |", "| m |"):  # times in ms, lengths in mm throughout
        assert si_unit not in body
    for image in ("vehicle.png", "bumper.png", "bumper_drop_weight.png"):
        assert f"({image})" in body
        assert (tmp_path / image).stat().st_size > 10_000
    # Up to date FMUs are not rebuilt.
    assert fmu.stat().st_mtime_ns == stamp
    shutil.rmtree(tmp_path / "fmus")


@pytest.mark.slow
def test_compare_echoes_the_case_as_written_and_names_computations_one_way(
        crashpulse: Path, tmp_path: Path) -> None:
    # --speed 1.11 is m/s: the title and the table say 1.11 m/s, not 3.996 km/h; and
    # nothing calls solve_ivp "reference" any more.
    done = _compare("--fmu", str(crashpulse), "--speed", "1.11", "--x-max", "11.6mm",
                    "--rebound", "0.387", "--stop-time", "40ms", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    first = done.stdout.splitlines()[0]
    assert "1500 kg at 1.11 m/s, x_max 11.6 mm, v' 0.387 m/s" in first  # unit spaced
    assert "km/h" not in first
    for text in (done.stdout, (tmp_path / "compare.json").read_text(),
                 (tmp_path / "compare.csv").read_text().splitlines()[0]):
        assert "reference" not in text
        assert "solve_ivp" in text


def test_drop_weight_figure_says_why_the_closed_form_ends(crashpulse: Path) -> None:
    from crashfmu.verify.harness import figure_notes

    drop = CrashParameters.from_rebound(1500.0, 1.11, 11.6e-3, 0.387, g=9.81)
    ends, note = figure_notes(run_comparison(crashpulse, drop, step=1e-4, stop_time=0.12))
    assert "second contact" in ends["closed form"]
    assert note is not None
    assert "hits again" in note
    assert figure_notes(run_comparison(crashpulse, VEHICLE, step=1e-3)) == ({}, None)


def test_difference_panels_carry_their_scale_in_the_label() -> None:
    import matplotlib.pyplot as plt

    from crashfmu.figures import _label_with_scale

    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [0.0, 3.2e-12])
    _label_with_scale(ax, "displacement difference", "mm")
    fig.canvas.draw()
    # matplotlib's offset text ("1e-12") sat over the unit and read as mm x 1e-12 by
    # accident; the label now says it, and no offset text is left.
    assert ax.get_ylabel() == "displacement difference\n[mm x 1e-12]"
    assert ax.yaxis.get_offset_text().get_text() == ""
    assert float(np.max(np.asarray(ax.get_lines()[0].get_ydata()))) == pytest.approx(3.2)
    plt.close(fig)
