"""Every study is checked whole before anything runs: a study file's mistake is one line
on stderr naming the file and the key, exit status 2, and nothing is written (no --out
folder, no study.json). Each mistake below was once run, silently wrong or a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from crashfmu.cli import main
from crashfmu.studies.study import load_study

CLOSED = """
model = "closed-form"
metrics = ["peak_deceleration", "olc"]
[fixed]
mass = 1500.0
[vary]
speed = [10.0, 12.0]
"""
PULSE = CLOSED.replace("closed-form", "CrashPulse")
SYSTEM = """
model = "BeltedOccupantOneWay.ssp"
metrics = ["occupant_peak_deceleration"]
[vary]
"vehicle.speed" = [12.0, 15.0]
"""


def _refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str) -> str:
    path = tmp_path / "study.toml"
    path.write_text(body)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err  # one line
    assert "Traceback" not in err
    assert str(path) in err, err
    assert not out.exists()  # nothing written: not even the folder
    return err


@pytest.mark.parametrize(("body", "said"), [
    # A misspelled name, with its close match (it was ignored: 2 "ok" default cases).
    (CLOSED.replace("speed =", "sped ="),
     "[vary] sped: no such parameter of closed-form; did you mean speed?"),
    (CLOSED.replace("mass =", "mas ="), "[fixed] mas: no such parameter of closed-form; "
                                        "did you mean mass?"),
    (PULSE.replace("speed =", "sped ="), "[vary] sped: no such parameter of CrashPulse; "
                                         "did you mean speed?"),
    (SYSTEM.replace('"vehicle.speed"', '"vehicle.sped"'),
     "[vary] vehicle.sped: no such parameter of BeltedOccupantOneWay.ssp; did you mean "
     "vehicle.speed?"),
    # An unknown parameter with a history metric (it was a traceback).
    (CLOSED.replace("mass =", "weight ="), "[fixed] weight: no such parameter"),
    (CLOSED.replace('"olc"', '"olcc"'), "metrics: olcc: no such metric of closed-form; "
                                        "did you mean olc?"),
    (CLOSED.replace("metrics =", "metric ="), "metric: no such key; did you mean metrics?"),
    (CLOSED.replace('"closed-form"', '"closed_form"'),
     'model: "closed_form" is not known; did you mean closed-form?'),
    # Silent coercions (2.9 became 2; a missing steps 2; "12.5" and true numbers).
    (CLOSED.replace("[10.0, 12.0]", "{ from = 10.0, to = 12.0, steps = 2.9 }"),
     "[vary] speed.steps: 2.9 is not allowed: give a whole number"),
    (CLOSED.replace("[10.0, 12.0]", "{ from = 10.0, to = 12.0 }"),
     "[vary] speed.steps: missing"),
    (CLOSED.replace("[10.0, 12.0]", "{ from = 10.0, to = 12.0, steps = 0 }"),
     "[vary] speed.steps: 0 is not allowed: give a whole number >= 1"),
    (CLOSED.replace("[10.0, 12.0]", "{ from = 10.0, to = 12.0, steps = true }"),
     "[vary] speed.steps: true is not allowed"),
    (CLOSED.replace("[10.0, 12.0]", '["12.5", 14.0]'),
     '[vary] speed[0]: "12.5" is a string; write the number without quotes (12.5)'),
    (CLOSED.replace("1500.0", "true"), "[fixed] mass: true is not a number"),
    (CLOSED.replace("[10.0, 12.0]", '["fast"]'), "[vary] speed[0]: speed = 'fast' is not "
                                                 "understood"),
    (CLOSED.replace("[10.0, 12.0]", "[10.0, 10.0]"), "[vary] speed: 10 is listed twice"),
    # Units: accepted as the command line takes them, else refused naming the key.
    (CLOSED.replace("[10.0, 12.0]", '["50 furlongs"]'), "[vary] speed[0]: speed = '50 "
                                                        "furlongs' is not understood"),
    (CLOSED.replace("1500.0", '"3m"'), "[fixed] mass: mass = '3m' is not understood"),
    # Conflicts: both fixed and varied; a derived x_max over a varied one.
    (CLOSED.replace("[vary]", "speed = 11.0\n[vary]"),
     "[vary] speed: is also in [fixed]; a parameter is either fixed or varied"),
    (CLOSED + "x_max = [0.5, 0.6]\n[derive]\nx_max = { stiffness = 8.0e5 }\n",
     "[derive] x_max: is also in [vary]"),
    # Ranges of the study's own keys, and rules it does not know (tracebacks before).
    (CLOSED + "[design]\nsamples = 0\n", "[design] samples: 0 is not allowed"),
    (CLOSED + '[design]\nkind = "sobol"\nsamples = 5\n', '[design] kind: "sobol" is not '
                                                          'known; use "lhs" or "random"'),
    (CLOSED.replace("[10.0, 12.0]", "{ from = 10.0, to = 12.0 }")
     + "[design]\nsamples = 5\nsampels = 3\n",
     "[design] sampels: no such key; did you mean samples?"),
    (CLOSED + "[design]\nsamples = 5\n", "[vary] speed: a [design] draws from ranges"),
    (CLOSED + '[derive]\nx_max = "stiff"\n', '[derive] x_max: "stiff" is not a derive '
                                             'rule crashfmu knows'),
    (CLOSED + '[derive]\ne = "papper"\n', '[derive] e: "papper" is not a derive rule'),
    (CLOSED + "[derive]\nx_max = { stiffness = -1.0 }\n",
     "[derive] x_max.stiffness: -1 N/m is not allowed"),
    (PULSE.replace("[fixed]", "step = 0.0\n[fixed]"),
     "step: 0 s is not allowed: give a time > 0 s"),
    (PULSE.replace("[fixed]", 'step = "fast"\n[fixed]'), "step: step = 'fast' is not "
                                                         "understood"),
    (CLOSED.replace("[fixed]", "step = 1e-4\n[fixed]"),
     "step: has no meaning for the closed form"),
    (CLOSED.replace("[vary]\nspeed = [10.0, 12.0]\n", ""), "[vary]: names no parameter"),
    (CLOSED.replace("[fixed]", 'backend = "native"\n[fixed]'),
     'backend: "native" does not apply: the closed form runs no FMU'),
    (PULSE.replace("[fixed]", 'backend = "pyhton"\n[fixed]'),
     'backend: "pyhton" is not known; did you mean python?'),
    ("model = [", "not a valid TOML study file"),
])
def test_a_mistake_in_a_study_file_is_one_line_naming_the_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, said: str) -> None:
    err = _refused(tmp_path, capsys, body)
    assert said in err, err


def test_values_with_units_are_read_as_the_command_line_reads_them(tmp_path: Path) -> None:
    path = tmp_path / "units.toml"
    path.write_text(CLOSED.replace("[10.0, 12.0]", '["50km/h", "36km/h"]')
                    .replace("1500.0", '"1.5t"') + 'x_max = ["636mm"]\n')
    study = load_study(path)
    assert study.vary["speed"] == [50 / 3.6, 10.0]
    assert study.fixed == {"mass": 1500.0}
    assert study.vary["x_max"] == [pytest.approx(0.636, rel=1e-15)]
    # The same study written in SI is the same study (the same --out resumes it).
    si = tmp_path / "si.toml"
    si.write_text(CLOSED.replace("[10.0, 12.0]", f"[{50 / 3.6!r}, 10.0]")
                  + "x_max = [0.636]\n")
    assert load_study(si).fingerprint() == study.fingerprint()


def test_a_derived_x_max_without_a_mass_takes_the_model_default(tmp_path: Path) -> None:
    # It was a traceback; the mass a case does not set is the model's default, as in any
    # run, so x_max = v sqrt(1500 kg / k).
    path = tmp_path / "derive.toml"
    path.write_text('model = "closed-form"\nmetrics = ["C"]\n[vary]\nspeed = [10.0, 20.0]\n'
                    '[derive]\nx_max = { stiffness = "600kN/m" }\n')
    columns, why = load_study(path).columns()
    assert list(columns["x_max"]) == pytest.approx([10.0 * 0.05, 20.0 * 0.05], rel=1e-15)
    assert list(why) == ["", ""]


@pytest.mark.parametrize(("args", "said"), [
    (["--workers", "1000"], "--workers 1000: this machine has"),
    (["--workers", "0"], "--workers 0: this machine has"),
    (["--workers", "1", "--scheduler", "tcp://127.0.0.1:1"], "give one or the other"),
    (["--max-cases", "0"], "--max-cases 0: give 1 or more"),
])
def test_a_bad_option_is_refused_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        said: str) -> None:
    path = tmp_path / "study.toml"
    path.write_text(CLOSED)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert said in err, err
    assert err.count("\n") == 1, err
    assert not out.exists()


def test_a_study_over_the_limit_is_refused_with_its_count_and_size(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 1e8 cases: refused from the count alone, before a case is laid out (it took 14 GB).
    body = CLOSED.replace("[10.0, 12.0]", "{ from = 5.0, to = 20.0, steps = 10000 }") + (
        "x_max = { from = 0.3, to = 0.9, steps = 100 }\ne = { from = 0.1, to = 0.5, "
        "steps = 100 }\n")
    err = _refused(tmp_path, capsys, body)
    assert "100,000,000 cases (about 7.2 GB of results) is more than the limit of " \
           "10,000,000; give --max-cases 100000000" in err, err
