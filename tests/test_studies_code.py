"""The studies package's code keeps its rules, read from its syntax trees: every refusal of
input is an InputError (a StudyError or another), never a bare ValueError; the library says
nothing on stdout or stderr itself (notes go through ``warnings``, the CLI prints them); the
store knows nothing of Dask, the execution nothing of Parquet, and the library draws no
progress bar (the CLI does, from the callback it passes)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "crashfmu"
STUDIES = sorted((SRC / "studies").glob("*.py"))


def _calls(path: Path) -> list[tuple[str, int]]:
    """(what, line) of each ``raise ValueError(...)`` and each ``print(...)`` in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call)
                and isinstance(node.exc.func, ast.Name) and node.exc.func.id == "ValueError"):
            found.append(("raise ValueError(", node.lineno))
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "print"):
            found.append(("print(", node.lineno))
    return found


def _imports(path: Path) -> set[str]:
    """The top-level names of every module ``path`` imports (at the top or in functions)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return names


def test_the_studies_package_raises_no_bare_value_error_and_prints_nothing() -> None:
    assert len(STUDIES) >= 5  # the package was found: a wrong path would pass vacuously
    found = [f"{p.name}:{line}: {what}" for p in STUDIES for what, line in _calls(p)]
    assert found == []


def test_the_sweep_command_refuses_with_input_errors() -> None:
    found = [f"sweep.py:{line}: {what}" for what, line in _calls(SRC / "cli" / "sweep.py")
             if what.startswith("raise")]
    assert found == []


def test_store_and_execution_are_apart_and_the_bar_is_the_clis() -> None:
    store, execute = SRC / "studies" / "store.py", SRC / "studies" / "execute.py"
    assert "dask" not in _imports(store)
    assert "pyarrow" not in _imports(execute)
    assert [p.name for p in STUDIES if "tqdm" in _imports(p)] == []
    assert "tqdm" in _imports(SRC / "cli" / "sweep.py")


def test_the_study_file_reader_is_apart_from_the_study() -> None:
    study, reader = SRC / "studies" / "study.py", SRC / "studies" / "study_file.py"
    assert "tomllib" not in _imports(study)  # the in-memory study reads no file
    assert "tomllib" in _imports(reader)
