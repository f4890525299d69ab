"""The examples run as a user runs them, and say what they should."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crashfmu import Inversion

sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
import fmi3_early_return
import occupant_coupling
import run_with_fmpy


def test_run_with_fmpy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = run_with_fmpy.main(str(tmp_path))
    # The paper's vehicle: peak deceleration v w = 30.9 g at t_m = 71.9 ms (ERRATA values).
    assert "peak deceleration 30.9 g at 71.9 ms" in capsys.readouterr().out
    assert result["v"][-1] == pytest.approx(-0.157 * 50 / 3.6, rel=1e-9)


def test_occupant_coupling(tmp_path: Path) -> None:
    free = occupant_coupling.main(str(tmp_path), belt_stiffness=0.0)
    # No belt force: the vehicle must be the free impact of the closed form, and the
    # occupant flies on at the impact speed.
    closed = Inversion(1500.0, 50 / 3.6, 0.636, 0.157).history(free["time"])
    assert np.max(np.abs(free["x_vehicle"] - closed.x)) / 0.636 < 1e-9
    assert np.all(free["v_occupant"] == 50 / 3.6)
    belted = occupant_coupling.main(str(tmp_path))
    assert np.all(belted["belt_force"] >= 0.0)
    # The belt engages after its slack and the occupant is then decelerated harder than
    # the car (ride-down lost to slack): the familiar restraint picture.
    engaged = belted["time"][np.flatnonzero(belted["belt_force"] > 0)[0]]
    assert 0.0 < engaged < 0.07
    assert np.max(-belted["a_occupant"]) > np.max(-belted["a_vehicle"])


# -- the sample pulses the README's commands run on ----------------------------------------

PULSES = Path(__file__).parents[1] / "examples" / "pulses"


def _crashfmu(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", *args], capture_output=True,
                          text=True, check=False)


@pytest.mark.slow
def test_readme_pulse_commands_run_on_the_shipped_samples(tmp_path: Path) -> None:
    """The measured-pulse commands of docs/cli.md (moved there from the README), on the
    synthetic samples, give back the closed form that made them
    (examples/pulses/make_samples.py): 1650 kg, 56 km/h, 700 mm, 0.12."""
    readme = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    csv_cmd = "crashfmu metrics examples/pulses/synthetic_56kmh.csv --speed 56km/h --cfc 60"
    mme_cmd = "crashfmu metrics examples/pulses/SYNTH56/ --cfc 60 --json"
    inv_cmd = "crashfmu invert --pulse examples/pulses/SYNTH56/ --cfc 60 --plot inversion.png"
    for command in (csv_cmd, mme_cmd, inv_cmd):
        assert command in readme
    text = _crashfmu("metrics", str(PULSES / "synthetic_56kmh.csv"), "--speed", "56km/h",
                     "--cfc", "60", "--json")
    assert text.returncode == 0, text.stderr
    mme = _crashfmu("metrics", str(PULSES / "SYNTH56"), "--cfc", "60", "--json")
    assert mme.returncode == 0, mme.stderr
    for done in (text, mme):
        metrics = json.loads(done.stdout)["metrics"]
        # 1.5 g of white noise at 10 kHz, filtered at CFC 60 and integrated twice, moves
        # the crush by well under a millimetre and the rebound by a few cm/s; the bounds
        # (3 mm, 0.01 in e) leave room for that and nothing like a wrong time zero
        # (which would add 0.78 m) or a missed filter.
        assert metrics["dynamic_crush"]["value"] == pytest.approx(0.700, abs=3e-3)
        assert metrics["restitution"]["value"] == pytest.approx(0.12, abs=0.01)
    png = tmp_path / "inversion.png"
    inverted = _crashfmu("invert", "--pulse", str(PULSES / "SYNTH56"), "--cfc", "60",
                         "--plot", str(png), "--json")
    assert inverted.returncode == 0, inverted.stderr
    payload = json.loads(inverted.stdout)
    assert payload["mass"]["value"] == 1650.0
    assert payload["mass"]["source"].startswith("Mass test object 1")
    assert png.read_bytes()[:4] == b"\x89PNG"
    # The same test has the record filtered at CFC 60 too (code ...ACXD): filtering that
    # again is refused, and read as it is it gives the same crush.
    twice = _crashfmu("metrics", str(PULSES / "SYNTH56"), "--channel", "ACXD", "--cfc", "60")
    assert twice.returncode == 2
    assert "already filtered" in twice.stderr
    as_filtered = _crashfmu("metrics", str(PULSES / "SYNTH56"), "--channel", "ACXD", "--json")
    crush = json.loads(as_filtered.stdout)["metrics"]["dynamic_crush"]["value"]
    # The file holds 9 significant digits in g of the same filtered trace.
    assert crush == pytest.approx(json.loads(mme.stdout)["metrics"]["dynamic_crush"]["value"],
                                  rel=1e-7)


@pytest.mark.slow
def test_fmi3_early_return(tmp_path: Path) -> None:
    # docs/fmu.md's table: with early return the master has the events to rounding (the
    # stepper computes them in closed form; 1e-12 s leaves room for nothing else); without
    # it, within one step after them.
    result = fmi3_early_return.main(str(tmp_path))
    for row in result["rows"]:
        errors = (row["separation_error_s"], row["recontact_error_s"])
        if row["early_return"]:
            assert max(map(abs, errors)) < 1e-12
            assert abs(row["rebound_speed_error"]) < 1e-12
        else:
            assert all(0.0 < e <= row["step_ms"] * 1e-3 for e in errors)
    assert (tmp_path / "fmi3_early_return.png").stat().st_size > 10_000
