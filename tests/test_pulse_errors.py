"""The pulse package refuses input with crashfmu's error family and prints nothing.

Every refusal in ``crashfmu.pulse`` is an ``InputError`` (or one of its kinds:
PulseFileError, ChannelCodeError, FetchError), never a bare ValueError, so the CLI can tell
refused input from a bug; and a note to the user is returned or logged, never printed.
"""

from __future__ import annotations

import ast
import textwrap
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
from records import write_nhtsa

from crashfmu.errors import InputError
from crashfmu.pulse import cfc_filter, clip_3ms, pulse_metrics
from crashfmu.pulse.readers import PulseFileError, describe_nhtsa_test

PULSE = Path(__file__).parents[1] / "src" / "crashfmu" / "pulse"


def _bare_refusals_and_prints(source: str, name: str) -> list[str]:
    """``raise ValueError`` (called or not) and ``print(...)`` in ``source``, one line each."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Raise) and node.exc is not None:
            raised = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(raised, ast.Name) and raised.id == "ValueError":
                found.append(f"{name}:{node.lineno}: raise ValueError")
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "print"):
            found.append(f"{name}:{node.lineno}: print(...)")
    return found


def test_no_module_of_the_pulse_package_raises_a_bare_value_error_or_prints() -> None:
    modules = sorted(PULSE.rglob("*.py"))
    assert len(modules) > 5  # the package is where the test looks for it
    found = [hit for path in modules for hit in _bare_refusals_and_prints(
        path.read_text(encoding="utf-8"), path.relative_to(PULSE).as_posix())]
    assert found == []


def test_the_walk_sees_a_bare_value_error_and_a_print() -> None:
    # The check itself can fail: each form it forbids is found, and the allowed ones not.
    source = textwrap.dedent("""
        def f(x):
            if x:
                raise ValueError(f"{x} is wrong")
            if not x:
                raise ValueError
            print("a note", file=sys.stderr)
            raise InputError("allowed")
    """)
    assert _bare_refusals_and_prints(source, "m.py") == [
        "m.py:4: raise ValueError", "m.py:6: raise ValueError", "m.py:7: print(...)"]


def _record() -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 0.15, 1e-4)  # 10 kHz over 150 ms: any CFC filter accepts it
    return t, -200.0 * np.sin(np.pi * np.clip(t / 0.1, 0.0, 1.0))


@pytest.mark.parametrize(("call", "message"), [
    (lambda t, a: cfc_filter(t, a, 7), "not a J211 channel frequency class"),
    (lambda t, a: cfc_filter(t[::-1], a, 60), "time must increase"),
    (lambda t, a: pulse_metrics(t, a[:-1], v0=15.0), "differ in shape"),
    (lambda t, a: pulse_metrics(t, a, v0=-1.0), "the impact speed must be > 0"),
    # A mode the annotation forbids, as a caller without a type checker may pass one.
    (lambda t, a: clip_3ms(t, a, mode=cast(Any, "sliding")), "mode must be 'cumulative' or"),
], ids=["cfc-class", "cfc-time", "metrics-shape", "metrics-speed", "clip-mode"])
def test_the_metrics_and_filters_refuse_with_an_input_error(
        call: Callable[[np.ndarray, np.ndarray], object], message: str) -> None:
    t, a = _record()
    with pytest.raises(InputError, match=message):
        call(t, a)


def test_describing_a_zip_that_is_no_archive_or_has_no_ev5_is_a_refusal(
        tmp_path: Path) -> None:
    # Before, these were zipfile.BadZipFile and StopIteration: tracebacks, not refusals.
    junk = tmp_path / "v00001.zip"
    junk.write_text("<html>not an archive</html>\n")
    with pytest.raises(PulseFileError, match=r"v00001\.zip: not a zip archive"):
        describe_nhtsa_test(junk)
    other = tmp_path / "v00002.zip"
    with zipfile.ZipFile(other, "w") as archive:
        archive.writestr("readme.txt", "no test here\n")
    with pytest.raises(PulseFileError, match=r"v00002\.zip: holds no \.EV5 file"):
        describe_nhtsa_test(other)


def test_describing_a_zipped_test_reads_its_ev5_as_the_unzipped_one(tmp_path: Path) -> None:
    test = write_nhtsa(tmp_path / "v99999")
    packed = tmp_path / "v99999.zip"
    with zipfile.ZipFile(packed, "w") as archive:
        for file in sorted(test.iterdir()):
            archive.write(file, f"v99999/{file.name}")
    line = describe_nhtsa_test(test / "v99999.EV5")
    assert describe_nhtsa_test(packed) == line
    assert "; vehicle 1: " in line
