"""Every output block of the README comes from its command.

A block is marked with the command that made it, in a comment just above it:
``<!-- output of: crashfmu ARGS (...) -->`` or ``<!-- output of: python (...) -->`` (the
block's own ``>>>`` lines are run). The test runs the command as a user would, in a folder
of its own holding ``build/`` (the session's FMUs), and finds every line of the block in
what it prints, one after another and in the same order. Two things are not compared:
lines the block leaves out, where it says so with a line ``...``, and the duration a demo
step prints (``... 1.4 s``), which depends on the machine and its load.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARK = re.compile(r"<!-- output of: (crashfmu [^(]*?|python)\s*(\(.*?\))? -->\n```\n(.*?)\n```",
                  re.S)
#: The one thing that differs from run to run: how long a step of the demo took.
TIMING = re.compile(r"\.\.\. \d+(?:\.\d+)? s$")


def _blocks() -> list[tuple[str, list[str]]]:
    return [(m.group(1).strip(), m.group(3).splitlines())
            for m in MARK.finditer((ROOT / "README.md").read_text())]


def _normal(line: str) -> str:
    return TIMING.sub("... (time) s", line.rstrip())


def _in_order(block: list[str], printed: list[str]) -> None:
    """The lines of ``block`` between its ``...`` lines are runs of consecutive lines of
    ``printed``, the runs in the block's order: a line the block leaves out is marked."""
    lines = [_normal(line) for line in printed]
    runs: list[list[str]] = [[]]
    for line in block:
        if line.strip() == "...":
            runs.append([])
        else:
            runs[-1].append(_normal(line))
    at = 0
    for run in (r for r in runs if r):
        found = next((i for i in range(at, len(lines) - len(run) + 1)
                      if lines[i:i + len(run)] == run), None)
        if found is None:
            missing = next((w for w in run if w not in lines[at:]), None)
            pytest.fail("README lines not printed, one after another and in this order, by "
                        "their command:\n" + "\n".join(run)
                        + (f"\n(first line not printed at all: {missing!r})" if missing
                           else "\n(each is printed, but not as these consecutive lines)"))
        at = found + len(run)


def test_the_readme_marks_its_output_blocks() -> None:
    commands = [command for command, _ in _blocks()]
    assert any(c.startswith("crashfmu demo") for c in commands)
    assert any(c.startswith("crashfmu system") for c in commands)
    assert "python" in commands
    # An output block is a fence with no language (```sh is a command, ```python code):
    # each must have its command marked on the line above it.
    lines = (ROOT / "README.md").read_text().splitlines()
    inside = False
    for n, line in enumerate(lines):
        if not line.startswith("```"):
            continue
        if not inside and line == "```":
            assert lines[n - 1].startswith("<!-- output of: "), \
                f"README line {n + 1}: an output block with no command marked above it"
        inside = not inside


@pytest.fixture
def work(tmp_path: Path, fmu_dir: Path) -> Path:
    shutil.copytree(fmu_dir, tmp_path / "build")
    return tmp_path


@pytest.mark.slow
@pytest.mark.parametrize("command", [c for c, _ in _blocks() if c.startswith("crashfmu")])
def test_a_command_block_is_what_the_command_prints(command: str, work: Path) -> None:
    block = dict(_blocks())[command]
    crashfmu = Path(sys.executable).parent / "crashfmu"
    done = subprocess.run([str(crashfmu), *command.split()[1:]], cwd=work,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    _in_order(block, done.stdout.splitlines())


def _python_block(work: Path) -> tuple[list[str], subprocess.CompletedProcess[str]]:
    block = dict(_blocks())["python"]
    statements = [line[4:] for line in block if line.startswith(">>> ")]
    done = subprocess.run([sys.executable, "-c", "from fmpy import simulate_fmu\n"
                           + "\n".join(statements)], cwd=work, capture_output=True,
                          text=True, timeout=120, check=False)
    return [line for line in block if not line.startswith(">>> ")], done


def test_the_python_block_is_what_fmpy_prints(work: Path) -> None:
    shown, done = _python_block(work)
    # Every line, exactly: nothing is left out here. (What the process does after it has
    # printed is the next test's.)
    assert done.stdout.splitlines() == shown, done.stderr


@pytest.mark.xfail(reason="known defect, not fixed here: after simulate_fmu of a pythonfmu "
                          "CrashPulse that refused its parameters, the Python process "
                          "sometimes aborts at exit ('corrupted double-linked list', "
                          "SIGABRT); seen in 1 to 4 runs of 8 under pytest, never from a "
                          "shell, with the slave kit of main and of before its last change",
                   strict=False)
def test_a_refused_fmu_leaves_the_host_process_alive(work: Path) -> None:
    for _ in range(4):  # it does not happen every time
        _, done = _python_block(work)
        assert done.returncode == 0, done.stderr[-300:]
