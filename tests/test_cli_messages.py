"""What the command line (crashfmu.cli) says besides its results: units that do not lie,
warnings for choices it would otherwise make silently, progress in long runs, help that
points on, and refusals that leave no folder behind (first met by a newcomer, issue
[polish]). Each test runs the real command (or the real FMU) and reads what a user reads."""

from __future__ import annotations

import json
import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from crashfmu.cli import main
from crashfmu.paper.closed_form import Inversion
from crashfmu.units import FASTEST_STANDARD_TEST, KMH, PLAUSIBLE_BARE

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "examples" / "pulses" / "SYNTH56"


def _status(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as done:  # argparse exits by itself
        return int(done.code or 0)


# ---------------------------------------------------------------- 3: speeds meant in km/h
def test_the_bare_speed_limit_is_just_above_the_fastest_standard_test() -> None:
    # FMVSS 301's 80 km/h rear impact is the fastest standard test; 56 km/h written as a
    # bare 56 (56 m/s, 202 km/h) is far over the warning's limit, the 80 km/h test itself
    # (22.2 m/s) under it.
    assert pytest.approx(80 * KMH) == FASTEST_STANDARD_TEST
    assert FASTEST_STANDARD_TEST < PLAUSIBLE_BARE["speed"] < 56.0


@pytest.mark.parametrize(("speed", "warned"), [
    ("56", True), ("35", True), ("26", True), ("22", False), ("15.56", False),
    ("56km/h", False), ("200km/h", False)])
def test_a_bare_speed_faster_than_any_standard_test_warns(
        speed: str, warned: bool, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["invert", "--speed", speed]) == 0
    err = capsys.readouterr().err
    assert ("faster than any standard crash test" in err) == warned, err
    if warned:
        assert f"write {speed}km/h" in err


def test_system_warns_about_a_bare_vehicle_speed(fmu_dir: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    ssp = str(fmu_dir / "BeltedOccupantTwoWay.ssp")
    assert main(["system", ssp, "--set", "vehicle.speed=56", "--stop", "20ms",
                 "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert "vehicle.speed = 56 has no unit" in err
    assert "write 56km/h" in err
    assert "set: vehicle.speed = 56 m/s (201.6 km/h)" in out  # 16: the values set, echoed


@pytest.mark.slow
def test_the_engines_agree_on_the_clip_at_56_m_per_s(fmu_dir: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    # At 56 m/s the occupant moves into the belt faster than load_limit / damping (18 m/s
    # in the bound system) for almost all the time the limiter yields: the damper alone
    # exceeds the limit. The old limiter lost the limit there (0 g under Jacobi against
    # 17.4 g resolved, issue 29); the limiter in series with the webbing holds it, so every
    # engine and scheme gives the held limit's clip, 18 kN / 77.7 kg = 23.62 g by hand.
    ssp = str(fmu_dir / "BeltedOccupantTwoWay.ssp")
    held = 18e3 / 77.7 / 9.80665
    for engine, scheme in (("libcosim", "jacobi"), ("fmpy", "jacobi"), ("fmpy", "resolved")):
        assert main(["system", ssp, "--set", "vehicle.speed=56", "--engine", engine,
                     "--scheme", scheme, "--json", "--out", str(tmp_path / engine)]) == 0
        out, err = capsys.readouterr()
        assert "load_limit / damping" not in err
        clip = json.loads(out)["metrics"]["occupant_clip_3ms"]["value"]
        # Held at the limit for far longer than 3 ms: the clip is the limit, to round-off.
        assert clip == pytest.approx(held, rel=1e-9), (engine, scheme)


# ----------------------------------------------------------------- 8: a coarse system step
def test_a_coarse_system_step_warns_and_the_default_does_not(
        fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ssp = str(fmu_dir / "BeltedOccupantTwoWay.ssp")
    assert main(["system", ssp, "--step", "10ms", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "the step 10 ms is coarse for this run" in err
    assert "take --step 0.5ms or less" in err
    assert main(["system", ssp, "--out", str(tmp_path / "b")]) == 0
    assert "warning" not in capsys.readouterr().err


# -------------------------------------------------------------- 16: system help and options
def test_system_help_lists_the_parameters_and_takes_stop_time(
        fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _status(["system", "--help"]) == 0
    out = capsys.readouterr().out
    for name in ("belt.: slack [m], stiffness [N/m]", "occupant.: mass [kg]",
                 "vehicle.: mass [kg], speed [m/s], x_max [m]", "docs/systems.md"):
        assert name in out
    assert main(["system", str(fmu_dir / "BeltedOccupantOneWay.ssp"), "--stop-time", "30ms",
                 "--set", "belt.slack=40mm", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "set: belt.slack = 40 mm" in out
    rows = np.genfromtxt(tmp_path / "BeltedOccupantOneWay.csv", delimiter=",", names=True)
    assert rows["time_s"][-1] == pytest.approx(0.03)


def test_sweep_help_points_to_the_study_docs(capsys: pytest.CaptureFixture[str]) -> None:
    assert _status(["sweep", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "docs/studies.md" in out
    assert "crashfmu examples writes them out" in out
    assert (ROOT / "docs" / "studies.md").is_file()


# --------------------------------------------------------- 15: one convention for people
def test_metrics_print_ms_mm_and_km_per_h_and_json_stays_si(
        capsys: pytest.CaptureFixture[str]) -> None:
    csv = str(ROOT / "examples" / "pulses" / "synthetic_56kmh.csv")
    assert main(["metrics", csv, "--speed", "56km/h"]) == 0
    lines = {ln.split()[0]: ln.split() for ln in capsys.readouterr().out.splitlines()[2:]}
    assert lines["t_m"][2] == "ms"
    assert lines["dynamic_crush"][2] == "mm"
    assert "(56 km/h)" in " ".join(lines["v0"])
    assert main(["metrics", csv, "--speed", "56km/h", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)["metrics"]
    assert data["t_m"]["unit"] == "s"
    assert data["dynamic_crush"]["unit"] == "m"
    # The same number in both: mm in the table, m in the JSON (6 digits printed).
    assert float(lines["dynamic_crush"][1]) == pytest.approx(
        data["dynamic_crush"]["value"] * 1e3, rel=1e-5)


# ----------------------------------------------------------- 2: units that cannot be right
def _pulse_csv(path: Path, time_title: str, time_factor: float, accel_title: str,
               accel_factor: float) -> Path:
    """The closed-form pulse of 1500 kg at 56 km/h, written in the units given: time in s
    times ``time_factor``, acceleration in m/s2 times ``accel_factor``."""
    inversion = Inversion(mass=1500.0, speed=56 * KMH, x_max=0.65, e=0.15)
    t = np.linspace(0.0, 1.2 * float(inversion.t_end), 1500)
    a = inversion.history(t).to_records()["a"]
    path.write_text(f"{time_title},{accel_title}\n" + "".join(
        f"{ti * time_factor:.9g},{ai * accel_factor:.9g}\n" for ti, ai in zip(t, a,
                                                                             strict=True)))
    return path


def test_a_time_axis_no_crash_record_has_is_refused_with_the_likely_unit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ms_as_s = _pulse_csv(tmp_path / "a.csv", "time [s]", 1e3, "a [m/s2]", 1.0)
    assert main(["metrics", str(ms_as_s), "--speed", "56km/h"]) == 2
    err = capsys.readouterr().err
    assert "the time is likely in ms" in err
    assert "'time [ms]'" in err
    s_as_ms = _pulse_csv(tmp_path / "b.csv", "time", 1.0, "a [m/s2]", 1.0)
    assert main(["metrics", str(s_as_ms), "--speed", "56km/h", "--time-unit", "ms"]) == 2
    err = capsys.readouterr().err
    assert "the time is likely in s (" in err
    assert "say so with --time-unit s" in err
    good = _pulse_csv(tmp_path / "c.csv", "time [ms]", 1e3, "a [m/s2]", 1.0)
    assert main(["metrics", str(good), "--speed", "56km/h"]) == 0
    capsys.readouterr()
    # A record in the unit its header states, too short in any unit: the hint to state
    # 's' (in a header that said 's') gave a length of "2.9 s" that no file had.
    short = tmp_path / "short.csv"
    short.write_text("time [s],acc [g]\n0,0\n0.001,-5\n0.002,-10\n0.0029,-3\n")
    assert main(["metrics", str(short), "--speed", "56km/h"]) == 2
    err = capsys.readouterr().err
    assert "the record lasts 0.0029 s (from 0 s to 0.0029 s), and a crash record lasts " \
           "between 5 ms and 10 s; read in the unit it states (s), it is no whole crash " \
           "record: give the record from before the impact to after the pulse" in err, err
    assert "likely" not in err
    given = tmp_path / "given.csv"  # the unit from --time-unit: said as that, not "states"
    given.write_text("time,acc [g]\n0,0\n0.001,-5\n0.002,-10\n0.0029,-3\n")
    assert main(["metrics", str(given), "--speed", "56km/h", "--time-unit", "s"]) == 2
    assert "; read in --time-unit's unit (s), it is no whole crash record" in \
        capsys.readouterr().err
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize(("title", "factor", "slip"), [
    ("a [m/s2]", 1.0 / 9.80665, "the acceleration is likely in g, not m/s2"),
    ("a [g]", 1.0, "the acceleration is likely in m/s2, not g")])
def test_a_delta_v_no_crash_at_v0_has_warns_with_the_likely_slip(
        tmp_path: Path, title: str, factor: float, slip: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    csv = _pulse_csv(tmp_path / "p.csv", "time [ms]", 1e3, title, factor)
    assert main(["metrics", str(csv), "--speed", "56km/h"]) == 0
    err = capsys.readouterr().err
    assert "against an impact speed of 15.56 m/s" in err
    assert slip in err


# ------------------------------------------------------- 4: the acceleration column by name
def test_fmpys_own_csv_is_read_by_its_acceleration_column(
        crashpulse: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The README's fmpy command line: columns time, x, v, a, crush, F, phase.
    out = tmp_path / "crash.csv"
    done = subprocess.run([str(Path(sys.executable).parent / "fmpy"), "simulate",
                           str(crashpulse), "--start-values", "speed", "10",
                           "--output-file", str(out)], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0, done.stderr
    assert out.read_text().splitlines()[0].startswith('"time","x","v","a"')
    assert main(["metrics", str(out), "--time-unit", "s", "--accel-unit", "m/s2",
                 "--speed", "10", "--json"]) == 0
    captured = capsys.readouterr()
    assert "took column 3 ('a') as the acceleration" in captured.err
    metrics = json.loads(captured.out)["metrics"]
    # CrashPulse at 10 m/s with x_max 0.636 m: the closed form's crush, to the 0.2 ms
    # sampling of fmpy's default output interval (1e-4 relative is two orders above it).
    assert metrics["dynamic_crush"]["value"] == pytest.approx(0.636, rel=1e-4)
    # A header that names no acceleration: column 1, and a refusal that points to
    # --accel-column with the columns there are.
    renamed = tmp_path / "renamed.csv"
    renamed.write_text(out.read_text().replace('"a"', '"acc_z_unknown"', 1))
    assert main(["metrics", str(renamed), "--time-unit", "s", "--accel-unit", "m/s2",
                 "--speed", "10"]) == 2
    err = capsys.readouterr().err
    assert "--accel-column" in err
    assert "time, x, v, acc_z_unknown" in err


# ------------------------------------------------------------ 11: an ambiguous --channel
@pytest.mark.parametrize("channel", ["AC", "X", "VEHC"])
def test_an_ambiguous_channel_lists_the_candidates(channel: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["metrics", str(SAMPLE), "--channel", channel]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "is in 2 channel codes" in err
    assert "10VEHCCG0000ACXP" in err
    assert "10VEHCCG0000ACXD" in err


def test_a_channel_that_names_one_code_is_read(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["metrics", str(SAMPLE), "--channel", "ACXP", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["channel"].endswith("ACXP")


# -------------------------------------------------- 10: how a command line is written wrong
@pytest.mark.parametrize(("argv", "said"), [
    (["invert", "--speed", "50", "km/h"], "write a number and its unit without a space, "
                                           "e.g. 50km/h (see crashfmu invert --help)"),
    (["invert", "--speed", "1e400"], "speed = '1e400' is not a finite number"),
    (["invert", "--speed", "-56km/h"], "speed = -15.5556 m/s is not allowed"),
    (["compare", "--bogus"], "unrecognized arguments: --bogus (see crashfmu compare --help)"),
    (["invert", "--plot", "out.txt"], "--plot out.txt: the suffix '.txt' is not a figure "
                                       "format"),
])
def test_command_line_mistakes_say_what_to_write(argv: list[str], said: str) -> None:
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", *argv],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stdout == ""  # invert --plot out.txt: refused before the table
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert said in done.stderr.replace("-15.555555555555557", "-15.5556")


# ------------------------------------------------------- 9: refusals leave no empty folder
@pytest.mark.parametrize("argv", [
    ["system", "{ssp}", "--scheme", "resolved"],
    ["system", "{ssp}", "--step", "1e-10"],
    ["compare", "--step", "1e-9"],
])
def test_a_refused_run_leaves_no_empty_out_folder(argv: list[str], fmu_dir: Path,
                                                  tmp_path: Path) -> None:
    out = tmp_path / "deep" / "out"
    filled = [a.replace("{ssp}", str(fmu_dir / "BeltedOccupantTwoWay.ssp")) for a in argv]
    assert _status([*filled, "--out", str(out)]) == 2
    assert not out.exists()
    # A folder that was there before is left as it was, empty or not.
    out.mkdir(parents=True)
    assert _status([*filled, "--out", str(out)]) == 2
    assert out.is_dir()


# ------------------------------------------- 6: a long comparison is announced and shown
def test_a_long_comparison_says_how_long_and_shows_progress(crashpulse: Path,
                                                            tmp_path: Path) -> None:
    # --speed 0.1 m/s: t_end 11.6 s, 1.7e5 steps of 0.1 ms. The estimate comes before any
    # work; the bar on a terminal (a pty here) as it runs. Stopped by its pid once seen.
    main_fd, child_fd = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "crashfmu.cli", "compare", "--fmu", str(crashpulse),
         "--speed", "0.1", "--out", str(tmp_path)],
        stdout=subprocess.DEVNULL, stderr=child_fd, start_new_session=True)
    os.close(child_fd)
    seen = b""
    deadline = time.monotonic() + 60
    try:
        while b"FMU, simulated time" not in seen and time.monotonic() < deadline:
            ready, _, _ = select.select([main_fd], [], [], 1.0)
            if ready:
                seen += os.read(main_fd, 4096)
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=30)
        os.close(main_fd)
    text = seen.decode(errors="replace")
    assert "1.73e+05 steps (17.34 s at a step of 0.1 ms) take about 17 s here" in text
    assert "FMU, simulated time" in text


def test_a_comparison_past_the_limit_is_refused_with_its_size(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--step", "1e-7", "--stop-time", "1s"]) == 2
    err = capsys.readouterr().err
    assert "1e+07 steps is more than the harness runs (2e+06, about 3 minutes)" in err


def test_the_progress_callback_follows_the_fmus_time(crashpulse: Path) -> None:
    from crashfmu.model.parameters import CrashParameters
    from crashfmu.verify.harness import run_comparison

    seen: list[float] = []
    comparison = run_comparison(crashpulse, CrashParameters(), step=1e-4, progress=seen.append)
    assert len(seen) > 100  # about a thousand calls over 1628 steps
    assert np.all(np.diff(seen) >= 0)
    assert seen[-1] == comparison.stop_time


# ------------------------------------------------------------ 12: a refusal logged once
def test_a_refused_parameter_is_logged_once(crashpulse: Path) -> None:
    # In a child process: after such a run the host sometimes aborts at exit (a known
    # defect, see test_readme), which must not take the test session with it.
    done = subprocess.run([sys.executable, "-c", "from fmpy import simulate_fmu\n"
                           f"simulate_fmu({str(crashpulse)!r}, start_values={{'e': 1.5}}, "
                           "debug_logging=True)"], capture_output=True, text=True,
                          check=False, timeout=120)
    printed = [ln for ln in done.stdout.splitlines() if "[ERROR]" in ln]
    assert len(printed) == 2  # the initialisation, and the first step refused
    assert "refused its parameters: e = 1.5 is not allowed" in printed[0]
    assert "refused the step at t = 0.0 s" in printed[1]
    assert printed[0] != printed[1]


# -------------------------------------------------------------- 17: the shipped examples
def test_examples_writes_the_studies_and_pulses_and_keeps_what_is_there(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["examples", "--out", str(tmp_path)]) == 0
    assert "files written" in capsys.readouterr().out
    for name in ("studies/restitution_over_speed.toml", "examples/pulses/synthetic_56kmh.csv",
                 "examples/pulses/SYNTH56/SYNTH56.mme"):
        assert (tmp_path / name).read_bytes() == (ROOT / name).read_bytes()
    edited = tmp_path / "studies/restitution_over_speed.toml"
    edited.write_text("# mine\n")
    assert main(["examples", "--out", str(tmp_path)]) == 0
    assert "0 files written" in capsys.readouterr().out
    assert edited.read_text() == "# mine\n"


def test_gitignore_covers_what_the_commands_write() -> None:
    ignored = subprocess.run(["git", "check-ignore", "build-c/CrashPulse.fmu",
                              "out/system/x.csv", "build/x.ssp", "dist/x.whl"], cwd=ROOT,
                             capture_output=True, text=True, check=False).stdout.split()
    assert ignored == ["build-c/CrashPulse.fmu", "out/system/x.csv", "build/x.ssp",
                       "dist/x.whl"]
