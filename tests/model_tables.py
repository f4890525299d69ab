"""Each model's tables for the conformance tests, read from its own folder (a helper of the
conformance tests, not a test module).

A model keeps them in the conformance script its registry entry names
(``ModelEntry.conformance``, ``<model>_conformance.py``, beside the ``<Model>_in.csv`` and
``<Model>_out.csv`` it writes), as plain data and one function, standard library only:

- ``INITIALIZATION_SETTINGS``: a list of parameter and input sets away from the defaults
  (name -> value), read back in Initialization Mode (tests/test_conformance.py);
- ``PAIR_SETTINGS``: what the pair probe (tests/fmi2_raw.py) sets the model to;
- ``pair_expected(t)``: what its outputs (or parameters read back) must then be after
  ``t`` seconds of steps, from first principles (name -> value).

Standard library only (``fmi2_raw`` runs it in a process of its own, without crashfmu).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from crashfmu.registry import ModelEntry

#: What each conformance script must define for the conformance tests, and what it is.
TABLES = {
    "INITIALIZATION_SETTINGS": "a list of dicts, parameter and input values away from the "
                               "defaults",
    "PAIR_SETTINGS": "a dict, the values the pair probe sets",
    "pair_expected": "a function of t [s] giving the outputs after t of steps from first "
                     "principles",
}
#: Where a newcomer reads the pattern.
_GUIDE = "see CONTRIBUTING.md, How to add a model"


class MissingTables(AssertionError):  # noqa: N818 (a failed test, said so)
    """A model's folder lacks its conformance tables; the message names the file and what
    to add."""


def _what_to_add() -> str:
    return "; ".join(f"{name}: {what}" for name, what in TABLES.items())


def tables_file(model: ModelEntry) -> Path:
    """The conformance script a registry entry names, in the model's folder.

    Raises MissingTables for an entry that names none.
    """
    if not model.conformance:
        suggested = model.slave.removesuffix("_slave.py") + "_conformance.py"
        raise MissingTables(
            f"{model.name}: its registry entry names no conformance script: write "
            f"{model.path() / suggested} with {_what_to_add()}, and give the entry "
            f"conformance={suggested!r} ({_GUIDE})")
    return model.path() / model.conformance


def load_tables(path: Path, model: str) -> ModuleType:
    """The conformance script at ``path`` (of the model named ``model``), loaded, with every
    table of ``TABLES`` checked present.

    Raises MissingTables naming the file and what to add to it.
    """
    if not path.is_file():
        raise MissingTables(f"{model}: {path} is missing: write it, with {_what_to_add()} "
                            f"({_GUIDE})")
    spec = importlib.util.spec_from_file_location(f"_tables_{model.lower()}", path)
    if spec is None or spec.loader is None:
        raise MissingTables(f"{model}: {path} cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    missing = [name for name in TABLES if not hasattr(module, name)]
    if missing:
        raise MissingTables(f"{model}: {path} has no {', '.join(missing)}: add "
                            + "; ".join(f"{name}: {TABLES[name]}" for name in missing)
                            + f" ({_GUIDE})")
    return module


def model_tables(model: ModelEntry) -> ModuleType:
    """A registered model's conformance tables (``load_tables`` of its ``tables_file``)."""
    return load_tables(tables_file(model), model.name)
