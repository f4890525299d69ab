"""Vehicle laws fitted to a measured pulse (issue 32): ``crashfmu invert --pulse FILE --law
paper|bilinear|table``, its JSON and figure, and the library's ``fit_law``.

A record made from a known law must give that law back; the real tests (NHTSA 10146,
7504) must reach the issue's targets for R^2, which were measured on the cars before any
of this code existed (issue 32, "Targets"), so they are not this code's own output.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crashfmu.cli import main
from crashfmu.errors import InputError
from crashfmu.model.vehicle_laws import Impact, bilinear_law, table_law
from crashfmu.pulse.laws import fit_law, impact_history, loading_table

SHARED = Path(__file__).parents[2] / "shared" / "data"
EV5_10146 = SHARED / "nhtsa" / "10146" / "v10146.EV5"
CSV_7504 = SHARED / "crash-sim" / "nhtsa7504_curve94.csv"
MASS, V0 = 1500.0, 50 / 3.6


def _write_csv(path: Path, t: np.ndarray, a: np.ndarray) -> Path:
    """A CSV as the crash-sim files are: units as the header's suffixes."""
    np.savetxt(path, np.column_stack([t, a]), delimiter=",", header="t_s,accel_mps2",
               comments="", fmt="%.17g")
    return path


def _record(law: object, mass: float = MASS, v0: float = V0
            ) -> tuple[np.ndarray, np.ndarray]:
    """10 kHz samples of a law's impact from -10 ms to 150 ms (free flight at its end)."""
    impact = Impact(law, mass, v0)  # type: ignore[arg-type]
    t = np.round(np.arange(-100, 1500) * 1e-4, 10)
    a = np.zeros_like(t)
    after = t >= 0.0
    a[after] = impact_history(impact, t[after])["a"]
    return t, a


def test_a_record_of_a_bilinear_law_gives_its_parameters_back() -> None:
    law = bilinear_law(4.0e5, 1.2e6, 0.25, 3.0e7)
    t, a = _record(law)
    fit = fit_law(t, a, MASS, V0, "bilinear")
    # The record is the law sampled at 10 kHz and integrated by the trapezoid rule; the
    # rebound speed read off it is off by its sampling (~1e-4 of it). The fit finds the
    # knee to 1 % and both stiffnesses to 1 %: a wrong piece or a wrong knee is tens of %.
    assert fit.parameters["k1"][0] == pytest.approx(4.0e5, rel=1e-2)
    assert fit.parameters["k2"][0] == pytest.approx(1.2e6, rel=1e-2)
    assert fit.parameters["x_knee"][0] == pytest.approx(0.25, rel=1e-2)
    assert fit.parameters["k_unload"][0] == pytest.approx(3.0e7, rel=2e-2)
    assert fit.r2["acceleration"] > 0.999


def test_a_record_of_a_table_law_gives_its_curve_back() -> None:
    crush = (0.0, 0.05, 0.15, 0.25, 0.30, 0.40, 0.55)
    force = (0.0, 1.5e5, 2.5e5, 1.2e5, 1.2e5, 3.0e5, 2.6e5)
    law = table_law(crush, force, 2.0e7)
    t, a = _record(law)
    fit = fit_law(t, a, MASS, V0, "table")
    curve = fit.law.loading
    # The table is the record's force in 0.5 mm bins: within half a bin the force moves
    # by at most the steepest slope (3e6 N/m) times 0.25 mm, 750 N; 1 kN of 3e5 N leaves
    # room for the trapezoid's crush (1e-4 of it at 10 kHz) and no more.
    probe = np.linspace(0.0, 0.6, 121)
    truth = np.array([law.loading(float(x)) for x in probe])
    ours = np.array([curve(float(x)) for x in probe])
    assert np.max(np.abs(ours - truth)) < 1e3
    assert fit.impact.x_peak == pytest.approx(Impact(law, MASS, V0).x_peak, rel=1e-3)
    assert fit.impact.v_rebound == pytest.approx(Impact(law, MASS, V0).v_rebound,
                                                 rel=1e-3)
    assert fit.r2["acceleration"] > 0.999


def test_the_table_is_single_valued_and_smoothed_by_its_rule() -> None:
    # Three samples in the first bin: its point is their mean. A bin with no sample takes
    # the straight line between the samples beside it. Negative force is held at 0.
    x = np.array([0.0, 0.1e-3, 0.2e-3, 2.0e-3, 3.0e-3])
    f = np.array([-30.0, 60.0, 90.0, 200.0, 300.0])
    crush, force = loading_table(x, f, 3.0e-3, bin_width=1e-3)
    assert crush == (0.0, 1e-3, 2e-3, 3e-3)
    assert force[0] == pytest.approx((-30.0 + 60.0 + 90.0) / 3)
    assert force[1] == pytest.approx(90.0 + (200.0 - 90.0) * 0.8 / 1.8)
    assert force[2:] == (200.0, 300.0)
    _, held = loading_table(x, -f, 3.0e-3, bin_width=1e-3)
    assert min(held) == 0.0


