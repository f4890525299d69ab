"""Systems of coupled FMUs as SSP 1.0: the definition, writing a .ssp, reading one back.

A system's source is a small TOML file in ``system_models/systems/`` (components, bound
parameter values, connections, what a run records). ``write_ssp`` turns it into an SSP 1.0
archive: the ``SystemStructure.ssd`` with inline ParameterBindings on each component, and
the FMUs under ``resources/``. ``read_ssp`` reads any such archive (or folder, or .ssd) back
into the same ``SystemDefinition``, which is what the project's own master runs.

What SSP has no element for travels in an annotation of the system
(``type="org.crashfmu.system"``), which other tools skip: the recorded columns, the
parameters that follow another one unless set (an occupant starts at the vehicle's speed),
and the component whose energy the restraint metrics share out.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

from ..archive import check_member_name, open_archive, read_member
from ..errors import InputError
from .follows import RULES, rule_value

__all__ = ["SystemDefinition", "load_system_source", "read_ssp", "write_ssp"]

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: The namespace and annotation type of what crashfmu adds to a system (see above).
CRASHFMU = "urn:crashfmu:system:1"
ANNOTATION = "org.crashfmu.system"
_NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "cf": CRASHFMU}


@dataclass(frozen=True)
class SystemDefinition:
    """Components (instance name -> model name), bound parameters ("component.param" ->
    value, SI units), connections ((from component, variable), (to component, variable)),
    and the default experiment [s]."""

    name: str
    components: dict[str, str]
    parameters: dict[str, float]
    connections: tuple[tuple[tuple[str, str], tuple[str, str]], ...]
    stop_time: float = 0.15
    step_size: float = 1e-4
    description: str = ""
    sources: dict[str, str] = field(default_factory=dict)  #: component -> FMU in the archive
    container: bool = False  #: crashfmu build also packs it as one container FMU
    #: What a run records at each communication point: column -> (component, variable).
    #: Empty: every output of every component, as "component.variable".
    record: dict[str, tuple[str, str]] = field(default_factory=dict)
    #: Parameters that take another's value unless set themselves: "occupant.speed" ->
    #: "vehicle.speed" (both start together).
    follows: dict[str, str] = field(default_factory=dict)
    #: The component whose mass and initial speed give the energy the restraint metrics
    #: share out ("" if the system has none).
    occupant: str = ""

    def with_parameters(self, values: dict[str, float]) -> SystemDefinition:
        """A copy with some bound values changed ("component.param" -> value).

        Raises ValueError for a name that is not ``component.parameter`` of a component.
        """
        for key in values:
            component, _, param = key.partition(".")
            if component not in self.components or not param:
                raise InputError(f"{key!r} is not a parameter of this system: write "
                                 f"COMPONENT.PARAMETER with a component of "
                                 f"{', '.join(self.components)}")
        return replace(self, parameters={**self.parameters, **values})

    def bound(self, component: str) -> dict[str, float]:
        """The values bound to one component, by parameter name."""
        prefix = component + "."
        return {k[len(prefix):]: v for k, v in self.parameters.items() if k.startswith(prefix)}


def _dotted(text: str, where: str) -> tuple[str, str]:
    component, dot, variable = str(text).partition(".")
    if not (dot and component and variable):
        raise InputError(f"{where} = {text!r}: write COMPONENT.VARIABLE, e.g. vehicle.x")
    return component, variable


def load_system_source(path: str | Path) -> SystemDefinition:
    """A system from its TOML source (see ``system_models/systems/``).

    Raises ValueError naming the file and the key for what cannot be right: a component
    that is not declared, a name that is not COMPONENT.VARIABLE.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        components = dict(data["components"])
        connections = tuple((_dotted(item["from"], "from"), _dotted(item["to"], "to"))
                            for item in data.get("connections", []))
        record = {str(column): _dotted(source, f"[record] {column}")
                  for column, source in data.get("record", {}).items()}
        system = SystemDefinition(
            name=data["name"], components=components,
            parameters={k: float(v) for k, v in data.get("parameters", {}).items()},
            connections=connections,
            stop_time=float(data.get("stop_time", 0.15)),
            step_size=float(data.get("step_size", 1e-4)),
            description=str(data.get("description", "")),
            container=bool(data.get("container", False)), record=record,
            follows={str(k): str(v) for k, v in data.get("follows", {}).items()},
            occupant=str(data.get("metrics", {}).get("occupant", "")))
    except (KeyError, TypeError, ValueError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: {error}") from None
    used = [c for link in system.connections for c, _ in link]
    used += [c for c, _ in system.record.values()]
    used += [key.partition(".")[0] for key in (*system.parameters, *system.follows,
                                               *(v for v in system.follows.values()
                                                 if v not in RULES))]
    used += [system.occupant] if system.occupant else []
    unknown = sorted(set(used) - set(system.components))
    if unknown:
        raise InputError(f"{path}: {', '.join(unknown)} is not a component of {system.name} "
                         f"(its components: {', '.join(system.components)})")
    # A parameter that follows a rule is bound to the rule's value for the bound vehicle,
    # so that an engine that reads the .ssp alone runs what crashfmu runs.
    ruled = {follower: rule_value(rule, system, {}, follower)[0]
             for follower, rule in system.follows.items()
             if rule in RULES}
    return system.with_parameters(ruled) if ruled else system


def _ssd(system: SystemDefinition) -> bytes:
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
    for (a, av), (b, bv) in system.connections:
        used[a][av] = "output"
        used[b][bv] = "input"
    for name, model in system.components.items():
        comp = ET.SubElement(elements, f"{{{SSD}}}Component", {
            "name": name, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{model}.fmu"})
        connectors = ET.SubElement(comp, f"{{{SSD}}}Connectors")
        for variable, kind in used[name].items():
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector",
                                      {"name": variable, "kind": kind})
            ET.SubElement(connector, f"{{{SSC}}}Real")
        values = system.bound(name)
        if values:
            bindings = ET.SubElement(comp, f"{{{SSD}}}ParameterBindings")
            binding = ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding")
            holder = ET.SubElement(binding, f"{{{SSD}}}ParameterValues")
            pset = ET.SubElement(holder, f"{{{SSV}}}ParameterSet",
                                 {"version": "1.0", "name": name})
            params = ET.SubElement(pset, f"{{{SSV}}}Parameters")
            for param, value in values.items():
                p = ET.SubElement(params, f"{{{SSV}}}Parameter", {"name": param})
                ET.SubElement(p, f"{{{SSV}}}Real", {"value": repr(float(value))})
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
    ET.SubElement(root, f"{{{SSD}}}DefaultExperiment",
                  {"startTime": "0.0", "stopTime": repr(system.stop_time)})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(system: SystemDefinition, fmus: dict[str, Path], target: str | Path) -> Path:
    """Write the system as an SSP 1.0 archive with its FMUs; ``fmus`` maps model name to
    a built .fmu. The archive's bytes depend only on its content (fixed time stamps)."""
    target = Path(target)
    members = {"SystemStructure.ssd": _ssd(system)}
    for model in sorted(set(system.components.values())):
        members[f"resources/{model}.fmu"] = Path(fmus[model]).read_bytes()
    from ..archive import write_archive

    return write_archive(members, target)


def read_ssp(path: str | Path) -> SystemDefinition:
    """The system of an SSP 1.0 archive, an unpacked folder, or its .ssd file.

    An archive is opened through ``crashfmu.archive.open_archive`` (member names, sizes and
    links checked before anything is unpacked). Each component's ``source`` must be a
    relative path inside the archive (``check_member_name``): it is where its FMU is read
    from and unpacked to. Raises InputError (a ValueError) naming the file and what is
    wrong with it: also for two components of one name, a connection, record, follower or
    metrics entry naming no component, and a parameter bound twice.
    """
    path = Path(path)
    try:
        if path.is_dir():
            text = (path / "SystemStructure.ssd").read_bytes()
        elif path.suffix.lower() == ".ssd":
            text = path.read_bytes()
        else:
            if not path.is_file():
                raise FileNotFoundError(path)
            with open_archive(path, str(path),
                              "an SSP archive, a zip with a SystemStructure.ssd") as archive:
                text = read_member(archive, "SystemStructure.ssd", str(path),
                                   "an SSP archive is a zip with a SystemStructure.ssd")
        root = ET.fromstring(text)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file or folder") from None
    except ET.ParseError as error:
        raise InputError(f"{path}: SystemStructure.ssd is not valid XML ({error})") from None
    system = root.find("ssd:System", _NS)
    if system is None:
        raise InputError(f"{path}: SystemStructure.ssd has no System element")
    components: dict[str, str] = {}
    sources: dict[str, str] = {}
    parameters: dict[str, float] = {}
    for comp in system.iterfind("ssd:Elements/ssd:Component", _NS):
        name = comp.get("name", "")
        if not name:
            raise InputError(f"{path}: a Component has no name; each needs a name of its "
                             f"own")
        if name in components:
            raise InputError(f"{path}: two components are named {name!r}; each component "
                             f"needs a name of its own")
        source = check_member_name(comp.get("source", ""), str(path),
                                   f"source of component {name!r}")
        # A source is a URI reference, which libcosim resolves itself: a '%' escape, a
        # query or a fragment would make the member checked here another than the one
        # it loads ('resources/%2E%2E/x.fmu').
        if any(c in source for c in "%?#"):
            raise InputError(f"{path}: the source of component {name!r} ({source!r}) "
                             f"contains '%', '?' or '#'; it must be a plain relative path "
                             f"inside the archive, without URI escapes, query or fragment")
        sources[name] = source
        components[name] = PurePosixPath(source).stem
        for p in comp.iterfind(".//ssv:Parameter", _NS):
            real = p.find("ssv:Real", _NS)
            if real is not None:
                key = f"{name}.{p.get('name')}"
                if key in parameters:
                    raise InputError(f"{path}: {key} is bound twice (to {parameters[key]!r} "
                                     f"and {real.get('value')!r}); bind each parameter once")
                try:
                    parameters[key] = float(real.get("value", "nan"))
                except ValueError:
                    raise InputError(f"{path}: {key} is bound to {real.get('value')!r}, "
                                     f"which is not a number") from None
    connections = tuple(
        ((c.get("startElement", ""), c.get("startConnector", "")),
         (c.get("endElement", ""), c.get("endConnector", "")))
        for c in system.iterfind("ssd:Connections/ssd:Connection", _NS))
    experiment = root.find("ssd:DefaultExperiment", _NS)
    stop_text = experiment.get("stopTime", "0.15") if experiment is not None else "0.15"
    try:
        stop = float(stop_text)
    except ValueError:
        raise InputError(f"{path}: DefaultExperiment stopTime {stop_text!r} is not a "
                         f"number") from None
    ours = system.find(f"ssd:Annotations/ssc:Annotation[@type='{ANNOTATION}']/cf:System", _NS)
    record: dict[str, tuple[str, str]] = {}
    follows: dict[str, str] = {}
    occupant = ""
    if ours is not None:
        record = {r.get("column", ""): (r.get("element", ""), r.get("variable", ""))
                  for r in ours.iterfind("cf:Record", _NS)}
        follows = {f.get("parameter", ""): f.get("source", "")
                   for f in ours.iterfind("cf:Follows", _NS)}
        metrics = ours.find("cf:Metrics", _NS)
        occupant = "" if metrics is None else metrics.get("occupant", "")
    named = [("a connection", c) for link in connections for c, _ in link]
    named += [(f"the recorded column {column!r}", c) for column, (c, _) in record.items()]
    # A follower is COMPONENT.PARAMETER; what it follows is one too, or a rule ("5-30").
    named += [(f"Follows {key!r}", key.partition(".")[0])
              for pair in follows.items() for key in pair if key not in RULES]
    named += [("Metrics occupant", occupant)] if occupant else []
    for what, component in named:
        if component not in components:
            raise InputError(f"{path}: {what} names the component {component!r}, which the "
                             f"system does not have (its components: "
                             f"{', '.join(components) or 'none'})")
    return SystemDefinition(root.get("name", path.stem), components, parameters,
                            connections, stop_time=stop,
                            description=root.get("description", ""), sources=sources,
                            record=record, follows=follows, occupant=occupant)
