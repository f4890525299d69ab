"""Each model's own conformance case, kept in its folder as Reference-FMUs keep theirs:
``<Model>_in.csv`` (the inputs at every communication point) and ``<Model>_out.csv`` (the
expected outputs at some of them, with a tolerance per signal on its ``# tolerance`` lines).
The expected outputs come from an independent computation (an exact solution, or the
paper's closed form), written by the folder's ``*_conformance.py``, never from an FMU.

The cases are found through the registry, so a new model brings its own; both builds of
every model (pythonfmu and native FMI 2.0) run them, and the FMI 3.0 build too.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from model_tables import tables_file

from crashfmu.fmu.host import FmuInstance
from crashfmu.registry import MODELS, ModelEntry

#: The project's own models (a test's throwaway model may be registered for a while).
PROJECT = [name for name, e in MODELS.items() if not Path(e.folder).is_absolute()]


def case_files(model: ModelEntry) -> tuple[Path, Path]:
    """The model's ``<Model>_in.csv`` and ``<Model>_out.csv`` in its folder."""
    folder = model.path()
    return folder / f"{model.name}_in.csv", folder / f"{model.name}_out.csv"


def read_case(path: Path) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """A case file's columns (by header name) and its ``# tolerance NAME VALUE`` lines."""
    tolerances: dict[str, float] = {}
    rows: list[list[str]] = []
    with path.open(newline="") as source:
        for line in source:
            if line.startswith("# tolerance "):
                name, value = line.split()[2:4]
                tolerances[name] = float(value)
            elif not line.startswith("#"):
                rows.append(next(csv.reader([line])))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}, tolerances


@pytest.mark.parametrize("name", PROJECT)
def test_each_model_keeps_its_case_in_its_folder(name: str) -> None:
    model = MODELS[name]
    inputs_file, outputs_file = case_files(model)
    inputs, _ = read_case(inputs_file)
    outputs, tolerances = read_case(outputs_file)
    # The inputs file gives every input at every step; the outputs file only outputs of
    # the spec, each with its tolerance, at times on the inputs' grid.
    assert list(inputs) == ["time", *model.spec.inputs]
    assert set(outputs) - {"time"} <= set(model.spec.outputs)
    assert set(tolerances) == set(outputs) - {"time"}
    step = float(np.diff(inputs["time"]).mean())
    np.testing.assert_allclose(np.diff(inputs["time"]), step, rtol=1e-9)
    index = np.round(outputs["time"] / step)
    np.testing.assert_allclose(index * step, outputs["time"], rtol=0, atol=1e-12)


def run_case(fmu: Path, inputs: dict[str, np.ndarray], times: np.ndarray,
             outputs: list[str]) -> dict[str, np.ndarray]:
    """Run an FMU on a case: at each communication point set that row's inputs, read the
    outputs (where ``times`` asks), then step to the next point."""
    t = inputs["time"]
    step = float(t[1] - t[0])
    wanted = {int(i): k for k, i in enumerate(np.round(times / step))}
    got = {name: np.full(len(times), np.nan) for name in outputs}
    names = [n for n in inputs if n != "time"]
    with FmuInstance(fmu) as fmu_instance:
        fmu_instance.initialize()
        for i in range(len(t)):
            fmu_instance.set(**{n: float(inputs[n][i]) for n in names})
            if i in wanted:
                for name, value in fmu_instance.get(*outputs).items():
                    got[name][wanted[i]] = value
            if i + 1 < len(t):
                fmu_instance.step(step)
    return got


@pytest.fixture(scope="module")
def fmi3_cases(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every project model as an FMI 3.0 native FMU (the real build)."""
    from crashfmu.fmu.native3 import build_native3

    out = tmp_path_factory.mktemp("cases3")
    for name in PROJECT:
        build_native3(name, out)
    return out


def run_case3(fmu: Path, folder: Path, inputs: dict[str, np.ndarray], times: np.ndarray,
              outputs: list[str]) -> dict[str, np.ndarray]:
    """``run_case`` for an FMI 3.0 FMU, through fmpy's FMI 3.0 binding."""
    import zipfile
    from xml.etree import ElementTree as ET

    from fmpy.fmi3 import FMU3Slave

    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    root = ET.parse(folder / "modelDescription.xml").getroot()
    refs = {v.get("name", ""): int(v.get("valueReference", "0"))
            for v in root.find("ModelVariables") or []}
    t = inputs["time"]
    step = float(t[1] - t[0])
    wanted = {int(i): k for k, i in enumerate(np.round(times / step))}
    got = {name: np.full(len(times), np.nan) for name in outputs}
    names = [n for n in inputs if n != "time"]
    slave = FMU3Slave(guid=root.get("instantiationToken"), unzipDirectory=str(folder),
                      modelIdentifier=root.get("modelName"), instanceName="case")
    slave.instantiate()
    try:
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        for i in range(len(t)):
            slave.setFloat64([refs[n] for n in names], [float(inputs[n][i]) for n in names])
            if i in wanted:
                values = slave.getFloat64([refs[n] for n in outputs])
                for name, value in zip(outputs, values, strict=True):
                    got[name][wanted[i]] = value
            if i + 1 < len(t):
                slave.doStep(currentCommunicationPoint=i * step, communicationStepSize=step)
    finally:
        slave.terminate()
        slave.freeInstance()
    return got


def _check(name: str, got: dict[str, np.ndarray], expected: dict[str, np.ndarray],
           tolerances: dict[str, float]) -> None:
    for column, values in got.items():
        error = np.abs(values - expected[column])
        worst = int(np.argmax(error))
        assert error[worst] <= tolerances[column], (
            f"{name} {column} at t = {expected['time'][worst]}: {values[worst]} "
            f"against {expected[column][worst]} (tolerance {tolerances[column]})")


@pytest.mark.slow
@pytest.mark.parametrize("name", PROJECT)
def test_each_model_meets_its_case_in_its_fmi3_build(name: str, fmi3_cases: Path,
                                                     tmp_path: Path) -> None:
    inputs_file, outputs_file = case_files(MODELS[name])
    inputs, _ = read_case(inputs_file)
    expected, tolerances = read_case(outputs_file)
    columns = [c for c in expected if c != "time"]
    got = run_case3(fmi3_cases / f"{name}.fmu", tmp_path, inputs, expected["time"], columns)
    _check(name, got, expected, tolerances)


@pytest.mark.parametrize("backend", ["fmu_dir", "native_dir"])
@pytest.mark.parametrize("name", PROJECT)
def test_each_model_meets_its_case_in_both_builds(name: str, backend: str,
                                                  request: pytest.FixtureRequest) -> None:
    built: Path = request.getfixturevalue(backend)
    inputs_file, outputs_file = case_files(MODELS[name])
    inputs, _ = read_case(inputs_file)
    expected, tolerances = read_case(outputs_file)
    columns = [c for c in expected if c != "time"]
    got = run_case(built / f"{name}.fmu", inputs, expected["time"], columns)
    _check(name, got, expected, tolerances)


@pytest.mark.parametrize("name", PROJECT)
def test_each_case_is_what_its_independent_computation_writes(name: str,
                                                              tmp_path: Path) -> None:
    # The files in the folder are the output of the folder's *_conformance.py (an exact
    # solution or the closed form), not values copied from a run of the FMU.
    import importlib.util

    script = tables_file(MODELS[name])  # the script its registry entry names
    spec = importlib.util.spec_from_file_location(f"_case_{name.lower()}", script)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    for path in case_files(MODELS[name]):
        assert (tmp_path / path.name).read_text() == path.read_text(), path.name
