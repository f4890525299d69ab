"""Model descriptions written from the spec (issue 28 §2): each build's description comes
from ``crashfmu.fmu.description`` and the model's spec, and the native builds make no
pythonfmu build on the way."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy import read_model_description

from crashfmu.errors import BuildError
from crashfmu.fmu.description import (
    fmi2_description,
    fmi3_description,
    pretty,
    pythonfmu_parts_of,
    variables,
)
from crashfmu.fmu.exchange import model_exchange_of
from crashfmu.fmu.native import LOG_CATEGORIES, native_description
from crashfmu.fmu.native3 import model_description3
from crashfmu.model.spec import Calculated, Signal
from crashfmu.registry import MODELS, ModelEntry

_TRACE = textwrap.dedent('''
    import json, sys
    from pathlib import Path
    started = []
    def record(event, args):
        if event == "subprocess.Popen":
            started.append(" ".join(map(str, args[1])))
    sys.addaudithook(record)
    from crashfmu.fmu.native import build_native
    from crashfmu.fmu.native3 import build_native3
    build_native("CrashPulse", Path(sys.argv[1]) / "fmi2")
    build_native3("CrashPulse", Path(sys.argv[1]) / "fmi3")
    print(json.dumps({"started": started,
                      "imported": sorted(m for m in sys.modules if "pythonfmu" in m)}))
''')


def test_native_builds_make_no_pythonfmu_build(tmp_path: Path) -> None:
    # A child process, so that the modules imported are the build's alone; the audit hook
    # sees every process the builds start (the compilers; before issue 28, pythonfmu).
    env = {**os.environ, "CRASHFMU_CACHE": str(tmp_path / "cache")}  # nothing cached yet
    done = subprocess.run([sys.executable, "-c", _TRACE, str(tmp_path)], capture_output=True,
                          text=True, check=True, env=env)
    trace = json.loads(done.stdout.splitlines()[-1])
    compiled = [c for c in trace["started"] if " -shared " in c]
    assert compiled, f"the trace saw no compilation: {trace['started']}"
    assert not [c for c in trace["started"] if "pythonfmu" in c], trace["started"]
    assert trace["imported"] == []
    for folder in ("fmi2", "fmi3"):
        with zipfile.ZipFile(tmp_path / folder / "CrashPulse.fmu") as archive:
            names = archive.namelist()
        # What the pythonfmu build used to lend the native ones: its documentation.
        assert {"documentation/index.html", "documentation/README.md"} <= set(names)
        assert not [n for n in names if n.startswith("resources/")], names


def _archived(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read("modelDescription.xml")


@pytest.mark.parametrize("name", [n for n, e in MODELS.items() if e.c_file])
def test_native_description_is_the_one_written_from_the_spec(native_dir: Path,
                                                              name: str) -> None:
    xml = _archived(native_dir / f"{name}.fmu")
    root = ET.fromstring(xml)
    cosimulation = root.find("CoSimulation")
    assert cosimulation is not None
    sources = [f.get("name", "") for f in cosimulation.iter("File")]
    canonical = native_description(MODELS[name].spec, name, sources, root.get("guid", ""),
                                   model_exchange_of(MODELS[name]))
    assert xml == pretty(canonical)


def test_pythonfmu_description_is_the_one_written_from_the_spec(fmu_dir: Path) -> None:
    for name, source in MODELS.items():
        xml = _archived(fmu_dir / f"{name}.fmu")
        root = ET.fromstring(xml)
        tool, cosimulation, categories = pythonfmu_parts_of(xml, source.spec)
        assert xml == pretty(fmi2_description(
            source.spec, guid=root.get("guid", ""), generation_tool=tool,
            cosimulation=cosimulation, log_categories=categories))
        # pythonfmu's own parts, kept as its wrapper needs them.
        assert cosimulation.get("needsExecutionTool") == "true"
        assert tool.startswith("PythonFMU ")
        assert "logStatusError" in categories


def test_fmi3_description_is_the_one_written_from_the_spec(tmp_path: Path) -> None:
    from crashfmu.fmu.native3 import build_native3

    fmu = build_native3("Belt", tmp_path)
    xml = _archived(fmu)
    token = ET.fromstring(xml).get("instantiationToken", "")
    assert token.startswith("{")
    assert xml == pretty(model_description3(MODELS["Belt"], token))


def test_a_slave_registering_other_variables_is_refused(fmu_dir: Path) -> None:
    spec = MODELS["CrashPulse"].spec
    xml = _archived(fmu_dir / "CrashPulse.fmu").replace(b'name="x_max"', b'name="xmax"')
    with pytest.raises(BuildError, match=r"CrashPulse registered other variables.*xmax"):
        pythonfmu_parts_of(xml, spec)


def _grown_belt() -> ModelEntry:
    """Belt's spec as a restraint engineer might grow it: one more output (fed through
    from an input), one more local variable and one calculated parameter."""
    belt = MODELS["Belt"]
    spec = belt.spec
    grown = dataclasses.replace(
        spec,
        outputs={**spec.outputs, "F_shoulder": Signal("F_shoulder", "N", "shoulder force")},
        locals={**spec.locals, "spool": Signal("spool", "m", "webbing on the spool")},
        calculated={**spec.calculated, "slack_time": Calculated(
            "slack_time", "s", "slack / 10.0", "time to take up the slack at 10 m/s")},
        feedthrough={**spec.feedthrough, "F_shoulder": ("x_occupant",)})
    return dataclasses.replace(belt, spec=grown)


def test_any_spec_gives_valid_descriptions_in_both_versions(tmp_path: Path) -> None:
    grown = _grown_belt()
    spec = grown.spec
    rows = {v.name: v for v in variables(spec)}
    declared = [n for table in spec.tables() for n in table]
    assert list(rows) == declared  # value references in the order of declaration
    fmi2 = tmp_path / "fmi2.xml"
    fmi2.write_bytes(pretty(native_description(spec, spec.name, ["belt_model.c"],
                                               "{0-1-2-3-4}")))
    fmi3 = tmp_path / "fmi3.xml"
    fmi3.write_bytes(pretty(fmi3_description(spec, token="{0-1-2-3-4}",
                                             model_identifier=spec.name,
                                             log_categories=LOG_CATEGORIES, events=False)))
    for path in (fmi2, fmi3):  # fmpy validates against the FMI 2.0 and 3.0 schemas
        described = read_model_description(str(path), validate=True,
                                           validate_model_structure=True)
        by_name = {v.name: v for v in described.modelVariables}
        assert by_name["F_shoulder"].causality == "output"
        assert by_name["F_shoulder"].unit == "N"
        assert by_name["F_shoulder"].valueReference == declared.index("F_shoulder")
        assert by_name["spool"].initial == "calculated"
        assert by_name["slack_time"].causality == "calculatedParameter"
        assert by_name["slack_time"].unit == "s"
        outputs = [u.variable.name for u in described.outputs]
        assert outputs == list(spec.outputs)
        shoulder = next(u for u in described.outputs if u.variable.name == "F_shoulder")
        assert [d.name for d in shoulder.dependencies] == ["x_occupant"]
        initial = [u.variable.name for u in described.initialUnknowns]
        assert initial == [*spec.outputs, *spec.calculated]
        # Belt's own clock is FMI 3.0's independent variable; FMI 2.0 keeps it local.
        assert by_name["time"].causality == ("independent" if path == fmi3 else "local")
    root2 = ET.parse(fmi2).getroot()
    assert [c.get("name") for c in root2.iter("Category")] == list(LOG_CATEGORIES)
    units = {u.get("name") for u in root2.iter("Unit")}
    assert units == {v.unit for v in rows.values() if not v.integer}


_TWICE = textwrap.dedent('''
    import json, sys
    from pathlib import Path
    from crashfmu.fmu.native import build_native
    started = []
    build_native("Occupant", Path(sys.argv[1]) / "first")
    sys.addaudithook(lambda event, args: event == "subprocess.Popen"
                     and started.append(" ".join(map(str, args[1]))))
    build_native("Occupant", Path(sys.argv[1]) / "second")
    print(json.dumps(started))
''')


def test_a_build_of_unchanged_sources_compiles_nothing(tmp_path: Path) -> None:
    env = {**os.environ, "CRASHFMU_CACHE": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", _TWICE, str(tmp_path)], capture_output=True,
                          text=True, check=True, env=env)
    assert json.loads(done.stdout.splitlines()[-1]) == []  # no compiler started
    first = (tmp_path / "first" / "Occupant.fmu").read_bytes()
    assert first == (tmp_path / "second" / "Occupant.fmu").read_bytes()
    cached = sorted(p.suffix for p in (tmp_path / "cache" / "binaries").iterdir()
                    if p.is_file())  # beside objects/, the translation units' objects
    with zipfile.ZipFile(tmp_path / "first" / "Occupant.fmu") as archive:
        built = sorted(Path(n).suffix for n in archive.namelist() if n.startswith("binaries/"))
    assert cached == built  # one cached binary per platform built, nothing half-written


_EVERY = textwrap.dedent('''
    import json, sys
    from collections import Counter
    from pathlib import Path
    from crashfmu.fmu.native import build_native
    from crashfmu.fmu.native3 import build_native3
    from crashfmu.registry import MODELS
    compiled = Counter()
    def record(event, args):
        if event == "subprocess.Popen":
            for arg in map(str, args[1]):
                if "/sources/" in arg and arg.endswith(".c"):
                    compiled[f"{Path(str(args[1][0])).name} {Path(arg).name}"] += 1
    sys.addaudithook(record)
    for name, entry in MODELS.items():
        if entry.c_file:
            build_native(name, Path(sys.argv[1]) / "fmi2")
            build_native3(name, Path(sys.argv[1]) / "fmi3")
    print(json.dumps(compiled))
''')


def test_what_every_model_shares_is_compiled_once_per_compiler(tmp_path: Path) -> None:
    # Issue 28 §2: a native build with an empty cache took 2.85x the pythonfmu build, most
    # of it compiling the same FMI core, model kit and adapter again for every model (and
    # each model file again for each FMI version). Built together, the native models for
    # FMI 2.0 and 3.0 compile each translation unit once per compiler: each adapter, the
    # core and the kit once, each model file once, and only the generated
    # model_identity.c (name, GUID or token, settable variables) once per model and version.
    # Each adapter compiles once for the models with Model Exchange and once for those
    # with Co-Simulation only (if any): its generated crashfmu_interfaces.h says no more
    # than which of the two a model is; the value references and counts of its derivatives
    # and indicators, the model's own, are read at run time from model_identity.c.
    from fmpy.validation import validate_fmu

    env = {**os.environ, "CRASHFMU_CACHE": str(tmp_path / "cache")}  # nothing cached yet
    done = subprocess.run([sys.executable, "-c", _EVERY, str(tmp_path)], capture_output=True,
                          text=True, check=True, env=env)
    compiled = json.loads(done.stdout.splitlines()[-1])
    compilers = {key.split()[0] for key in compiled}
    native = [e for e in MODELS.values() if e.c_file]
    shared = ["crashfmu_fmi2.c", "crashfmu_fmi3.c", "crashfmu_core.c", "crashfmu_modelkit.c"]
    expected: dict[str, int] = {}
    for compiler in compilers:
        expected |= {f"{compiler} {name}": 1 for name in shared}
        for adapter in ("crashfmu_fmi2.c", "crashfmu_fmi3.c"):
            expected[f"{compiler} {adapter}"] = len(
                {model_exchange_of(e) is not None for e in native})
        expected |= {f"{compiler} {e.c_file}": 1 for e in native}
        expected[f"{compiler} model_identity.c"] = 2 * len(native)
    assert compiled == expected
    for folder in ("fmi2", "fmi3"):  # the FMUs made of the shared objects are whole
        for entry in native:
            assert validate_fmu(str(tmp_path / folder / f"{entry.name}.fmu")) == []
