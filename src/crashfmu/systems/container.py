"""A system packed as one FMU: fmpy's container FMU around the system's FMUs.

For toolchains that take one FMU, not an SSP: the container steps the nested FMUs at a
fixed internal step and exchanges their values itself. Built from an SSP, containers drop
its parameter bindings, so the bound values are given through the container's own
configuration instead: each becomes a parameter of the container (``belt.slack``, ...),
mapped onto the component's parameter, with the bound value as its start value. The
container's outputs are the columns the system records (``record_columns``).
"""

from __future__ import annotations

import copy
import hashlib
import tempfile
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

from ..archive import write_archive
from ..errors import InputError
from ..model.spec import UNITS
from .ssp import SystemDefinition

if TYPE_CHECKING:
    from fmpy.container_fmu.config import Configuration

__all__ = ["build_container"]


def build_container(system: SystemDefinition, fmus: dict[str, Path], target: str | Path,
                    *, step: float | None = None) -> Path:
    """Write ``system`` as one FMI 2.0 co-simulation FMU at ``target``.

    ``fmus`` maps each component to its .fmu; ``step`` [s] is the container's fixed
    internal step (default: the system's). Returns the path written.
    """
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (
        BaseUnit,
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
        Unit,
        Unknown,
    )

    from ..archive import fmu_description
    from ..fmu.host import model_description_of
    from .master import record_columns  # (numpy: imported when a container is built)

    h = system.step_size if step is None else step
    components, variables = {}, {}
    for name in system.components:
        # The container's binary loads each part by its model identifier: checked first.
        fmu_description(Path(fmus[name]), str(fmus[name]))
        md = model_description_of(fmus[name], name)
        components[name] = Component(name=name, filename=Path(fmus[name]), modelDescription=md)
        variables[name] = {v.name: v for v in md.modelVariables}
    mappings: dict[ModelVariable, list[tuple[Component, ModelVariable]]] = {}
    exposed = [ModelVariable(type="Real", variability="continuous", causality="independent",
                             name="time")]
    for key, value in system.parameters.items():
        component, _, param = key.partition(".")
        own = variables[component][param]
        var = ModelVariable(type="Real", variability="fixed", causality="parameter",
                            name=key, start=repr(float(value)), unit=own.unit,
                            description=own.description)
        exposed.append(var)
        mappings[var] = [(components[component], own)]
    component_outputs = {c: [n for n, v in found.items() if v.causality == "output"]
                         for c, found in variables.items()}
    for column, (component, name) in record_columns(system, component_outputs).items():
        own = variables[component][name]
        # An Integer output (CrashPulse's phase, recorded where [record] lists none) keeps
        # its type: exposed as a Real, the container's fmi2GetReal on it fails.
        integer = own.type == "Integer"
        var = ModelVariable(type="Integer" if integer else "Real",
                            variability="discrete" if integer else "continuous",
                            causality="output", initial="calculated", name=column,
                            unit=None if integer else own.unit, description=own.description)
        exposed.append(var)
        mappings[var] = [(components[component], own)]
    used = sorted({v.unit for v in exposed if v.unit})
    units = [Unit(name=u, baseUnit=BaseUnit(**UNITS[u]) if UNITS.get(u) else None)
             for u in used]
    outputs = [v for v in exposed if v.causality == "output"]
    # The GUID follows what the container is made of: its parts (by their own GUIDs), its
    # variables, connections and step.
    content = hashlib.sha256(repr((
        system.name, sorted((n, c.modelDescription.guid) for n, c in components.items()),
        sorted((v.name, v.start) for v in exposed), sorted(system.connections), h)).encode())
    description = ModelDescription(
        fmiVersion="2.0", modelName=system.name,
        instantiationToken="{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}",
        description=system.description, unitDefinitions=units,
        defaultExperiment=DefaultExperiment(startTime="0", stopTime=repr(system.stop_time),
                                            stepSize=repr(h)),
        # With pythonfmu builds inside, the host process must be Python; with native
        # ones, any host will do.
        coSimulation=CoSimulation(fixedInternalStepSize=h, needsExecutionTool=any(
            c.modelDescription.coSimulation.needsExecutionTool
            for c in components.values())),
        modelVariables=exposed,
        outputs=[Unknown(variable=v, dependencies=[]) for v in outputs],
        initialUnknowns=[Unknown(variable=v) for v in outputs])

    def as_float64(variable: ModelVariable) -> ModelVariable:
        # The container's binary names FMI 2.0's Real "Float64"; fmpy 0.3.32 translates
        # that for the container's own variables but not for connections.
        twin = copy.copy(variable)
        twin.type = "Float64"
        return twin

    connections = [Connection(components[a], [as_float64(variables[a][av])], components[b],
                              [as_float64(variables[b][bv])])
                   for (a, av), (b, bv) in system.connections]
    configuration = Configuration(parallelDoStep=False, modelDescription=description,
                                  components=list(components.values()),
                                  connections=connections, variableMappings=mappings)
    target = Path(target)
    with tempfile.TemporaryDirectory(prefix="crashfmu_container_") as work:
        members = _container_members(configuration, Path(work))
    write_archive(members, target)
    return target