def _invert_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    assert main(["invert", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_invert_law_json_names_the_law_its_parameters_and_r2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    law = bilinear_law(4.0e5, 1.2e6, 0.25, 3.0e7)
    t, a = _record(law)
    csv = _write_csv(tmp_path / "pulse.csv", t, a)
    out = _invert_json(["--pulse", str(csv), "--speed", f"{V0}", "--mass", f"{MASS}",
                        "--law", "bilinear"], capsys)
    fit = out["fit"]
    assert isinstance(fit, dict)
    assert fit["law"] == "bilinear"
    assert {n: p["unit"] for n, p in fit["parameters"].items()} == {
        "k1": "N/m", "k2": "N/m", "x_knee": "m", "k_unload": "N/m"}
    assert set(fit["r2"]) == {"acceleration", "velocity", "displacement"}
    assert fit["parameters"]["x_knee"]["value"] == pytest.approx(0.25, rel=1e-2)


def test_invert_law_needs_a_pulse(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["invert", "--law", "table"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("crashfmu invert: --law table fits a law to a measured record")
    assert len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as done:
        main(["invert", "--pulse", "x.csv", "--law", "cubic"])
    assert done.value.code == 2
    assert "paper" in capsys.readouterr().err


def test_invert_without_law_is_unchanged(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    t, a = _record(bilinear_law(4.0e5, 1.2e6, 0.25, 3.0e7))
    csv = _write_csv(tmp_path / "pulse.csv", t, a)
    out = _invert_json(["--pulse", str(csv), "--speed", f"{V0}", "--mass", f"{MASS}"],
                       capsys)
    assert "fit" not in out
    assert set(out) >= {"read_off", "least_squares"}


def _fit_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, float]:
    out = _invert_json(argv, capsys)
    fit = out["fit"]
    assert isinstance(fit, dict)
    return fit["r2"]


@pytest.mark.needs_nhtsa
def test_10146_table_and_bilinear_reach_the_issue_s_targets(
        capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--pulse", str(EV5_10146), "--channel", "93", "--cfc", "60"]
    table = _fit_of([*base, "--law", "table"], capsys)
    # Issue 32's targets for the table law on 10146, curve 93, CFC 60.
    assert table["acceleration"] >= 0.97
    assert table["velocity"] >= 0.999
    assert table["displacement"] >= 0.999
    bilinear = _fit_of([*base, "--law", "bilinear"], capsys)
    assert bilinear["acceleration"] >= 0.80
    # The paper's law stays what it was (79 % on 10146, the issue's measurement): the
    # two laws above are the improvement the issue asks for, not a change of scale.
    paper = _fit_of([*base, "--law", "paper"], capsys)
    assert paper["acceleration"] < 0.80 < bilinear["acceleration"] < table["acceleration"]


@pytest.mark.needs_crash_sim
def test_7504_table_reaches_the_issue_s_target(capsys: pytest.CaptureFixture[str]) -> None:
    table = _fit_of(["--pulse", str(CSV_7504), "--cfc", "60", "--mass", "1330",
                     "--speed", "56.2km/h", "--law", "table"], capsys)
    assert table["acceleration"] >= 0.97  # issue 32's target for 7504 (CFC 60)


@pytest.mark.needs_nhtsa
def test_invert_law_plot_is_a_png(tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "table.png"
    assert main(["invert", "--pulse", str(EV5_10146), "--channel", "93", "--cfc", "60",
                 "--law", "table", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert f"figure written to {png}" in out
    assert "R^2 (Eq 10), record vs law: acceleration" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
@pytest.mark.needs_nhtsa
@pytest.mark.needs_crash_sim
def test_the_r2_table_in_the_docs_is_what_the_benchmark_prints() -> None:
    root = Path(__file__).parents[1]
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "law_fits.py")],
                          capture_output=True, text=True, timeout=600, check=True)
    printed = [ln for ln in done.stdout.splitlines() if ln.startswith("| NHTSA")]
    page = (root / "docs" / "pulse.md").read_text(encoding="utf-8").splitlines()
    header = page.index("| test | law | R² acceleration | R² velocity | R² displacement |")
    documented = [ln for ln in page[header + 2:header + 12] if ln.startswith("| NHTSA")]
    assert len(printed) == 9  # three tests, three laws each
    assert printed == documented


def test_fit_law_refuses_a_law_it_does_not_have_and_a_record_with_no_rebound() -> None:
    t, a = _record(bilinear_law(4.0e5, 1.2e6, 0.25, 3.0e7))
    with pytest.raises(InputError, match="no vehicle law 'cubic': the laws are paper, "
                                         "bilinear, table"):
        fit_law(t, a, MASS, V0, "cubic")
    # A record that slows the car to rest and no further: no rebound to read off or fit.
    stopping = np.where(t < 0, 0.0, np.where(t < V0 / 100.0, -100.0, 0.0))
    with pytest.raises(InputError, match="rebound"):
        fit_law(t, stopping, MASS, V0, "table")
    with pytest.raises(InputError, match="bin width"):
        fit_law(t, a, MASS, V0, "table", bin_width=0.0)
