"""crashfmu sensitivity (issue 33): Sobol indices from Saltelli's design, checked against a
Monte Carlo estimate of a function known without crashfmu, and the command's output and
refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from crashfmu.cli import main

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
model = "closed-form"
metrics = ["peak_deceleration", "t_max"]
[vary]
speed = { from = "30km/h", to = "60km/h" }
x_max = { from = "400mm", to = "800mm" }
e = { from = 0.05, to = 0.3 }
mass = { from = "1t", to = "2t" }
"""


def _monte_carlo_indices(v_range: tuple[float, float], x_range: tuple[float, float],
                         draws: int = 4_000_000) -> dict[str, tuple[float, float]]:
    """(S1, ST) of speed and x_max for Y = v^2 / x_max over independent uniform v and
    x_max, by plain Monte Carlo (no SALib, no crashfmu): Y = A B with A = v^2 and
    B = 1 / x_max independent, so E[Y | v] = A E[B] and E[Y | x_max] = B E[A]; with
    two factors, ST of one is 1 - S1 of the other."""
    rng = np.random.default_rng(12345)
    a = rng.uniform(*v_range, draws) ** 2
    b = 1.0 / rng.uniform(*x_range, draws)
    total = np.var(a * b)
    s1_v = np.var(a) * np.mean(b) ** 2 / total
    s1_x = np.var(b) * np.mean(a) ** 2 / total
    return {"speed": (s1_v, 1.0 - s1_x), "x_max": (s1_x, 1.0 - s1_v)}


def test_sobol_indices_of_the_peak_deceleration_against_monte_carlo(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The closed form's peak deceleration is v^2 / x_max (it does not depend on e or
    mass): their indices are 0, and those of speed and x_max are the Monte Carlo's."""
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    assert main(["sensitivity", str(study), "--samples", "4096", "--out", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["cases"] == 4096 * (4 + 2)
    assert summary["samples"] == 4096
    indices = summary["indices"]
    assert set(indices) == {"speed", "x_max", "e", "mass"}
    expected = _monte_carlo_indices((30 / 3.6, 60 / 3.6), (0.4, 0.8))
    for name, (s1, st) in expected.items():
        got = indices[name]["peak_deceleration"]
        # Within SALib's own 95 % confidence half-width (its bootstrap at N = 4096), and
        # 0.005 for the Monte Carlo's error (4e6 draws: about 1e-3) and rounding.
        assert abs(got["S1"] - s1) <= got["S1_conf"] + 0.005, (name, got, s1)
        assert abs(got["ST"] - st) <= got["ST_conf"] + 0.005, (name, got, st)
    for name in ("e", "mass"):
        got = indices[name]["peak_deceleration"]
        # Exactly no effect: changing e or mass alone leaves every case's value as it
        # was, so the estimators' differences are 0 to the last bit (1e-12: sums of
        # 24,576 values).
        assert abs(got["S1"]) < 1e-12
        assert abs(got["ST"]) < 1e-12
    assert json.loads((out / "sensitivity.json").read_text())["indices"] == indices
    assert (out / "sensitivity.png").stat().st_size > 10_000
    # A rerun resumes: nothing is computed again, the indices are the same.
    assert main(["sensitivity", str(study), "--samples", "4096", "--out", str(out),
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["computed"] == 0
    assert again["indices"] == indices


@pytest.mark.parametrize(("args", "text", "says"), [
    (["--samples", "1000"], STUDY,
     "--samples 1000: give a power of 2 from 2 to 1,048,576 (a Sobol' sequence is "
     "balanced only at 2^n), e.g. 512 or 1024"),
    # (a reviewer) above the largest, it suggested 1073741824 or 2147483648: the allowed
    # values are suggested only.
    (["--samples", "1073741824"], STUDY,
     "--samples 1073741824: give a power of 2 from 2 to 1,048,576 (a Sobol' sequence is "
     "balanced only at 2^n), e.g. 524288 or 1048576"),
    (["--samples", "1048575"], STUDY, "2^n), e.g. 524288 or 1048576"),
    (["--samples", "0"], STUDY, "2^n), e.g. 2 or 4"),
    (["--seed", "-1"], STUDY, "--seed -1: give a whole number from 0"),
    ([], STUDY.replace('e = { from = 0.05, to = 0.3 }', 'e = [0.1, 0.2]'),
     "[vary] e: crashfmu sensitivity takes ranges: write { from = ..., to = ... }"),
    ([], STUDY + "[design]\nkind = \"lhs\"\nsamples = 8\n",
     "[design]: has no meaning for crashfmu sensitivity"),
    ([], STUDY.replace('"t_max"]', '"t_mx"]'),
     "metrics: t_mx: no such metric of closed-form; did you mean t_max?"),
])
def test_a_mistake_is_one_line_and_nothing_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], text: str,
        says: str) -> None:
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "out"
    assert main(["sensitivity", str(study), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("crashfmu sensitivity: ")
    assert says in err, err
    assert not out.exists()


@pytest.mark.slow
def test_the_shipped_restraints_study_runs_on_the_native_system(
        tmp_path: Path, native_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """studies/sensitivity_restraints.toml at a small N, on 2 workers: the peak belt
    force of a load-limited belt is its load limit, so the limit carries all of that
    metric's variance and the other four none."""
    out = tmp_path / "out"
    shutil.copytree(native_dir, out / "fmus-native",
                    ignore=lambda _, names: [n for n in names
                                             if not n.endswith((".fmu", ".ssp"))])
    assert main(["sensitivity", str(ROOT / "studies" / "sensitivity_restraints.toml"),
                 "--samples", "64", "--workers", "2", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["cases"] == 64 * 7
    assert summary["failed"] == 0
    force = {p: found["belt_peak_force"] for p, found in summary["indices"].items()}
    # Each limited case's peak is the limit itself (the webbing yields at it): a case
    # that changes any other parameter alone has the same peak to the bit, so their
    # estimators' differences are 0 exactly (1e-9: rounding of the sums). The limit's
    # own indices are estimates of 1 at N = 64: within their 95 % half-width.
    for name in ("belt.stiffness", "belt.slack", "airbag.fire_time", "airbag.vent_force"):
        assert abs(force[name]["S1"]) < 1e-9, name
        assert abs(force[name]["ST"]) < 1e-9, name
    limit = force["belt.load_limit"]
    assert abs(limit["ST"] - 1.0) <= limit["ST_conf"]
    assert abs(limit["S1"] - 1.0) <= limit["S1_conf"]
