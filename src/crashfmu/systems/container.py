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
from ..errors import BuildError, InputError
from ..model.spec import UNITS
from .ssp import SystemDefinition

if TYPE_CHECKING:
    from fmpy.container_fmu.config import Configuration

__all__ = ["build_container", "container_configuration"]


def build_container(system: SystemDefinition, fmus: dict[str, Path], target: str | Path,
                    *, step: float | None = None) -> Path:
    """Write ``system`` as one FMI 2.0 co-simulation FMU at ``target``.

    ``fmus`` maps each component to its .fmu; ``step`` [s] is the container's fixed
    internal step (default: the system's). Returns the path written.
    """
    configuration = container_configuration(system, fmus, step=step)
    target = Path(target)
    with tempfile.TemporaryDirectory(prefix="crashfmu_container_") as work:
        members = _container_members(configuration, Path(work))
    write_archive(members, target)
    return target


def container_configuration(system: SystemDefinition, fmus: dict[str, Path], *,
                            step: float | None = None) -> Configuration:
    """fmpy's configuration of the container FMU of ``system`` (``build_container``'s
    arguments): its parts, connections, and its own description, whose variables are the
    system's bound parameters and recorded columns."""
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

    def variable(component: str, name: str, use: str) -> ModelVariable:
        # A part given the wrong FMU: said with the FMU, not a KeyError.
        if name not in variables[component]:
            raise InputError(f"{fmus[component]}: has no variable {name!r}, which "
                             f"{system.name} {use} as {component}.{name}; is it the FMU "
                             f"of {component}?")
        return variables[component][name]

    mappings: dict[ModelVariable, list[tuple[Component, ModelVariable]]] = {}
    exposed = [ModelVariable(type="Real", variability="continuous", causality="independent",
                             name="time")]
    for key, value in system.parameters.items():
        component, _, param = key.partition(".")
        own = variable(component, param, "binds")
        var = ModelVariable(type="Real", variability="fixed", causality="parameter",
                            name=key, start=repr(float(value)), unit=own.unit,
                            description=own.description)
        exposed.append(var)
        mappings[var] = [(components[component], own)]
    component_outputs = {c: [n for n, v in found.items() if v.causality == "output"]
                         for c, found in variables.items()}
    for column, (component, name) in record_columns(system, component_outputs).items():
        own = variable(component, name, "records")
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

    connections = [Connection(components[a], [as_float64(variable(a, av, "connects"))],
                              components[b], [as_float64(variable(b, bv, "connects"))])
                   for (a, av), (b, bv) in system.connections]
    return Configuration(parallelDoStep=False, modelDescription=description,
                         components=list(components.values()), connections=connections,
                         variableMappings=mappings)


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
    archive deflated about 5 MB twice per container (0.35-0.5 s of a 0.6-0.75 s container
    of native parts). So the archive is assembled here instead: the model description and
    ``container.json`` by fmpy's own writers (written in ``work``), each component's
    members under ``resources/<its file's name without .fmu>/``, where fmpy puts them and
    its configuration looks for them, and ``binaries/<platform>/`` for each platform every
    component has a binary for. Names in sorted order, for archives whose bytes follow
    their content. ``tests/test_conformance.py`` checks the members against what fmpy's
    own ``create_container_fmu`` writes, so that a release of fmpy that changes it is
    seen.
    """
    import fmpy
    import fmpy.container_fmu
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
    platforms: dict[str, set[str]] = {}  # by the part's file
    # Each component's folder in resources/, by its name as macOS and Windows see it
    # (case and Unicode form ignored), beside the one file there.
    folders: dict[str, Path | None] = {same_file_key("container.json"): None}
    for component in configuration.components:
        where = str(component.filename)
        path = Path(component.filename)
        stem = check_member_name(path.stem, where, "file name (without .fmu: the name of "
                                                   "its folder inside the container)")
        key = same_file_key(stem)
        if key in folders:
            first = folders[key]
            if first is None:
                raise InputError(f"{where}: the container puts each part under resources/"
                                 f"<its file's name without .fmu>/, and resources/"
                                 f"container.json is the container's own configuration; "
                                 f"rename the file")
            if first != path and (first.stem != stem
                                  or first.read_bytes() != path.read_bytes()):
                raise InputError(f"{first} and {where}: the container puts each part under "
                                 f"resources/<its file's name without .fmu>/, and these two "
                                 f"would share one folder (on macOS and Windows, names that "
                                 f"differ only in case are one) as different FMUs or under "
                                 f"two spellings; give them different file names")
            continue  # the same FMU for another part: its folder is there already
        folders[key] = path
        with open_archive(component.filename, where) as archive:  # an attacker's archive
            names = [i.filename for i in archive.infolist() if not i.is_dir()]
            for name in names:
                inside = check_member_name(f"resources/{stem}/{name}",
                                           f"the container of {where}")
                members[inside] = read_member(archive, name, where)
        platforms[where] = {n.split("/")[1] for n in names
                            if n.startswith("binaries/") and n.count("/") >= 2}
    if not platforms:
        raise InputError("a container FMU of no part: the system has no component")
    shared = set.intersection(*platforms.values())
    common = shared & _CONTAINER_BINARIES.keys()
    if not common:
        # A container with no binary of its own runs nowhere, and no host says why.
        has = "; ".join(f"{where}: {', '.join(sorted(p)) or 'no binary'}"
                        for where, p in platforms.items())
        why = (f"they have {', '.join(sorted(shared))} in common, for which fmpy has no "
               f"container binary" if shared else "they have none in common")
        raise InputError(f"the container FMU runs where every part has a binary of "
                         f"{' or '.join(_CONTAINER_BINARIES)}, and {why} ({has}); build "
                         f"every part for one of those (a native build has linux64 and, "
                         f"with mingw-w64, win64)")
    shipped = Path(fmpy.container_fmu.__file__).parent / "binaries"
    for platform in sorted(common):
        binary = shipped / _CONTAINER_BINARIES[platform]
        try:
            members[f"binaries/{platform}/{binary.name}"] = binary.read_bytes()
        except OSError as error:
            raise BuildError(f"fmpy {fmpy.__version__} has no container binary for "
                             f"{platform} at {binary} ({error.strerror or error}); crashfmu "
                             f"builds containers with fmpy 0.3.32's layout") from None
    return dict(sorted(members.items()))
