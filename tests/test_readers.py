"""Reading pulses from CSV and ISO-MME, and refusing broken files by name and line.

No real test data can be downloaded here, so the tests write small files in both formats.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from records import VEHICLE_CODE, A, G, T, write_mme, write_nhtsa

from crashfmu.pulse.readers import PulseFileError, read_pulse


def write_csv(path: Path, header: str | None, rows: list[str]) -> Path:
    path.write_text("\n".join(([header] if header else []) + rows) + "\n")
    return path


def csv_rows(scale_t: float = 1e3, scale_a: float = 1 / G, sep: str = ",") -> list[str]:
    return [f"{t * scale_t:.9g}{sep}{a * scale_a:.12g}" for t, a in zip(T, A, strict=True)]


def test_csv_with_units_in_the_header(tmp_path: Path) -> None:
    p = read_pulse(write_csv(tmp_path / "p.csv", "time [ms],acceleration [g]", csv_rows()))
    np.testing.assert_allclose(p.time, T, atol=1e-12)
    np.testing.assert_allclose(p.acceleration, A, rtol=1e-10, atol=1e-9)
    p2 = read_pulse(write_csv(tmp_path / "q.csv", "t (s);a (m/s2)",
                              csv_rows(1.0, 1.0, ";")))
    np.testing.assert_allclose(p2.acceleration, A, rtol=1e-10, atol=1e-9)


def test_csv_units_must_be_stated(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "bare.csv", None, csv_rows(1.0, 1.0))
    with pytest.raises(PulseFileError, match=r"bare\.csv: the time unit is not stated"):
        read_pulse(path)
    p = read_pulse(path, time_unit="s", accel_unit="m/s2")
    np.testing.assert_allclose(p.acceleration, A, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize(("header", "scale_t", "scale_a"), [
    ("t_s,accel_mps2", 1.0, 1.0), ("t_ms,accel_g", 1e3, 1 / G),
    ("time_s,a_m/s2", 1.0, 1.0), ("T_MS,ACCEL_G", 1e3, 1 / G),
])
def test_csv_units_as_name_suffixes(tmp_path: Path, header: str, scale_t: float,
                                    scale_a: float) -> None:
    """Exports write the unit after an underscore: read as the bracketed form is. The
    tolerances are those of the bracketed test above (9 and 12 digits written)."""
    p = read_pulse(write_csv(tmp_path / "s.csv", header, csv_rows(scale_t, scale_a)))
    np.testing.assert_allclose(p.time, T, atol=1e-12)
    np.testing.assert_allclose(p.acceleration, A, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize(("header", "sep"), [
    ("time [ms];acceleration [g]", ";"), ("time [ms]\tacceleration [g]", "\t"),
    (None, ";"), ("time [ms],acceleration [g]", ","),
])
def test_csv_with_decimal_commas_gets_a_hint(tmp_path: Path, header: str | None,
                                             sep: str) -> None:
    """A spreadsheet in a German or French locale writes 0,5 for 0.5: the refusal says so
    (with commas between fields too, where every number falls into two fields)."""
    rows = [row.replace(".", ",") for row in csv_rows(sep=sep)]
    path = write_csv(tmp_path / "komma.csv", header, rows)
    with pytest.raises(PulseFileError, match=r"komma\.csv .*decimal commas.*write numbers "
                                             r"with a decimal point \(0\.5, not 0,5\)"):
        read_pulse(path, **({} if header else {"time_unit": "ms", "accel_unit": "g"}))


@pytest.mark.parametrize(("damage", "message"), [
    (lambda rows: [*rows[:10], "0.5,abc", *rows[10:]], r"line 12: '0.5', 'abc' are not"),
    (lambda rows: [*rows[:-1], "149.9"], r"line 1501: 1 field\(s\), expected at least 2"),
    (lambda rows: [*rows[:5], rows[3], *rows[5:]], r"line 7: time .* does not increase"),
    (lambda rows: [*rows[:3], "1.0,nan", *rows[3:]], r"line 5: .* not two finite numbers"),
])
def test_broken_csv_is_refused_with_file_and_line(tmp_path: Path, damage: object,
                                                  message: str) -> None:
    rows = damage(csv_rows())  # type: ignore[operator]
    path = write_csv(tmp_path / "broken.csv", "time [ms],acceleration [g]", rows)
    with pytest.raises(PulseFileError, match=r"broken\.csv " + message):
        read_pulse(path)


def test_binary_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "pulse.csv"
    path.write_bytes(b"time [ms],a [g]\n0,0\n\x00\x01\x02\xff")
    with pytest.raises(PulseFileError, match=r"pulse\.csv is not a text file"):
        read_pulse(path)


def test_iso_mme_test_is_read(tmp_path: Path) -> None:
    test = write_mme(tmp_path)
    for where in (test, test / "TEST01.mme"):
        p = read_pulse(where)
        assert p.channel == VEHICLE_CODE
        assert p.v0 == pytest.approx(50 / 3.6, abs=1e-6)
        np.testing.assert_allclose(p.time, T, atol=1e-12)
        np.testing.assert_allclose(p.acceleration, A, rtol=1e-10, atol=1e-9)
    # A channel can be chosen by (part of) its code; one that is no acceleration is refused.
    with pytest.raises(PulseFileError, match=r"TEST01\.002: acceleration unit 'N' is not"):
        read_pulse(test, channel="SEBE")


def test_broken_iso_mme_is_refused(tmp_path: Path) -> None:
    short = write_mme(tmp_path / "a", drop_last=7)
    with pytest.raises(PulseFileError,
                       match=r"TEST01\.001: the header announces 1500 samples but the file "
                             r"holds 1493"):
        read_pulse(short)
    with pytest.raises(PulseFileError, match=r"channel 'HEAD' not found; its vehicle "
                                              r"accelerations are TEST01\.001: "
                                              r"10VEHCCG0000ACXP \(choose one with"):
        read_pulse(write_mme(tmp_path / "b"), channel="HEAD")
    odd = write_mme(tmp_path / "c", unit="furlong/fortnight2")
    with pytest.raises(PulseFileError, match="acceleration unit 'furlong/fortnight2'"):
        read_pulse(odd)
    bad = write_mme(tmp_path / "d")
    lines = (bad / "Channel" / "TEST01.001").read_text().splitlines()
    lines[40] = "12,5 garbage"
    (bad / "Channel" / "TEST01.001").write_text("\n".join(lines) + "\n")
    with pytest.raises(PulseFileError, match=r"TEST01\.001 line 41: '12,5 garbage'"):
        read_pulse(bad)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", *args],
                          capture_output=True, text=True, check=False)


@pytest.mark.slow
def test_cli_metrics_and_pulse_inversion(tmp_path: Path) -> None:
    test = write_mme(tmp_path)
    done = _cli("metrics", str(test), "--cfc", "60")
    assert done.returncode == 0, done.stderr
    olc_line = next(ln for ln in done.stdout.splitlines() if ln.split()[:1] == ["olc"])
    assert float(olc_line.split()[1]) == pytest.approx(28.07, abs=0.02)
    png = tmp_path / "inversion.png"
    done = _cli("invert", "--pulse", str(test), "--mass", "1500", "--plot", str(png))
    assert done.returncode == 0, done.stderr
    assert "x_max 636" in done.stdout
    assert "e 0.157" in done.stdout
    assert png.read_bytes()[:4] == b"\x89PNG"
    csv_file = write_csv(tmp_path / "bare.csv", None, csv_rows(1.0, 1.0))
    for argv, message in ((["metrics", str(csv_file)], "the time unit is not stated"),
                          (["metrics", str(csv_file), "--time-unit", "s", "--accel-unit",
                            "m/s2"], "does not state the impact speed: give --speed"),
                          (["metrics", str(tmp_path / "none.csv")], "no such file")):
        done = _cli(*argv)
        assert done.returncode == 2
        assert message in done.stderr
        assert "Traceback" not in done.stderr


def test_a_channel_asked_of_a_csv_file_is_refused_not_dropped(tmp_path: Path) -> None:
    """A CSV has columns, not channels: ``channel`` was dropped silently, so crashfmu
    system --pulse FILE.csv --channel 93 ran the CSV's acceleration column under a label
    naming channel 93. Refused in one line, by read_pulse, which every command reads
    through."""
    path = write_csv(tmp_path / "two.csv", "time [ms],accel_x [g],accel_y [g]",
                     [f"{r},0" for r in csv_rows()])
    with pytest.raises(PulseFileError) as refused:
        read_pulse(path, channel="93")
    assert str(refused.value) == (
        f"{path}: channel '93' is asked of a CSV file, which has columns, not channels (a "
        f"channel is an ISO-MME channel code or an NHTSA curve number); leave the channel "
        f"out: a CSV's acceleration is the column its header names a, acc, accel, "
        f"acceleration, ..., else the second (crashfmu metrics --accel-column chooses "
        f"another)")
    assert read_pulse(path).channel == "accel_x [g]"


@pytest.mark.parametrize("second", ["another ISO-MME test", "an NHTSA test"])
def test_a_folder_of_two_tests_is_refused_naming_both(tmp_path: Path, second: str) -> None:
    """Two tests' files in one folder: the first in the order of the file system was read
    without a word (AAA.mme's test over TEST01.mme's; an NHTSA test's EV5 over an ISO-MME
    test's .mme). Refused naming both; each is read when named."""
    test = write_mme(tmp_path)
    if second == "another ISO-MME test":
        (test / "AAA.mme").write_text((test / "TEST01.mme").read_text())
        names = "AAA.mme, TEST01.mme"
    else:
        nhtsa = write_nhtsa(tmp_path / "nhtsa")
        (test / "v99999.EV5").write_bytes((nhtsa / "v99999.EV5").read_bytes())
        names = "TEST01.mme, v99999.EV5"
    said = (f"{test}: holds 2 test files ({names}); a folder is read as one test: name its "
            f".mme or .EV5 file")
    with pytest.raises(PulseFileError) as refused:
        read_pulse(test)
    assert str(refused.value) == said
    if second == "another ISO-MME test":
        from crashfmu.pulse.readers import read_mme_pulse

        with pytest.raises(PulseFileError) as refused:
            read_mme_pulse(test)
        assert str(refused.value) == said
    # Tolerance: the file holds the samples to 12 significant digits, in g.
    np.testing.assert_allclose(read_pulse(test / "TEST01.mme").acceleration, A, rtol=1e-11,
                               atol=1e-9)