#: Where fmpy keeps its container binary for each FMI 2.0 platform folder, under
#: ``fmpy/container_fmu/binaries/``. For darwin64, fmpy 0.3.32 copies its aarch64 build and
#: then its x86_64 build over it, so its containers hold the x86_64 one.
_CONTAINER_BINARIES = {"darwin64": "x86_64-darwin/container_fmu.dylib",
                       "linux64": "x86_64-linux/container_fmu.so",
                       "win64": "x86_64-windows/container_fmu.dll"}


def _container_members(configuration: Configuration, work: Path) -> dict[str, bytes]:
    """The members of the container FMU of ``configuration``, by name: what fmpy's
    ``create_container_fmu`` puts in it, less what does not belong there.

    fmpy 0.3.32 unpacks the components into a folder and zips that folder, so a truncated
    copy of the archive (``Container.zip``) ends up inside; and it ships its container
    binary for every platform, also where the components have no binary. Repacking its
    archive deflated about 5 MB twice per container (about 0.4 s of a 0.55 s container).
    So the archive is assembled here instead: the model description and ``container.json``
    by fmpy's own writers (written in ``work``), each component's members under
    ``resources/<its file's stem>/``, where fmpy puts them and its configuration looks
    for them, and ``binaries/<platform>/`` for each platform every component has a binary
    for. Names in sorted order, for archives whose bytes follow their content.
    """
    import fmpy.container_fmu.cli
    from fmpy.container_fmu import write_configuration
    from fmpy.model_description import write_model_description

    from ..archive import check_member_name, open_archive, read_member, same_file_key

    description = configuration.modelDescription
    description.coSimulation.modelIdentifier = "container_fmu"  # the name of fmpy's binary
    for number, variable in enumerate(description.modelVariables):
        variable.valueReference = number  # numbered as fmpy's container binary reads them
    write_model_description(description, work / "modelDescription.xml")
    write_configuration(configuration, work / "container.json")
    members = {"modelDescription.xml": (work / "modelDescription.xml").read_bytes(),
               "resources/container.json": (work / "container.json").read_bytes()}
    platforms = []
    folders: dict[str, Path] = {}  # each component's folder, as macOS and Windows see it
    for component in configuration.components:
        where = str(component.filename)
        path = Path(component.filename)
        stem = path.stem
        first = folders.setdefault(same_file_key(stem), path)
        if first != path and first.read_bytes() != path.read_bytes():
            raise InputError(f"{first} and {where}: the container puts each component's "
                             f"FMU under resources/<its file's name>/, and these two are "
                             f"different FMUs in one folder; give them different file "
                             f"names")
        with open_archive(component.filename, where) as archive:  # an attacker's archive
            names = [i.filename for i in archive.infolist() if not i.is_dir()]
            for name in names:
                inside = check_member_name(f"resources/{stem}/{name}",
                                           f"the container of {where}")
                members[inside] = read_member(archive, name, where)
        platforms.append({n.split("/")[1] for n in names
                          if n.startswith("binaries/") and n.count("/") >= 2})
    shipped = Path(fmpy.container_fmu.cli.__file__).parent / "binaries"
    for platform in sorted(set.intersection(*platforms) & _CONTAINER_BINARIES.keys()):
        binary = shipped / _CONTAINER_BINARIES[platform]
        members[f"binaries/{platform}/{binary.name}"] = binary.read_bytes()
    return dict(sorted(members.items()))
