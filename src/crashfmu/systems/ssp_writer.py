"""A system written as an SSP 1.0 archive (``write_ssp``), as ``crashfmu.systems.ssp``
reads it back: its FMUs, and its .ssd (``ssd_bytes``) of the components and their
connectors (each in its FMU variable's unit, defined in ``ssd:Units``), bindings,
connections, crashfmu's annotation (what it records, the parameters that follow another,
the occupant of its metrics) and its default experiment.
"""

from __future__ import annotations

import io
import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import write_archive
from .ssd_checks import BASE_UNITS
from .ssp import ANNOTATION, CRASHFMU, SSC, SSD, ModelIdentity, SystemDefinition, identity_of
from .ssv import SSV, ssv_value

__all__ = ["ssd_bytes", "write_ssp"]


def ssd_bytes(system: SystemDefinition,
              identities: dict[str, ModelIdentity] | None = None) -> bytes:
    """The .ssd of ``system``; with its FMUs' ``identities`` (by model name), each
    connector carries its variable's unit, and ``ssd:Units`` defines each unit that its
    FMUs define alike, so that another SSP tool sees them without opening the FMUs."""
    identities = identities or {}
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("ssv", SSV)
    ET.register_namespace("cf", CRASHFMU)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription",
                      {"version": "1.0", "name": system.name})
    if system.description:
        root.set("description", system.description)
    sys_el = ET.SubElement(root, f"{{{SSD}}}System", {"name": system.name})
    elements = ET.SubElement(sys_el, f"{{{SSD}}}Elements")
    used: dict[str, dict[str, str]] = {c: {} for c in system.components}
    units_used: dict[str, list[ET.Element]] = {}  # unit -> the connectors' ssc:Real in it
    for (a, av), (b, bv) in system.connections:
        used[a][av] = "output"
        used[b][bv] = "input"
    for name, model in system.components.items():
        comp = ET.SubElement(elements, f"{{{SSD}}}Component", {
            "name": name, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{model}.fmu"})
        connectors = ET.SubElement(comp, f"{{{SSD}}}Connectors")
        declared = identities[model].variables if model in identities else {}
        for variable, kind in used[name].items():
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector",
                                      {"name": variable, "kind": kind})
            fmi_type, _, unit = declared.get(variable, ("", "", ""))
            fmi_type = fmi_type or "Real"
            # Each connector of its variable's type (an Enumeration as its integer, which
            # needs no ssc:Enumerations): an Integer phase was written as an ssc:Real.
            typed = ET.SubElement(connector, f"{{{SSC}}}"
                                  + ("Integer" if fmi_type == "Enumeration" else fmi_type))
            if unit and fmi_type == "Real":
                units_used.setdefault(unit, []).append(typed)
        values = system.bound_values(name)
        if values:
            bindings = ET.SubElement(comp, f"{{{SSD}}}ParameterBindings")
            binding = ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding")
            holder = ET.SubElement(binding, f"{{{SSD}}}ParameterValues")
            pset = ET.SubElement(holder, f"{{{SSV}}}ParameterSet",
                                 {"version": "1.0", "name": name})
            params = ET.SubElement(pset, f"{{{SSV}}}Parameters")
            for param, value in values.items():
                p = ET.SubElement(params, f"{{{SSV}}}Parameter", {"name": param})
                kind, text = ssv_value(system.parameter_types.get(f"{name}.{param}", "Real"),
                                        value)
                ET.SubElement(p, f"{{{SSV}}}{kind}", {"value": text})
    connections = ET.SubElement(sys_el, f"{{{SSD}}}Connections")
    for (a, av), (b, bv) in system.connections:
        ET.SubElement(connections, f"{{{SSD}}}Connection", {
            "startElement": a, "startConnector": av, "endElement": b, "endConnector": bv})
    if system.record or system.follows or system.occupant:
        # The System's own Annotations element is of SSD's namespace, its entries of SSC's.
        annotations = ET.SubElement(sys_el, f"{{{SSD}}}Annotations")
        annotation = ET.SubElement(annotations, f"{{{SSC}}}Annotation", {"type": ANNOTATION})
        ours = ET.SubElement(annotation, f"{{{CRASHFMU}}}System")
        for column, (component, variable) in system.record.items():
            ET.SubElement(ours, f"{{{CRASHFMU}}}Record",
                          {"column": column, "element": component, "variable": variable})
        for parameter, source in system.follows.items():
            ET.SubElement(ours, f"{{{CRASHFMU}}}Follows",
                          {"parameter": parameter, "source": source})
        if system.occupant:
            ET.SubElement(ours, f"{{{CRASHFMU}}}Metrics", {"occupant": system.occupant})
    _write_units(root, units_used, identities)
    # (No stopTime where none is known: a rewritten system does not run the 0.15 s stand-in.)
    ET.SubElement(root, f"{{{SSD}}}DefaultExperiment",
                  {"startTime": "0.0", "stopTime": repr(system.stop_time)}
                  if system.stop_source else {"startTime": "0.0"})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _write_units(root: ET.Element, units: dict[str, list[ET.Element]],
                 identities: dict[str, ModelIdentity]) -> None:
    """``ssd:Units`` (after the System, as SSP 1.0's schema orders them) of each of
    ``units`` that the FMUs define alike and as SSP can write it (whole exponents, a
    finite factor other than 0, a finite offset), and that unit on its connectors' Real:
    SSP's unit names a definition of ``ssd:Units``, so a unit that is not so defined (no
    FMU defines it, two define it otherwise) is left off its connectors."""
    definitions: dict[str, set[tuple[float, ...]]] = {}
    for identity in identities.values():
        for unit, bases in identity.unit_bases.items():
            if unit in units:
                definitions.setdefault(unit, set()).add(bases)
    alike = {unit: next(iter(b)) for unit, b in sorted(definitions.items())
             if len(b) == 1 and _writable(next(iter(b)))}
    if not alike:
        return
    holder = ET.SubElement(root, f"{{{SSD}}}Units")
    for unit, (*exponents, factor, offset) in alike.items():
        given = {b: f"{e:.0f}" for b, e in zip(BASE_UNITS, exponents, strict=True) if e}
        given |= {"factor": repr(factor)} if factor != 1.0 else {}
        given |= {"offset": repr(offset)} if offset != 0.0 else {}
        ET.SubElement(ET.SubElement(holder, f"{{{SSC}}}Unit", {"name": unit}),
                      f"{{{SSC}}}BaseUnit", given)
        for real in units[unit]:
            real.set("unit", unit)


def _writable(bases: tuple[float, ...]) -> bool:
    """Whether an FMU's BaseUnit is one an ssc:BaseUnit holds as crashfmu reads it back:
    whole exponents of an xs:int, a finite factor other than 0, a finite offset."""
    *exponents, factor, offset = bases
    return (all(e.is_integer() and -(2**31) <= e < 2**31 for e in exponents)
            and math.isfinite(factor) and factor != 0.0 and math.isfinite(offset))


def write_ssp(system: SystemDefinition, fmus: dict[str, Path], target: str | Path) -> Path:
    """Write the system as an SSP 1.0 archive with its FMUs; ``fmus`` maps model name to
    a built .fmu. The archive's bytes depend only on its content (fixed time stamps)."""
    target = Path(target)
    payloads = {model: Path(fmus[model]).read_bytes()
                for model in sorted(set(system.components.values()))}
    identities = {}
    for model, payload in payloads.items():
        with zipfile.ZipFile(io.BytesIO(payload)) as fmu:
            identities[model] = identity_of(ET.fromstring(fmu.read("modelDescription.xml")))
    members = {"SystemStructure.ssd": ssd_bytes(system, identities)}
    for model, payload in payloads.items():
        members[f"resources/{model}.fmu"] = payload
    return write_archive(members, target)
