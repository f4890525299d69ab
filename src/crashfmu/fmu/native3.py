"""FMI 3.0 native builds: the same C models as the FMI 2.0 native FMUs, over the same FMI
core (``fmu_src/core/``), behind the FMI 3.0 co-simulation adapter (``fmu_src/fmi3/``).

The FMI 3.0 model description is the FMI 2.0 native one rewritten, so both say the same
names, value references, units, causalities and start values, all from the one model
spec: ``<Float64>``/``<Int32>`` for ``Real``/``Integer``, the independent variable
``time`` (a model's own ``time`` variable, Belt's clock, becomes it; other models get one
of their own), ``ModelStructure`` by value reference, an ``instantiationToken`` derived
from the content. The C variable table is the FMI 2.0 build's generator's, from the same
FMI 2.0 description, so the model files compile unchanged under either version. Sources
travel in ``sources/`` with ``buildDescription.xml``; the binaries are
``binaries/x86_64-linux/`` (the system's C compiler) and ``binaries/x86_64-windows/``
where the mingw-w64 cross compiler is installed.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import sys
import tempfile
import uuid
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from ..archive import write_archive
from ..model.spec import UNITS
from ..registry import ModelEntry, sources_root
from .build import model_entry
from .native import (
    CORE,
    LOG_CATEGORIES,
    MODEL_KIT,
    WINDOWS_COMPILER,
    _compile,
    _native_description,
    _note,
    _variables_header,
    build_description,
    copy_core,
    find_compiler,
    find_windows_compiler,
    pythonfmu_parts,
)

__all__ = ["FMI3_HEADERS", "WINDOWS", "build_native3", "cross_compilers", "fmi3_headers",
           "model_description3"]

#: The FMI 3.0 adapter (fmu_src/fmi3/) over the FMI core it shares with 2.0.
_LAYER = "crashfmu_fmi3.c"
#: The standard FMI 3.0 headers, as fmu-manipulation-toolbox ships them (unmodified).
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
#: FMI 3.0's name of the Windows platform, built with native.WINDOWS_COMPILER.
WINDOWS = "x86_64-windows"


def fmi3_headers() -> Path:
    """The folder of the standard FMI 3.0 headers (fmu-manipulation-toolbox's resources).

    fmpy's ``c-code/`` has FMI 3.0 headers too (standard 3.0.1 ones, apart from its FMI 2.0
    headers, which it changed); the toolbox's are the standard's 3.0.2, whose callback
    types are declared with ``(void)`` and so compile clean under -Wstrict-prototypes.
    """
    import fmu_manipulation_toolbox

    return Path(fmu_manipulation_toolbox.__file__).parent / "resources" / "fmi"


def _host_platform() -> str:
    """This machine's FMI 3.0 platform tuple, for the system compiler's binary."""
    if not sys.platform.startswith("linux"):
        raise RuntimeError(f"the FMI 3.0 build compiles on Linux (this is {sys.platform}); "
                           f"elsewhere, compile the FMU's sources/ (buildDescription.xml)")
    return f"{platform.machine()}-linux"


def cross_compilers() -> dict[str, str | None]:
    """The cross compiler of each platform other than this one's (None: not installed)."""
    return {WINDOWS: find_windows_compiler()}


def _strip(root: ET.Element) -> ET.Element:
    for element in root.iter():
        if element.text is not None and not element.text.strip():
            element.text = None
        element.tail = None
    return root


