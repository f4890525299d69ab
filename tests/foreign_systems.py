"""Foreign test material, built at test time: FMUs and SSP files as other tools make them.

* ``build_typed_c``: tests/foreign/typed.c as an FMI 2.0 co-simulation FMU ("Typed"), with
  a variable of each FMI 2.0 type (Real, Integer, Boolean, Enumeration, String) as
  parameter, input and output, and an early end (``stop_at``: fmi2Discard, then
  fmi2GetBooleanStatus(fmi2Terminated) true, as the Reference-FMUs' Stair does).
* ``build_typed_python``: tests/foreign/typed_slave.py built by pythonfmu ("TypedSlave").
* ``write_foreign_ssp``: an SSP 1.0 archive written as a third-party tool writes one: no
  ``org.crashfmu.system`` annotation, typed connectors, bindings inline or in external
  ``.ssv`` files under ``resources/`` (those written with pyssp-standard, another
  implementation of the standard), and a DefaultExperiment only when asked for.

Nothing here is committed as a binary: each test session compiles and zips anew.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).parent / "foreign"
FMI2_TYPES = ("Real", "Integer", "Boolean", "Enumeration", "String")
TYPED_GUID = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"

#: Typed's variables: name, type, causality, value reference, start, unit; in the order of
#: the C source's enums (each type counts its own references).
TYPED_VARIABLES = [
    ("gain", "Real", "parameter", 0, "1.0", "N/m"),
    ("stop_at", "Real", "parameter", 1, "1e300", "s"),
    ("u", "Real", "input", 2, "0.0", "m"),
    ("y", "Real", "output", 3, None, "N"),
    ("time_reached", "Real", "output", 4, None, "s"),
    ("offset", "Integer", "parameter", 0, "0", ""),
    ("n_in", "Integer", "input", 1, "0", ""),
    ("n_out", "Integer", "output", 2, None, ""),
    ("count", "Integer", "output", 3, None, ""),
    ("mode", "Enumeration", "parameter", 4, "1", ""),
    ("mode_in", "Enumeration", "input", 5, "1", ""),
    ("mode_out", "Enumeration", "output", 6, None, ""),
    ("enabled", "Boolean", "parameter", 0, "true", ""),
    ("flag_in", "Boolean", "input", 1, "false", ""),
    ("flag_out", "Boolean", "output", 2, None, ""),
    ("label", "String", "parameter", 0, "typed", ""),
    ("label_out", "String", "output", 1, None, ""),
]
TYPED_UNITS = {name: unit for name, _, _, _, _, unit in TYPED_VARIABLES}
#: Each output and the input it depends on directly ("" for none).
TYPED_DEPENDS = {"y": "u", "time_reached": "", "n_out": "n_in", "count": "",
                 "mode_out": "mode_in", "flag_out": "flag_in", "label_out": ""}
#: The items of Typed's enumeration type "Mode".
MODE_ITEMS = {"Low": 1, "High": 2}


def _typed_description(stop_time: float | None, step: float | None,
                       kinds: tuple[str, ...], model_name: str = "Typed",
                       unit_of: dict[str, str] | None = None) -> bytes:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model_name, "guid": TYPED_GUID,
        "generationTool": "a test's own tool", "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": "typed",
                                        "canHandleVariableCommunicationStepSize": "true"})
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in ("N/m", "s", "m", "N"):
        ET.SubElement(units, "Unit", {"name": unit})
    types = ET.SubElement(root, "TypeDefinitions")
    mode = ET.SubElement(ET.SubElement(types, "SimpleType", {"name": "Mode"}), "Enumeration")
    for name, value in MODE_ITEMS.items():
        ET.SubElement(mode, "Item", {"name": name, "value": str(value)})
    if stop_time is not None or step is not None:
        experiment = ET.SubElement(root, "DefaultExperiment", {"startTime": "0"})
        if stop_time is not None:
            experiment.set("stopTime", repr(stop_time))
        if step is not None:
            experiment.set("stepSize", repr(step))
    variables = ET.SubElement(root, "ModelVariables")
    index = {}
    declared = [v for v in TYPED_VARIABLES if v[1] in kinds]
    for k, (name, kind, causality, ref, start, unit) in enumerate(declared, 1):
        index[name] = k
        attributes = {"name": name, "valueReference": str(ref), "causality": causality,
                      "variability": ("tunable" if causality == "parameter" else
                                      "discrete" if kind != "Real" else "continuous")}
        if causality == "parameter":
            attributes["initial"] = "exact"
        variable = ET.SubElement(variables, "ScalarVariable", attributes)
        typed = ET.SubElement(variable, kind)
        if start is not None:
            typed.set("start", start)
        declared_unit = (unit_of or {}).get(name, unit)
        if declared_unit:
            typed.set("unit", declared_unit)
        if kind == "Enumeration":
            typed.set("declaredType", "Mode")
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for name, depends in TYPED_DEPENDS.items():
        if name not in index:
            continue
        ET.SubElement(outputs, "Unknown", {"index": str(index[name]),
                                           "dependencies": str(index[depends]) if depends
                                           else ""})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_typed_c(out: Path, *, stop_time: float | None = None,
                  step: float | None = None, name: str = "Typed.fmu",
                  types: tuple[str, ...] = FMI2_TYPES, chatty: bool = False,
                  model_name: str = "Typed", units: dict[str, str] | None = None) -> Path:
    """Compile tests/foreign/typed.c into an FMU; ``stop_time`` and ``step`` [s] its own
    DefaultExperiment (none unless given); its description declares the variables of
    ``types`` only (without String, a system the C run loop, which records numbers, can
    run; without Enumeration too, one libcosim can); ``chatty``: it prints a line on the
    process's standard output when instantiated, as some exported FMUs do; ``model_name``
    the modelName its description gives (another tool's model may share a name with one
    of crashfmu's); ``units``: a unit other than Typed's own for some variables (a
    connection joins variables of one unit)."""
    from crashfmu.fmu.native import fmi2_headers

    work = out / f"{name}.build"
    binary = work / "binaries" / "linux64" / "typed.so"
    binary.parent.mkdir(parents=True, exist_ok=True)
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler builds the test FMU"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-std=c99", f"-I{fmi2_headers()}",
                    *(["-DTYPED_CHATTY"] if chatty else []),
                    "-o", str(binary), str(HERE / "typed.c")], check=True)
    target = out / name
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", _typed_description(stop_time, step,
                                                                      types, model_name,
                                                                      units))
        archive.write(binary, "binaries/linux64/typed.so")
        archive.writestr("sources/typed.c", (HERE / "typed.c").read_text())
    shutil.rmtree(work)
    return target


def build_typed_python(out: Path) -> Path:
    """tests/foreign/typed_slave.py built by pythonfmu, in a child process (pythonfmu
    imports the script to build it)."""
    stage = out / "typed_slave.build"
    stage.mkdir(parents=True, exist_ok=True)
    shutil.copy(HERE / "typed_slave.py", stage / "typed_slave.py")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", "typed_slave.py",
                    "-d", str(out)], cwd=stage, check=True, capture_output=True)
    shutil.rmtree(stage)
    return out / "TypedSlave.fmu"


SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


@dataclass
class Foreign:
    """A system to write as another tool would: components (name -> (member, FMU)),
    connections (("a.x", "b.y"), with the connector types), bindings by component:
    inline (name -> (SSV type, text)) or in ``.ssv`` members (component -> member), the
    ``.ssv`` files' own values (member -> {name: (type, text)})."""

    name: str
    components: dict[str, tuple[str, Path]]
    connections: list[tuple[str, str, str]] = field(default_factory=list)  # from, to, type
    inline: dict[str, dict[str, tuple[str, str]]] = field(default_factory=dict)
    external: dict[str, str] = field(default_factory=dict)
    ssv_files: dict[str, dict[str, tuple[str, str]]] = field(default_factory=dict)
    stop_time: float | None = None
    pyssp: bool = False  #: write the .ssv files with pyssp-standard
    #: The units pyssp writes for the Reals (it writes one always; "" for none): the FMU's
    #: own, since a unit other than the FMU's is refused (pythonfmu's slave declares none).
    ssv_units: dict[str, str] = field(default_factory=lambda: dict(TYPED_UNITS))


def _ssv_by_pyssp(values: dict[str, tuple[str, str]], folder: Path,
                  units: dict[str, str]) -> bytes:
    from pyssp_standard.ssv import SSV as PYSSP_SSV

    target = folder / "values.ssv"
    target.unlink(missing_ok=True)
    with PYSSP_SSV(target, mode="w") as ssv:
        for name, (kind, text) in values.items():
            # SSV's Enumeration names the enumeration type beside the item (pyssp needs it).
            # pyssp writes a Real's unit always: the FMU's own ("" where it has none).
            ssv.add_parameter(name, kind, value=text,
                              name="Mode" if kind == "Enumeration" else None,
                              unit=units.get(name, "") if kind == "Real" else None)
    return target.read_bytes()


def _ssv_by_hand(values: dict[str, tuple[str, str]]) -> bytes:
    ET.register_namespace("ssv", SSV)
    root = ET.Element(f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": "values"})
    params = ET.SubElement(root, f"{{{SSV}}}Parameters")
    for name, (kind, text) in values.items():
        p = ET.SubElement(params, f"{{{SSV}}}Parameter", {"name": name})
        ET.SubElement(p, f"{{{SSV}}}{kind}", {"value": text})
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_foreign_ssp(system: Foreign, target: Path) -> Path:
    """Write ``system`` as an SSP 1.0 archive; returns ``target``."""
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("ssv", SSV)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription",
                      {"version": "1.0", "name": system.name, "generationTool": "a test"})
    sys_el = ET.SubElement(root, f"{{{SSD}}}System", {"name": system.name})
    elements = ET.SubElement(sys_el, f"{{{SSD}}}Elements")
    kinds: dict[str, dict[str, tuple[str, str]]] = {c: {} for c in system.components}
    for a, b, kind in system.connections:
        ac, av = a.split(".", 1)
        bc, bv = b.split(".", 1)
        kinds[ac][av] = ("output", kind)
        kinds[bc][bv] = ("input", kind)
    for name, (member, _) in system.components.items():
        comp = ET.SubElement(elements, f"{{{SSD}}}Component", {
            "name": name, "type": "application/x-fmu-sharedlibrary", "source": member})
        connectors = ET.SubElement(comp, f"{{{SSD}}}Connectors")
        for variable, (direction, kind) in kinds[name].items():
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector",
                                      {"name": variable, "kind": direction})
            ET.SubElement(connector, f"{{{SSC}}}{kind}")
        if name in system.inline or name in system.external:
            bindings = ET.SubElement(comp, f"{{{SSD}}}ParameterBindings")
            if name in system.external:
                ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding",
                              {"source": system.external[name]})
            if name in system.inline:
                binding = ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding")
                holder = ET.SubElement(binding, f"{{{SSD}}}ParameterValues")
                pset = ET.SubElement(holder, f"{{{SSV}}}ParameterSet",
                                     {"version": "1.0", "name": name})
                params = ET.SubElement(pset, f"{{{SSV}}}Parameters")
                for param, (kind, text) in system.inline[name].items():
                    p = ET.SubElement(params, f"{{{SSV}}}Parameter", {"name": param})
                    ET.SubElement(p, f"{{{SSV}}}{kind}", {"value": text})
    connections = ET.SubElement(sys_el, f"{{{SSD}}}Connections")
    for a, b, _ in system.connections:
        ac, av = a.split(".", 1)
        bc, bv = b.split(".", 1)
        ET.SubElement(connections, f"{{{SSD}}}Connection", {
            "startElement": ac, "startConnector": av, "endElement": bc, "endConnector": bv})
    if system.stop_time is not None:
        ET.SubElement(root, f"{{{SSD}}}DefaultExperiment",
                      {"startTime": "0", "stopTime": repr(system.stop_time)})
    ET.indent(root)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd",
                         ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        for member, fmu in dict(system.components.values()).items():
            archive.write(fmu, member)
        for member, values in system.ssv_files.items():
            data = (_ssv_by_pyssp(values, target.parent, system.ssv_units) if system.pyssp
                    else _ssv_by_hand(values))
            archive.writestr(member, data)
    return target


