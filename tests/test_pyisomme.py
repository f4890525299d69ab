"""crashfmu's CFC 60 filter, peak, 3 ms clip and OLC against pyisomme's, on ISO-MME tests,
and its delta-V, t_m and dynamic crush as well on a real NHTSA test.

pyisomme (PyPI) is an implementation of its own: its filter follows ISO 6487, its 3 ms
clip and OLC are its own code, and it reads the ISO-MME folder itself. crashmetrics is not
a cross-check of this kind: it shares our filter and conventions (they agree to 3e-12 g).

pyisomme pins numpy 1.26, which crashfmu (numpy 2) cannot share, so it lives in its own
environment: ./dev.sh test makes .venv-pyisomme and names its Python in CRASHFMU_PYISOMME.
The record is the paper's pulse with 50 ms of lead-in, a 400 Hz ringing of 0.5 g and 1 g of
white noise, so that the filter has work to do.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from nhtsa_10146 import DATA, EV5, SPEED_KMH
from records import INV, PRE, A, G, write_mme

from crashfmu.pulse.filters import cfc_filter
from crashfmu.pulse.metrics import OLC_GRAVITY, pulse_metrics
from crashfmu.pulse.readers import read_pulse

PYISOMME = os.environ.get("CRASHFMU_PYISOMME")
SCRIPT = Path(__file__).with_name("pyisomme_metrics.py")
SAMPLE = Path(__file__).parents[1] / "examples" / "pulses" / "SYNTH56"

pytestmark = pytest.mark.needs_pyisomme


@pytest.fixture(scope="module")
def pyisomme_python() -> str:
    assert PYISOMME  # the needs_pyisomme marker skips the tests when it is not set
    if not Path(PYISOMME).exists():
        pytest.fail(f"CRASHFMU_PYISOMME={PYISOMME}: no such Python; ./dev.sh test makes it")
    return PYISOMME


def _noisy_test(folder: Path) -> Path:
    rng = np.random.default_rng(146)
    n = PRE + A.size
    t = (np.arange(n) - PRE) * 1e-4
    signal = np.concatenate([np.zeros(PRE), A]) + G * (
        0.5 * np.sin(2 * np.pi * 400 * t) + rng.normal(0.0, 1.0, n))
    return write_mme(folder, pre_impact=PRE, signal=signal)


@pytest.mark.parametrize("which", ["test record", "shipped sample"])
def test_crashfmu_and_pyisomme_agree_on_an_iso_mme_test(tmp_path: Path, which: str,
                                                        pyisomme_python: str) -> None:
    """The record of the tests (written by hand), and the shipped sample, which
    crashfmu's own ISO-MME writer made: pyisomme must read both as crashfmu does."""
    if which == "test record":
        test, v0 = _noisy_test(tmp_path), float(INV.speed)
    else:
        test, v0 = SAMPLE, 56 / 3.6
    done = subprocess.run([pyisomme_python, str(SCRIPT), str(test), "10VEHCCG0000ACXP",
                           repr(v0)], capture_output=True, text=True, check=False,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    theirs = json.loads(done.stdout)

    pulse = read_pulse(test, channel="10VEHCCG0000ACXP")
    # The same samples read: times to rounding (each tool computes t0 + k dt its own way).
    np.testing.assert_allclose(pulse.time, theirs["time"], rtol=0, atol=1e-12)
    # ... and the same values: both convert g at 9.80665 m/s^2.
    np.testing.assert_allclose(pulse.acceleration, theirs["raw"], rtol=1e-12, atol=1e-12)
    filtered = cfc_filter(pulse.time, pulse.acceleration, 60)
    ours = pulse_metrics(pulse.time, filtered, v0)

    # Both filters are the 2-pole Butterworth run forward and back, designed from J211
    # and from ISO 6487 respectively, with their own end handling: 0.006 g (test record)
    # and 0.010 g (sample) apart at worst over the whole record, bounded at 0.02 g.
    gap = np.max(np.abs(filtered - np.asarray(theirs["acceleration"]))) / G
    assert gap < 0.02
    # Peak and 3 ms clip follow the filtered traces: 0.0025 g apart at most, bounded at
    # 0.01 g.
    assert ours.peak_deceleration / G == pytest.approx(theirs["peak_g"], abs=0.01)
    assert ours.clip_3ms / G == pytest.approx(theirs["clip_3ms_g"], abs=0.01)
    # pyisomme puts the OLC's t1 and t2 on samples (0.1 ms apart here); crashfmu solves
    # for them between samples. That moves the OLC by 0.029 g and 0.007 g on these two
    # records, bounded at 0.05 g.
    assert ours.olc is not None
    assert ours.olc / OLC_GRAVITY == pytest.approx(theirs["olc_g"], abs=0.05)
    # The figures of docs/pulse.md's table: ./dev.sh test tests/test_pyisomme.py -s
    print(f"\n{which}: crashfmu - pyisomme: CFC 60 trace {gap:.4f} g, peak "
          f"{ours.peak_deceleration / G - theirs['peak_g']:+.4f} g, 3 ms clip "
          f"{ours.clip_3ms / G - theirs['clip_3ms_g']:+.4f} g, OLC "
          f"{ours.olc / OLC_GRAVITY - theirs['olc_g']:+.4f} g")


# -- a real test: NHTSA 10146 -------------------------------------------------------------

def _table(stdout: str) -> dict[str, float]:
    """The rows of crashfmu metrics' table, name -> value, as a user reads them, back in
    SI (the table has times in ms and lengths in mm)."""
    to_si = {"ms": 1e-3, "mm": 1e-3}
    rows = {}
    for line in stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].isidentifier():
            try:
                rows[parts[0]] = float(parts[1]) * to_si.get(parts[2] if len(parts) > 2
                                                             else "", 1.0)
            except ValueError:
                continue
    return rows


