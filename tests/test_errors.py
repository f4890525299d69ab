"""crashfmu.errors: one family for every refusal (the CLI prints only these as one line)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from crashfmu import CrashParameters, Inversion
from crashfmu.errors import CrashfmuError, FmuRefused, InputError
from crashfmu.fmu.runloop import RunRefusedError
from crashfmu.pulse.channel_codes import ChannelCodeError
from crashfmu.pulse.fetch import FetchError
from crashfmu.pulse.readers import PulseFileError
from crashfmu.studies.runner import StudyRunError
from crashfmu.studies.study import StudyError


def test_a_refused_parameter_is_an_input_error_and_still_a_value_error() -> None:
    with pytest.raises(InputError, match=r"mass = -1\.0 kg is not allowed"):
        Inversion(mass=-1, speed=13.89, x_max=0.636, e=0.157)
    with pytest.raises(InputError, match="e = 2"):
        CrashParameters(e=2)
    assert issubclass(InputError, ValueError)  # callers that caught ValueError keep working


@pytest.mark.parametrize("kind", [StudyError, PulseFileError, ChannelCodeError, FetchError])
def test_the_refusals_of_each_layer_are_input_errors(kind: type[Exception]) -> None:
    assert issubclass(kind, InputError)


def test_a_refusal_of_the_run_loop_is_an_fmu_refusal_with_its_rows() -> None:
    error = RunRefusedError("belt: slack = -1 m is not allowed", rows=12)
    assert isinstance(error, FmuRefused)
    assert isinstance(error, CrashfmuError)
    assert error.rows == 12
    assert str(error) == "belt: slack = -1 m is not allowed"


def test_a_study_that_could_not_run_is_in_the_family() -> None:
    assert issubclass(StudyRunError, CrashfmuError)


def _bare_raises(name: str) -> list[str]:
    """Where src/crashfmu raises the builtin ``name`` itself (file:line)."""
    import ast
    from pathlib import Path

    src = Path(__file__).parents[1] / "src" / "crashfmu"
    bare = []
    for path in sorted(src.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                called = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(called, ast.Name) and called.id == name:
                    bare.append(f"{path.relative_to(src)}:{node.lineno}")
    return bare


def test_no_refusal_of_the_library_is_a_bare_value_error() -> None:
    # The CLI prints only crashfmu's refusals as one line (a bare ValueError from a bug must
    # keep its traceback), so every refusal in src/crashfmu raises InputError or a subclass.
    assert _bare_raises("ValueError") == []


def test_the_command_line_turns_only_crashfmus_input_errors_into_exit_2() -> None:
    # A refusal through the real command: one line, exit 2, and an InputError underneath.
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "invert", "--mass=-5kg"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert "mass" in done.stderr
    assert "Traceback" not in done.stderr


def test_no_refusal_of_the_library_is_a_bare_runtime_error() -> None:
    # The CLI prints only CrashfmuError as one line and lets a RuntimeError (a bug) keep
    # its traceback, so every refusal raises a member of the family: FmuRefused,
    # BuildError, IntegrationFailed (all also RuntimeErrors), InputError or another.
    assert _bare_raises("RuntimeError") == []


def test_the_new_kinds_of_refusal_are_in_the_family_and_still_runtime_errors() -> None:
    from crashfmu.errors import BuildError, IntegrationFailed

    for kind in (BuildError, IntegrationFailed, FmuRefused):
        assert issubclass(kind, CrashfmuError)
        assert issubclass(kind, RuntimeError)  # callers that caught RuntimeError keep working


def test_the_command_line_lets_a_bug_keep_its_traceback(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # A RuntimeError that is no refusal of crashfmu's is a bug: main no longer turns it
    # into a one-line exit 1, it raises. (The subcommand's own function is replaced by one
    # that fails as a bug would; main, its parser and its handlers are the real ones.)
    from crashfmu import cli
    from crashfmu.cli import invert

    def broken(_args: object) -> int:
        raise RuntimeError("an internal bug")

    monkeypatch.setattr(invert, "_invert", broken)
    with pytest.raises(RuntimeError, match="an internal bug"):
        cli.main(["invert"])


def test_the_command_line_prints_any_crashfmu_error_in_one_line_with_exit_1(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from crashfmu import cli
    from crashfmu.cli import invert
    from crashfmu.errors import BuildError

    def refused(_args: object) -> int:
        raise BuildError("no C compiler was found")

    monkeypatch.setattr(invert, "_invert", refused)
    assert cli.main(["invert"]) == 1
    assert capsys.readouterr().err == "crashfmu invert: no C compiler was found\n"


# --- FmuRefused, alike from every engine --------------------------------------------------
#: A bound value every build of the belt refuses when it is initialised with it.
_BAD_SLACK = {"belt.slack": -1.0}
_SAID = "slack = -1.0 m is not allowed"


def _raised_in_a_process(call: str, path: Path) -> dict[str, object]:
    """What ``call`` (Python code that may use ``PATH``) raises, seen from a process of its
    own: libcosim aborted the whole process at a refusal of initialisation (a C++ exception
    through its C API), and a pythonfmu build that fmpy saw refuse may abort its process at
    exit (tests/test_readme.py); neither may take pytest with it."""
    import json
    import subprocess
    import sys

    script = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "PATH = Path(sys.argv[1])\n"
        "try:\n"
        f"    {call}\n"
        "    found = {'type': None}\n"
        "except Exception as e:\n"
        "    found = {'type': type(e).__name__, 'message': str(e), "
        "'component': getattr(e, 'component', None), 'call': getattr(e, 'call', None), "
        "'fmu_refused': 'FmuRefused' in [k.__name__ for k in type(e).__mro__]}\n"
        "print(json.dumps(found), flush=True)\n")
    done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True,
                          text=True, check=False, timeout=120)
    lines = done.stdout.strip().splitlines()
    assert lines, f"the process died before it could say: {done.stderr[-2000:]}"
    found: dict[str, object] = json.loads(lines[-1])
    return found


def _refusal_on(engine: str, ssp: Path) -> dict[str, object]:
    """What ``run_system`` raises on ``engine`` for the bad slack."""
    return _raised_in_a_process(
        "from crashfmu.systems.run import run_system; "
        f"run_system(PATH, engine={engine!r}, overrides={_BAD_SLACK!r}, stop=0.01)", ssp)


@pytest.mark.parametrize("engine", ["native", "fmpy", "libcosim"])
def test_a_refused_system_parameter_is_the_same_fmu_refusal_on_every_engine(
        native_dir: Path, engine: str) -> None:
    # Native builds run on all three engines; each refuses the belt's slack of -1 m when it
    # leaves initialisation (fmi2ExitInitializationMode fails with the model's words).
    found = _refusal_on(engine, native_dir / "BeltedOccupantTwoWay.ssp")
    assert found["fmu_refused"], found
    assert found["component"] == "belt", found
    assert found["call"] == "fmi2ExitInitializationMode", found
    assert _SAID in str(found["message"]), found
    assert str(found["message"]).startswith("belt: "), found


def test_the_python_master_says_which_pythonfmu_component_refused(fmu_dir: Path) -> None:
    # The pythonfmu build logs its refusal and returns OK from initialisation: the master
    # hears the log and says the same component and call as for a native build.
    from crashfmu.systems.master import run_python_master, system_fmus

    with (system_fmus(fmu_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus),
          pytest.raises(FmuRefused) as refused):
        run_python_master(system.with_parameters(_BAD_SLACK), fmus, stop=0.001)
    assert (refused.value.component, refused.value.call) == ("belt",
                                                             "fmi2ExitInitializationMode")
    assert _SAID in str(refused.value)


@pytest.mark.parametrize("engine", ["native", "fmpy"])
def test_a_step_the_fmu_refuses_is_the_same_fmu_refusal_on_both_engines_of_one_fmu(
        native_crashpulse: Path, engine: str) -> None:
    # An infinite external force: the native CrashPulse refuses the first fmi2DoStep.
    from crashfmu.fmu.runloop import RunRefusedError
    from crashfmu.fmu.simulate import simulate_crashpulse

    with pytest.raises(FmuRefused) as refused:
        simulate_crashpulse(native_crashpulse, f_ext=math.inf, stop_time=0.01, engine=engine)
    assert refused.value.component == "CrashPulse"
    assert refused.value.call == "fmi2DoStep"
    assert "F_ext = inf N is not allowed" in str(refused.value)
    # ... and each engine is the one asked for: fmpy ran fmpy (it ran the run loop, before)
    assert isinstance(refused.value, RunRefusedError) == (engine == "native")


def test_fmpy_ending_a_refused_run_early_is_a_refusal_not_a_short_result(
        crashpulse: Path) -> None:
    # The pythonfmu build discards the step and says it terminated; fmpy.simulate_fmu then
    # returned two rows as if the run were over.
    found = _raised_in_a_process(
        "import math; from crashfmu.fmu.simulate import simulate_crashpulse; "
        "simulate_crashpulse(PATH, f_ext=math.inf, stop_time=0.01, engine='fmpy')",
        crashpulse)
    assert found["fmu_refused"], found
    assert (found["component"], found["call"]) == ("CrashPulse", "fmi2DoStep")
    assert "F_ext = inf N is not allowed" in str(found["message"]), found


def test_crashfmu_system_says_a_refusal_of_the_fmu_in_one_line(native_dir: Path,
                                                               tmp_path: Path) -> None:
    # A .ssp that binds a value the belt refuses (written by the project's own writer):
    # the FMU refuses it, and the command says so in one line, exit 1.
    import subprocess
    import sys

    from crashfmu.registry import system_sources
    from crashfmu.systems.ssp import load_system_source
    from crashfmu.systems.ssp_writer import write_ssp

    source = next(p for p in system_sources() if p.stem == "BeltedOccupantTwoWay")
    system = load_system_source(source).with_parameters(_BAD_SLACK)
    fmus = {model: native_dir / f"{model}.fmu" for model in set(system.components.values())}
    ssp = write_ssp(system, fmus, tmp_path / "Refused.ssp")
    for engine in ("native", "fmpy", "libcosim"):
        done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system", str(ssp),
                               "--engine", engine, "--stop", "10ms", "--out",
                               str(tmp_path / engine)],
                              capture_output=True, text=True, check=False, timeout=120)
        said = [line for line in done.stderr.splitlines() if line.startswith("crashfmu")]
        assert done.returncode == 1, (engine, done.stderr[-2000:])
        assert "Traceback" not in done.stderr, engine
        assert len(said) == 1, (engine, done.stderr)
        assert said[0].startswith("crashfmu system: belt: "), (engine, said)
        assert _SAID in said[0], (engine, said)
    # The same value through --set is refused before any FMU runs: one line, exit 2.
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system",
                           str(native_dir / "BeltedOccupantTwoWay.ssp"), "--set",
                           "belt.slack=-1m", "--out", str(tmp_path / "set")],
                          capture_output=True, text=True, check=False, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert "slack" in done.stderr, done.stderr