#: A model description only (no binary): Enumeration, Integer and Real parameters, a Real output:
#: the hostile files of ``hostile_ssp``, refused before anything is loaded.
_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Thing" guid="{{thing}}">
  <CoSimulation modelIdentifier="Thing"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="{item}"/></Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="mode" valueReference="1" causality="parameter"
                    variability="fixed"><Enumeration declaredType="Mode" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="2" causality="parameter"
                    variability="fixed"><Integer start="4"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="4" causality="parameter"
                    variability="fixed"><Real start="1.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3"/></Outputs></ModelStructure>
</fmiModelDescription>
"""

_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="S"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="S"><ssd:Elements>
    <ssd:Component name="t" type="application/x-fmu-sharedlibrary" source="resources/t.fmu">
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="t"><ssv:Parameters>{parameters}
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component>
  </ssd:Elements></ssd:System>
  <ssd:DefaultExperiment startTime="{start}" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"""


def hostile_ssp(target: Path, *, item: str = "1", parameters: str = "",
                start: str = "0.0", stop: str = "0.1") -> Path:
    """An .ssp of one component ``t`` whose FMU (a model description only) gives its
    enumeration item the value ``item``; ``parameters``: ssv:Parameter elements bound;
    ``start``, ``stop``: the DefaultExperiment's startTime and stopTime."""
    fmu = io.BytesIO()
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", _DESCRIPTION.format(item=item))
    with zipfile.ZipFile(target, "w") as archive:
        archive.writestr("SystemStructure.ssd", _SSD.format(parameters=parameters,
                                                            start=start, stop=stop))
        archive.writestr("resources/t.fmu", fmu.getvalue())
    return target
