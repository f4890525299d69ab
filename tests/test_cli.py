"""The command line as a user meets it: tables, JSON, figures and one-line refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from crashfmu.cli import main


def test_invert_prints_every_quantity_with_its_unit(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    assert main(["invert", "--speed", "50km/h", "--rebound", "2.18"]) == 0
    out = capsys.readouterr().out
    for name, unit in (("omega", "rad/s"), ("k_unload", "N/m"), ("t_max", "s"),
                       ("C", "m"), ("impulse", "N s"), ("energy_lost", "J"),
                       ("peak_deceleration_g", "g")):
        line = next(ln for ln in out.splitlines() if ln.split()[:1] == [name])
        assert f" {unit} " in line + " "
    assert "21.8379" in out  # omega of the paper's example, corrected (see ERRATA)


def test_invert_json_is_machine_readable(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["invert", "--speed", "13.89", "--x-max", "636mm", "--e", "15.7%",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["x_max"]["value"] == pytest.approx(0.636)
    assert data["e"]["value"] == pytest.approx(0.157)
    assert data["t_max"]["unit"] == "s"
    assert data["omega"]["value"] == pytest.approx(13.89 / 0.636, rel=1e-12)


def test_invert_writes_a_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "pulse.png"
    assert main(["invert", "--plot", str(png), "--velocity-unit", "km/h"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(png) in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "message"), [
    (["--e", "1.5"], "e = 1.5 is not allowed"),
    (["--mass", "-3"], "mass = -3.0 kg is not allowed"),
    (["--speed", "fast"], "speed = 'fast' is not understood"),
    (["--x-max", "nan"], "x_max = 'nan' is not allowed"),
    (["--rebound", "20"], "below the impact speed"),
    (["--e", "0.2", "--rebound", "2"], "either --e or --rebound"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str) -> None:
    # A real process, as the user runs it: no traceback, one line, status 2.
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "invert", *argv],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert message in lines[0]
    assert "Traceback" not in done.stderr
