"""The examples run as a user runs them, and say what they should."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from crashfmu import Inversion

sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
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
