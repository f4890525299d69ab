"""A system of someone else's FMU (``tests/foreign_oscillator.py``: a pythonfmu oscillator
stored as ``resources/Belt.fmu`` in a hand-written SSP without crashfmu's annotation):
``--set`` of any parameter with its type and unit from the model description,
``--help-system``, generic metrics checked against the recorded columns by numpy, and a
sweep of the file by path equal to single runs."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foreign_oscillator import build_oscillator, write_system

from crashfmu.cli import main


@pytest.fixture(scope="module")
def springs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("foreign")
    return write_system(build_oscillator(folder), folder / "Springs.ssp")


def _refusal(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err  # one line, no traceback
    return err


def test_help_system_lists_every_parameter_and_output(springs: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert main(["system", str(springs), "--help-system"]) == 0
    out = capsys.readouterr().out
    # Its model is the description's OscF2, not crashfmu's Belt (the file's name).
    assert "osc: OscF2, not crashfmu's" in out
    assert "    k  Real  [N/m]  start 200 (bound in the .ssp)  spring stiffness" in out
    assert "    substeps  Integer  [-]  start 4" in out
    assert "    damped  Boolean  [-]  start false" in out
    assert "    count  Integer  [-]" in out
    assert "    v  Real  [m/s]" in out


def test_help_system_shows_each_unit_once(fmu_dir: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    # crashfmu's output descriptions end in their unit (for hosts that show none); the
    # listing shows the unit in its own column, so the description's copy is left out.
    assert main(["system", str(fmu_dir / "BeltedOccupantOneWay.ssp"), "--help-system"]) == 0
    out = capsys.readouterr().out
    assert "    x  Real  [m]  displacement of the mass from first contact, toward the " \
           "barrier\n" in out
    assert "    F  Real  [N]  belt tension >= 0: pulls the occupant rearward and the vehicle " \
           "forward\n" in out
    # A bracket that is not the unit shown stays (the phase's description has none).
    assert "    phase  Integer  [-]  0 free, 1 loading, 2 unloading or reloading\n" in out
    assert "[m/s]  velocity of the mass, positive toward the barrier [m/s]" not in out


def test_set_prints_a_boolean_as_it_was_written(springs: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["system", str(springs), "--engine", "fmpy", "--stop", "1ms", "--out",
                 str(tmp_path), "--set", "osc.damped=true", "--set", "osc.substeps=8"]) == 0
    out = capsys.readouterr().out
    # A Boolean is true or false, not the 1 the run hands the FMU; an Integer a number.
    assert "  set: osc.damped = true\n" in out
    assert "  set: osc.substeps = 8\n" in out


def test_set_refuses_in_one_line_what_the_description_does_not_allow(
        springs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ssp = str(springs)
    unknown = _refusal(capsys, "system", ssp, "--set", "osc.kk=3")
    assert "did you mean osc.k?" in unknown
    assert "it has osc.k, osc.m, osc.x0, osc.substeps, osc.damped" in unknown
    assert "a stiffness" not in unknown
    assert "not understood" in _refusal(capsys, "system", ssp, "--set", "osc.k=3km/h")
    assert "is an Integer; write a whole number" in _refusal(
        capsys, "system", ssp, "--set", "osc.substeps=2.5")
    assert "is Boolean; write true or false" in _refusal(
        capsys, "system", ssp, "--set", "osc.damped=maybe")
    assert "records no osc.a" in _refusal(capsys, "system", ssp, "--metric", "max(osc.a)")
    assert "write max(COMPONENT.VARIABLE)" in _refusal(capsys, "system", ssp, "--metric",
                                                       "peak(osc.x)")


def _run(springs: Path, out: Path, *options: str, name: str = "Springs"
         ) -> tuple[dict[str, np.ndarray], Any]:
    assert main(["system", str(springs), "--engine", "fmpy", "--scheme", "resolved",
                 "--json", "--out", str(out), *options]) == 0
    with (out / f"{name}.csv").open() as f:
        rows = list(csv.reader(f))
    columns = {name.split(" [")[0]: np.array([float(r[i]) for r in rows[1:]])
               for i, name in enumerate(rows[0])}
    return columns, json.loads((out / f"{name}.json").read_text())


def test_set_of_any_type_and_generic_metrics_are_the_recorded_columns(
        springs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base, _ = _run(springs, tmp_path / "base")
    columns, payload = _run(springs, tmp_path / "set", "--set", "osc.k=3kN/m",
                            "--set", "osc.damped=true", "--set", "osc.substeps=8",
                            "--set", "osc.x0=50mm",
                            "--metric", "max(osc.x)", "--metric", "min(osc.v)",
                            "--metric", "final(osc.count)", "--metric", "at(50ms, osc.v)",
                            "--metric", "at(0.01234, osc.x)")
    capsys.readouterr()
    assert payload["parameters"] == {"osc.k": 3000.0, "osc.damped": 1.0,
                                     "osc.substeps": 8.0, "osc.x0": 0.05}
    # The values took effect: the run starts at x0, and (stiffer, damped) differs.
    assert columns["osc.x"][0] == 0.05
    assert base["osc.x"][0] == 0.1
    x, v, t = columns["osc.x"], columns["osc.v"], columns["time"]
    # Undamped, the oscillator would keep its amplitude: damped, it loses it
    # (omega = sqrt(3000/2) = 38.7 rad/s, 2 zeta omega = 2/s: about 33 % in 0.2 s).
    assert np.max(np.abs(x[t > 0.15])) < 0.9 * 0.05
    metrics = payload["metrics"]
    # The CSV has 12 significant digits; the JSON the doubles: 1e-10 relative covers that.
    assert metrics["max(osc.x)"]["value"] == pytest.approx(np.max(x), rel=1e-10)
    assert metrics["min(osc.v)"]["value"] == pytest.approx(np.min(v), rel=1e-10)
    assert metrics["final(osc.count)"]["value"] == 2000  # 0.2 s of 0.1 ms steps
    assert metrics["at(50ms,osc.v)"]["value"] == pytest.approx(v[500], rel=1e-10)
    assert metrics["at(0.01234,osc.x)"]["value"] == pytest.approx(
        np.interp(0.01234, t, x), rel=1e-10)
    assert {n: m["unit"] for n, m in metrics.items()} == {
        "max(osc.x)": "m", "min(osc.v)": "m/s", "final(osc.count)": "",
        "at(50ms,osc.v)": "m/s", "at(0.01234,osc.x)": "m"}
    # No role metric applies, and the note says why rather than listing them as none.
    assert any("no occupant or restraint metrics apply" in n for n in payload["notes"])


STUDY = """model = "../systems/Springs.ssp"
metrics = ["min(osc.v)", "at(50ms, osc.x)", "final(osc.count)", "max(osc.x)"]
stop = "100ms"
[fixed]
"osc.damped" = 1
[vary]
"osc.k" = ["100N/m", "0.4kN/m"]
"osc.substeps" = [2, 8]
"""


def test_a_sweep_of_a_system_file_by_path_equals_single_runs(
        springs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq

    (tmp_path / "systems").mkdir()
    ssp = tmp_path / "systems" / "Springs.ssp"
    ssp.write_bytes(springs.read_bytes())
    (tmp_path / "studies").mkdir()
    study = tmp_path / "studies" / "springs.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--workers", "1", "--out", str(out)]) == 0
    assert "(its own FMUs)" in capsys.readouterr().out.replace(f"{ssp}, ", "(")
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 4
    assert {r["status"] for r in rows} == {"ok"}
    metrics = ["min(osc.v)", "at(50ms,osc.x)", "final(osc.count)", "max(osc.x)"]
    for row in rows:
        single = tmp_path / f"single-{row['case_id']}"
        _, payload = _run(ssp, single, "--stop", "100ms", "--set", "osc.damped=true",
                          "--set", f"osc.k={row['osc.k']!r}",
                          "--set", f"osc.substeps={int(row['osc.substeps'])}",
                          *(f"--metric={m}" for m in metrics))
        # The same master, scheme (resolved), step and FMU on both sides: the same
        # arithmetic, so equal to the last bit (tolerance 0).
        assert {m: row[m] for m in metrics} == {
            m: payload["metrics"][m]["value"] for m in metrics}
    assert len({r["min(osc.v)"] for r in rows}) == 4  # every case its own values
    # The fingerprint holds the file's bytes: a changed file is another study.
    import zipfile

    fmu = tmp_path / "Osc.fmu"
    with zipfile.ZipFile(springs) as archive:
        fmu.write_bytes(archive.read("resources/Belt.fmu"))
    write_system(fmu, ssp, k=250.0)  # the same FMU, another bound k
    capsys.readouterr()
    assert main(["sweep", str(study), "--workers", "1", "--out", str(out)]) == 2
    assert "holds the results of another study" in capsys.readouterr().err


def test_a_study_of_a_system_file_refuses_what_it_cannot_run(
        springs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "systems").mkdir()
    (tmp_path / "systems" / "Springs.ssp").write_bytes(springs.read_bytes())
    study = tmp_path / "springs.toml"

    def refused(text: str) -> str:
        study.write_text(text.replace("../systems/", "systems/"))
        assert main(["sweep", str(study), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        return err

    assert "no such system file" in refused(STUDY.replace("Springs.ssp", "Nope.ssp"))
    assert "records: osc.x, osc.v, osc.count" in refused(
        STUDY.replace("max(osc.x)", "max(osc.a)"))
    assert "no such parameter" in refused(STUDY.replace('"osc.k"', '"osc.kk"'))
    assert "does not apply" in refused('backend = "native"\n' + STUDY)
    assert "[vary] pulse: drives a vehicle of the project's own one-way systems" in \
        refused(STUDY + 'pulse = ["nhtsa:10146"]\n')


SLED_STUDY = """model = "Sled.ssp"
metrics = ["occupant_excursion", "strap_peak_force", "occupant_peak_deceleration",
           "max(dummy.x)"]