def model_description3(fmi2: ET.Element, model_name: str, *, events: bool) -> ET.Element:
    """The FMI 3.0 model description of a native FMU from its FMI 2.0 one (the same
    variables, value references, units and start values), without its token yet.

    ``events``: the model returns early from fmi3DoStep at its events.
    """
    old = _strip(fmi2)
    root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for name in ("modelName", "description", "author", "version", "copyright", "license",
                 "variableNamingConvention"):
        if old.get(name) is not None:
            root.set(name, old.get(name, ""))
    root.set("instantiationToken", "")
    root.set("generationTool", "crashfmu (native C build, FMI 3.0)")
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_name,
        "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
        "canHandleVariableCommunicationStepSize": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "mightReturnEarlyFromDoStep": "true" if events else "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "providesIntermediateUpdate": "false", "hasEventMode": "false"})
    variables2 = old.findall("ModelVariables/ScalarVariable")
    names = {v.get("name", "") for v in variables2}
    refs = [int(v.get("valueReference", "0")) for v in variables2]
    units = sorted({t.get("unit", "") for v in variables2 for t in v if t.get("unit")}
                   | {"s"})
    definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in units:
        element = ET.SubElement(definitions, "Unit", name=unit)
        if UNITS[unit]:
            ET.SubElement(element, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", name=name, description=description)
    experiment = old.find("DefaultExperiment")
    if experiment is not None:
        root.append(experiment)
    variables = ET.SubElement(root, "ModelVariables")
    if "time" not in names:
        ET.SubElement(variables, "Float64", name="time", valueReference=str(max(refs) + 1),
                      causality="independent", variability="continuous", unit="s",
                      description="simulation time [s]: the start time is first contact")
    vr_of_index = {}
    for index, v in enumerate(variables2, start=1):
        typed = v[0]
        tag = {"Real": "Float64", "Integer": "Int32"}[typed.tag]
        vr_of_index[index] = v.get("valueReference", "")
        element = ET.SubElement(variables, tag, name=v.get("name", ""),
                                valueReference=v.get("valueReference", ""))
        if v.get("description"):
            element.set("description", v.get("description", ""))
        if v.get("name") == "time":  # the model's own clock is the independent variable
            element.set("causality", "independent")
            element.set("variability", "continuous")
            element.set("unit", "s")
            continue
        for name in ("causality", "variability", "initial"):
            if v.get(name):
                element.set(name, v.get(name, ""))
        for name in ("start", "unit"):
            if typed.get(name) is not None:
                element.set(name, typed.get(name, ""))
    structure = ET.SubElement(root, "ModelStructure")
    for path, tag in (("ModelStructure/Outputs/Unknown", "Output"),
                      ("ModelStructure/InitialUnknowns/Unknown", "InitialUnknown")):
        for unknown in old.findall(path):
            element = ET.SubElement(structure, tag,
                                    valueReference=vr_of_index[int(unknown.get("index", "0"))])
            if unknown.get("dependencies") is not None:
                element.set("dependencies", " ".join(
                    vr_of_index[int(i)] for i in unknown.get("dependencies", "").split()))
            if unknown.get("dependenciesKind"):
                element.set("dependenciesKind", unknown.get("dependenciesKind", ""))
    return root


def build_native3(model: str | ModelEntry, out_dir: str | Path) -> Path:
    """Build a model (its registered name or entry) as an FMI 3.0 native co-simulation FMU
    into ``out_dir``; returns the .fmu path.

    Raises ValueError for a model with no C model file, RuntimeError when no C compiler
    is found or a compilation fails (with the compiler's message).
    """
    source = model_entry(model)
    model_name = source.name
    if source.c_file is None:
        raise ValueError(f"{model_name} has no C model file, so no native build")
    compiler = find_compiler()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crashfmu_fmi3_") as tmp:
        work = Path(tmp)
        xml, docs = pythonfmu_parts(source, work)
        src = work / "sources"
        src.mkdir()
        fmu_src = sources_root("fmu_src")
        shutil.copy2(fmu_src / "fmi3" / _LAYER, src / _LAYER)
        copy_core(src)
        shutil.copy2(source.path() / source.c_file, src / source.c_file)
        for name in FMI3_HEADERS:
            shutil.copy2(fmi3_headers() / name, src / name)
        compiled = [_LAYER, CORE[0], MODEL_KIT, source.c_file]
        fmi2 = _native_description(xml, model_name, compiled)
        stem = source.c_file.removesuffix("_model.c")
        spec = source.spec
        (src / f"{stem}_variables.h").write_text(_variables_header(
            fmi2, model_name, spec.parameters, spec.calculated, spec.evaluation_order()))
        root = model_description3(fmi2, model_name, events=source.events)
        time_vr = next(v.get("valueReference") for v in root.iter()
                       if v.get("causality") == "independent")
        # The token follows the content, and the binaries are built with it.
        content = hashlib.sha256(ET.tostring(root))
        for path in sorted(src.iterdir()):
            content.update(path.name.encode())
            content.update(path.read_bytes())
        token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}"
        root.set("instantiationToken", token)
        identity = [f'#define MODEL_NAME "{model_name}"', f'#define MODEL_TOKEN "{token}"',
                    f"#define VR_TIME {time_vr}u"]
        if source.events:
            identity.append("#define CRASHFMU_MODEL_EVENTS 1")
        (src / "model_identity.h").write_text("\n".join(identity) + "\n")
        (src / "buildDescription.xml").write_bytes(build_description(model_name, compiled))
        members = {"modelDescription.xml": minidom.parseString(
            ET.tostring(root, encoding="unicode")).toprettyxml(indent="  ", encoding="UTF-8"),
            **docs}
        library = work / f"{model_name}.so"
        _compile(compiler, src, compiled, library, ("-fPIC",), model_name)
        members[f"binaries/{_host_platform()}/{model_name}.so"] = library.read_bytes()
        windows = find_windows_compiler()
        if windows is not None:
            dll = work / f"{model_name}.dll"
            # Statically linked runtime: the DLL needs nothing beside Windows' own.
            _compile(windows, src, compiled, dll, ("-static-libgcc",), model_name)
            members[f"binaries/{WINDOWS}/{model_name}.dll"] = dll.read_bytes()
        else:
            _note(f"no {WINDOWS} binary: {WINDOWS_COMPILER} is not installed (on Debian: "
                  f"apt-get install gcc-mingw-w64-x86-64); Windows hosts compile sources/")
        for path in sorted(src.iterdir()):
            members[f"sources/{path.name}"] = path.read_bytes()
        return write_archive(members, out / f"{model_name}.fmu")
