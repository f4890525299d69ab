"""crashfmu.errors: one family for every refusal (the CLI prints only these as one line)."""

from __future__ import annotations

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


def test_no_refusal_of_the_library_is_a_bare_value_error() -> None:
    # The CLI prints only crashfmu's refusals as one line (a bare ValueError from a bug must
    # keep its traceback), so every refusal in src/crashfmu raises InputError or a subclass.
    import ast
    from pathlib import Path

    src = Path(__file__).parents[1] / "src" / "crashfmu"
    bare = []
    for path in sorted(src.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                called = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(called, ast.Name) and called.id == "ValueError":
                    bare.append(f"{path.relative_to(src)}:{node.lineno}")
    assert bare == []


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