[roles]
vehicle = "car"
occupant = "dummy"
restraint = "strap"
[vary]
"strap.k" = ["30kN/m", "60kN/m"]
"""


def test_roles_declared_in_a_study_give_the_occupant_and_restraint_metrics(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq
    from foreign_oscillator import build_sled

    ssp = build_sled(tmp_path)
    study = tmp_path / "sled.toml"
    study.write_text(SLED_STUDY)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--workers", "1", "--out", str(out)]) == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert {r["status"] for r in rows} == {"ok"}
    for row in rows:
        columns, _ = _run(ssp, tmp_path / f"single-{row['case_id']}", "--set",
                          f"strap.k={row['strap.k']!r}", name="Sled")
        # The metrics' definitions, on the recorded columns (12 digits in the CSV: 1e-10
        # relative covers that).
        assert row["occupant_excursion"] == pytest.approx(
            np.max(columns["dummy.x"] - columns["car.x"]), rel=1e-10)
        assert row["strap_peak_force"] == pytest.approx(np.max(columns["strap.F"]),
                                                        rel=1e-10)
        assert row["occupant_peak_deceleration"] == pytest.approx(
            np.max(-columns["dummy.a"]) / 9.80665, rel=1e-10)
        assert row["max(dummy.x)"] == pytest.approx(np.max(columns["dummy.x"]), rel=1e-10)
    assert rows[0]["strap_peak_force"] != rows[1]["strap_peak_force"]
    capsys.readouterr()
    # Without the roles the same system has no occupant metrics, and says which it has.
    study.write_text(SLED_STUDY.split("[roles]", maxsplit=1)[0]
                     + '[vary]\n"strap.k" = [3e4]\n')
    assert main(["sweep", str(study), "--out", str(tmp_path / "o2")]) == 2
    assert "occupant_excursion: no such metric of Sled.ssp (its metrics: none by role" in \
        capsys.readouterr().err
    study.write_text(SLED_STUDY.replace('occupant = "dummy"', 'occupant = "belt"'))
    assert main(["sweep", str(study), "--out", str(tmp_path / "o3")]) == 2
    assert "sled.toml: [roles] occupant: 'belt' is not a component of Sled (its " \
        "components: car, dummy, strap)" in capsys.readouterr().err


def test_optimize_searches_a_system_file_by_path(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from foreign_oscillator import build_sled

    ssp = build_sled(tmp_path)
    study = tmp_path / "opt.toml"
    study.write_text(SLED_STUDY.split("[vary]", maxsplit=1)[0].replace(
        '"occupant_excursion", ', "")
        + '[vary]\n"strap.k" = { from = "20kN/m", to = "80kN/m" }\n'
        + '[objective]\nminimize = "occupant_peak_deceleration"\n'
        + '[constraints]\noccupant_excursion = { max = "0.6m" }\n'
        + '[optimizer]\nmethod = "differential-evolution"\nseed = 1\nbudget = 10\n'
          'popsize = 2\n')
    out = tmp_path / "out"
    assert main(["optimize", str(study), "--workers", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    best = json.loads((out / "optimize.json").read_text())["best"]
    k = best["parameters"]["strap.k"]["value"]
    assert 2e4 <= k <= 8e4
    assert best["metrics"]["occupant_excursion"]["value"] <= 0.6
    assert best["metrics"]["max(dummy.x)"]["unit"] == "m"
    # The best candidate's metrics are a single run's, on its recorded columns.
    columns, _ = _run(ssp, tmp_path / "single", "--set", f"strap.k={k!r}", name="Sled")
    assert best["metrics"]["occupant_peak_deceleration"]["value"] == pytest.approx(
        np.max(-columns["dummy.a"]) / 9.80665, rel=1e-10)
    assert best["metrics"]["max(dummy.x)"]["value"] == pytest.approx(
        np.max(columns["dummy.x"]), rel=1e-10)


def test_a_study_of_a_shipped_system_reports_metrics_of_its_outputs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq

    study = tmp_path / "s.toml"
    study.write_text('model = "BeltedOccupantTwoWay.ssp"\n'
                     'metrics = ["occupant_excursion", "max(occupant.x)", '
                     '"at(60ms, belt.F)", "min(vehicle.v)"]\n'
                     '[vary]\n"belt.slack" = ["10mm", "40mm"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--workers", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    (built,) = out.glob("fmus*/BeltedOccupantTwoWay.ssp")  # the study's own build
    units = json.loads((out / "study.json").read_text())["units"]
    assert [units[m] for m in ("max(occupant.x)", "at(60ms,belt.F)", "min(vehicle.v)")] \
        == ["m", "N", "m/s"]
    metrics = ["occupant_excursion", "max(occupant.x)", "at(60ms,belt.F)", "min(vehicle.v)"]
    for row in pq.read_table(out / "results.parquet").to_pylist():
        assert row["status"] == "ok"
        single = tmp_path / f"single-{row['case_id']}"
        assert main(["system", str(built), "--scheme", "resolved", "--json", "--out",
                     str(single), "--set", f"belt.slack={row['belt.slack']!r}",
                     *(f"--metric={m}" for m in metrics[1:])]) == 0
        payload = json.loads(capsys.readouterr().out)
        # The same build, engine and scheme: the same numbers (tolerance 0).
        assert {m: row[m] for m in metrics} == {
            m: payload["metrics"][m]["value"] for m in metrics}
    assert "max(occupant.q): no such metric" in _refusal(
        capsys, "sweep", str(_rewrite(study, "max(occupant.x)", "max(occupant.q)")),
        "--out", str(tmp_path / "o2"))


def _rewrite(path: Path, old: str, new: str) -> Path:
    path.write_text(path.read_text().replace(old, new))
    return path


ROLES_ANNOTATION = """    <ssd:Annotations>
      <ssc:Annotation type="org.crashfmu.system">
        <cf:System xmlns:cf="urn:crashfmu:system:1">
          <cf:Role element="car" role="vehicle"/>
          <cf:Role element="dummy" role="occupant"/>
          <cf:Role element="strap" role="restraint"/>
        </cf:System>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>"""


def test_roles_given_to_crashfmu_system_or_in_its_annotation_give_role_metrics(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import zipfile

    ssp = build_sled_at(tmp_path)
    roles = ["--role", "vehicle=car", "--role", "occupant=dummy", "--role",
             "restraint=strap"]
    columns, payload = _run(ssp, tmp_path / "given", *roles, name="Sled")
    metrics = payload["metrics"]
    assert metrics["occupant_excursion"]["value"] == pytest.approx(
        np.max(columns["dummy.x"] - columns["car.x"]), rel=1e-10)
    assert metrics["strap_peak_force"]["value"] == pytest.approx(
        np.max(columns["strap.F"]), rel=1e-10)
    assert metrics["strap_peak_force"]["unit"] == "N"
    # No mass and speed of the occupant's own: its energy split is none, and says why.
    assert metrics["ride_down_efficiency"]["value"] is None
    assert any("(dummy) gives no mass and initial speed: there is no energy to share out" in n
               for n in payload["notes"])
    assert not any("no occupant or restraint metrics apply" in n for n in payload["notes"])
    # The same roles in the crashfmu annotation of the .ssp: the same metrics.
    annotated = tmp_path / "Annotated.ssp"
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(annotated, "w") as target:
        for name in source.namelist():
            data = source.read(name)
            if name == "SystemStructure.ssd":
                data = data.decode().replace("  </ssd:System>", ROLES_ANNOTATION).encode()
            target.writestr(name, data)
    _, again = _run(annotated, tmp_path / "annotated", name="Sled")
    assert again["metrics"] == metrics
    assert "--role occupant: 'belt' is not a component of Sled" in _refusal(
        capsys, "system", str(ssp), "--role", "occupant=belt")


def build_sled_at(folder: Path) -> Path:
    from foreign_oscillator import build_sled

    return build_sled(folder)