@pytest.mark.needs_nhtsa
@pytest.mark.parametrize("channel", ["93", "94", "93+94"])
def test_crashfmu_and_pyisomme_agree_on_nhtsa_10146(channel: str,
                                                    pyisomme_python: str) -> None:
    """The issue's done-when command, ``crashfmu metrics v10146.EV5 --channel 93 --cfc 60``
    with no other option (speed from the EV5), against pyisomme's CFC 60, integration,
    3 ms clip and OLC. pyisomme reads no NHTSA files, so its script reads the channel
    files with numpy (two columns: time [s], value [g]); v0 is the data README's 57.09 km/h.
    Also the right crossmember (94) and the mean of both (93+94)."""
    files = [str(DATA / f"v10146.{int(c):03d}") for c in channel.split("+")]
    v0 = SPEED_KMH / 3.6
    done = subprocess.run([pyisomme_python, str(SCRIPT), "--nhtsa", repr(v0), *files],
                          capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    theirs = json.loads(done.stdout)
    run = subprocess.run([sys.executable, "-m", "crashfmu.cli", "metrics", str(EV5),
                          "--channel", channel, "--cfc", "60"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    ours = _table(run.stdout)
    assert ours["v0"] == pytest.approx(v0, abs=5e-5)  # printed to 6 digits

    pulse = read_pulse(EV5, channel=channel)
    np.testing.assert_allclose(pulse.time, theirs["time"], rtol=0, atol=1e-12)
    # The same numbers read: both take g as 9.80665 m/s^2 (1e-13 apart for the mean).
    np.testing.assert_allclose(pulse.acceleration, theirs["raw"], rtol=0, atol=1e-9)
    filtered = cfc_filter(pulse.time, pulse.acceleration, 60)
    # The traces. Both are 2-pole Butterworths run forward and back, designed from J211 and
    # from ISO 6487. They differ most where the record has content near the corner
    # (100 Hz), which a real pulse has and a synthetic one hardly: 0.039 to 0.045 g
    # measured (0.1 % of the 45 g peak), bounded at 0.1 g. J211's corridor lets compliant
    # filters differ by far more (+0.5/-1 dB at 60 Hz).
    trace = np.max(np.abs(filtered - np.asarray(theirs["acceleration"]))) / G
    assert trace < 0.1
    # Peak and 3 ms clip follow the traces: within the traces' bound.
    assert ours["peak_deceleration"] == pytest.approx(theirs["peak_g"], abs=0.1)
    assert ours["clip_3ms"] == pytest.approx(theirs["clip_3ms_g"], abs=0.1)
    # Velocity: both filters pass the mean (gain 1 at 0 Hz) and both integrate by
    # trapezoids, so the traces' gap, an oscillation near 100 Hz, moves the velocity by at
    # most 0.1 g x 9.81 / (2 pi 100 Hz) = 1.6e-3 m/s. Measured: 6e-6 m/s, 4e-5 m/s
    # through the table's six digits.
    assert ours["delta_v"] == pytest.approx(theirs["delta_v"], abs=1.6e-3)
    # t_m: that velocity gap over the deceleration at t_m (about 30 g), 5e-6 s, and the
    # interpolation of each (pyisomme's linear, ours exact): bounded at 1e-5 s. Measured
    # 5e-7 s.
    assert ours["t_m"] == pytest.approx(theirs["t_m"], abs=1e-5)
    # Dynamic crush: the velocity's bound over t_m (75 ms), 1.2e-4 m; pyisomme's
    # trapezoids of v against crashfmu's exact cubic between samples add
    # dt^2 / 12 (a(t_m) - a(0)), 3e-7 m. Bounded at 1.5e-4 m; measured 2e-6 m.
    assert ours["dynamic_crush"] == pytest.approx(theirs["dynamic_crush"], abs=1.5e-4)
    # OLC: pyisomme puts t1 and t2 on samples (0.1 ms apart), crashfmu solves for them
    # between samples, as on the synthetic records above: bounded at 0.05 g; measured
    # 0.017 to 0.023 g.
    assert ours["olc"] == pytest.approx(theirs["olc_g"], abs=0.05)
    print(f"\nNHTSA 10146 curve {channel}: crashfmu - pyisomme: CFC 60 trace {trace:.4f} g, "
          f"peak {ours['peak_deceleration'] - theirs['peak_g']:+.4f} g, 3 ms clip "
          f"{ours['clip_3ms'] - theirs['clip_3ms_g']:+.4f} g, delta-V "
          f"{ours['delta_v'] - theirs['delta_v']:+.1e} m/s, t_m "
          f"{(ours['t_m'] - theirs['t_m']) * 1e3:+.5f} ms, crush "
          f"{(ours['dynamic_crush'] - theirs['dynamic_crush']) * 1e3:+.4f} mm, OLC "
          f"{ours['olc'] - theirs['olc_g']:+.4f} g")
