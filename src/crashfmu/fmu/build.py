"""Building the project's FMUs with pythonfmu, and finishing their model descriptions.

pythonfmu 0.7.0 writes neither units nor ``ModelStructure/InitialUnknowns``; without the
latter, ``fmpy validate`` rejects an FMU that has calculated parameters. ``build_fmu``
therefore rewrites ``modelDescription.xml`` after pythonfmu has built the archive (units
and output dependencies from the model's spec, the schema's element order), and repacks
the archive with fixed time stamps and a GUID derived from its content, so that the same
sources give the same bytes.

The build runs pythonfmu in a child process: pythonfmu imports the slave script to read its
variables and leaves its folder on ``sys.path``, which would let a later load of the FMU in
the same process run the build's copy of the code instead of the archive's.
"""

from __future__ import annotations

import hashlib
import html
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from ..archive import write_archive
from ..model.spec import UNITS, ModelSpec
from ..registry import ModelEntry, entry, sources_root

__all__ = ["build_fmu", "finish_model_description", "model_entry"]

_PACKAGE = Path(__file__).resolve().parents[1]
#: The slave kit (fmu_src/slavekit/), bundled into each FMU under a name of its own.
SLAVE_KIT = "crashfmu_slavekit.py"


def model_entry(model: str | ModelEntry) -> ModelEntry:
    """A model given by its registered name, or its entry itself."""
    return model if isinstance(model, ModelEntry) else entry(model)


def build_fmu(model: str | ModelEntry, out_dir: str | Path) -> Path:
    """Build one model's pythonfmu FMU into ``out_dir``; returns the ``.fmu`` path.

    ``model`` is a registered model's name or its ``ModelEntry``. The FMU carries the
    slave, the physics package under the model's own name, the slave kit, and the README
    as its documentation.
    """
    source = model_entry(model)
    folder = source.path()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crashfmu_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        shutil.copy2(folder / source.slave, stage / source.slave)
        bundle = stage / source.package
        bundle.mkdir()
        for module in sorted((_PACKAGE / "model").glob("*.py")):
            shutil.copy2(module, bundle / module.name)
        if source.physics:  # a model's own physics travels in the same package
            shutil.copy2(folder / source.physics, bundle / Path(source.physics).name)
        kit = stage / f"{source.kit}.py"
        shutil.copy2(sources_root("fmu_src") / "slavekit" / SLAVE_KIT, kit)
        docs = Path(tmp) / "documentation"
        docs.mkdir()
        _write_documentation(folder / "README.md", docs, source.name)
        raw = Path(tmp) / "raw"
        command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(stage / source.slave),
                   "-d", str(raw), "--doc", str(docs), "--handle-state", "--serialize-state",
                   str(bundle), str(kit)]
        done = subprocess.run(command, cwd=stage, capture_output=True, text=True,
                              check=False, env=_child_env())
        built = raw / f"{source.name}.fmu"
        if done.returncode != 0 or not built.is_file():
            raise RuntimeError(f"pythonfmu could not build {source.name}:\n"
                               f"{done.stderr.strip() or done.stdout.strip()}")
        target = out / f"{source.name}.fmu"
        _finish(built, target, source.spec)
    return target


def _child_env() -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # no __pycache__ in the staged sources
    return env


def _write_documentation(readme: Path, docs: Path, model_name: str) -> None:
    text = readme.read_text(encoding="utf-8")
    (docs / "README.md").write_text(text, encoding="utf-8")
    # FMI's entry point for documentation is documentation/index.html.
    (docs / "index.html").write_text(
        f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{model_name}</title>"
        f"</head>\n<body><pre>{html.escape(text)}</pre></body></html>\n", encoding="utf-8")


def _finish(built: Path, target: Path, spec: ModelSpec) -> None:
    with zipfile.ZipFile(built) as archive:
        members = {name: archive.read(name) for name in sorted(archive.namelist())
                   if not name.endswith("/")}
    content = hashlib.sha256()
    for name, data in members.items():
        if name != "modelDescription.xml":
            content.update(name.encode())
            content.update(data)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}"
    members["modelDescription.xml"] = finish_model_description(
        members["modelDescription.xml"], guid, spec)
    write_archive(members, target)


def finish_model_description(xml: bytes, guid: str, spec: ModelSpec) -> bytes:
    """Add units, InitialUnknowns and output dependencies to a pythonfmu model
    description; fix its GUID. Units and direct dependencies come from the model's spec."""
    root = ET.fromstring(xml)
    for element in root.iter():  # drop pythonfmu's indentation; it is redone below
        if element.text is not None and not element.text.strip():
            element.text = None
        element.tail = None
    root.set("guid", guid)
    root.attrib.pop("generationDateAndTime", None)  # a date would make builds differ
    variables = root.find("ModelVariables")
    if variables is None:
        raise ValueError("model description without ModelVariables")
    used: list[str] = []
    calculated: list[int] = []
    index_of = {v.get("name", ""): i for i, v in enumerate(variables.findall("ScalarVariable"),
                                                        start=1)}
    for index, variable in enumerate(variables.findall("ScalarVariable"), start=1):
        real = variable.find("Real")
        if real is not None:
            unit = spec.unit_of(variable.get("name", ""))
            real.set("unit", unit)
            if unit not in used:
                used.append(unit)
        causality = variable.get("causality", "local")
        # Outputs and local variables follow from the parameters and inputs at
        # initialisation (v = speed, a = g, F from the inputs): initial="calculated" with no
        # start, and outputs readable as InitialUnknowns, in both builds.
        if causality in ("output", "local"):
            variable.set("initial", "calculated")
            for typed in variable:
                typed.attrib.pop("start", None)
        if causality in ("output", "calculatedParameter"):
            calculated.append(index)
    definitions = ET.Element("UnitDefinitions")
    for unit in sorted(used):
        element = ET.SubElement(definitions, "Unit", name=unit)
        if UNITS[unit]:
            ET.SubElement(element, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    children = list(root)
    position = next(i for i, child in enumerate(children) if child.tag == "CoSimulation") + 1
    root.insert(position, definitions)
    structure = root.find("ModelStructure")
    if structure is None:
        raise ValueError("model description without ModelStructure")
    names = {i: n for n, i in index_of.items()}
    outputs_element = structure.find("Outputs")
    for unknown in [] if outputs_element is None else outputs_element.findall("Unknown"):
        # Say it either way: an Unknown without dependencies means "on everything".
        needs = spec.feedthrough.get(names[int(unknown.get("index", "0"))], ())
        unknown.set("dependencies", " ".join(str(index_of[n]) for n in needs))
        if needs:
            unknown.set("dependenciesKind", " ".join("dependent" for _ in needs))
    if calculated:
        unknowns = ET.Element("InitialUnknowns")
        for index in calculated:  # in the order of the variables, as the standard asks
            ET.SubElement(unknowns, "Unknown", index=str(index))
        outputs = [i for i, child in enumerate(structure) if child.tag == "Outputs"]
        structure.insert(outputs[0] + 1 if outputs else 0, unknowns)
    text = ET.tostring(root, encoding="unicode")
    pretty = minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")
    return pretty
