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
import shutil
import tempfile
from pathlib import Path

from ..model.spec import UNITS
from .master import record_columns
from .ssp import SystemDefinition

__all__ = ["build_container"]


def build_container(system: SystemDefinition, fmus: dict[str, Path], target: str | Path,
                    *, step: float | None = None) -> Path:
    """Write ``system`` as one FMI 2.0 co-simulation FMU at ``target``.

    ``fmus`` maps each component to its .fmu; ``step`` [s] is the container's fixed
    internal step (default: the system's). Returns the path written.
    """
    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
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

    h = system.step_size if step is None else step
    components, variables = {}, {}
    for name in system.components:
        md = read_model_description(str(fmus[name]))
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
        var = ModelVariable(type="Real", variability="continuous", causality="output",
                            initial="calculated", name=column, unit=own.unit,
                            description=own.description)
        exposed.append(var)
        mappings[var] = [(components[component], own)]
    used = sorted({v.unit for v in exposed if v.unit})
    units = [Unit(name=u, baseUnit=BaseUnit(**UNITS[u]) if UNITS.get(u) else None)
             for u in used]
    outputs = [v for v in exposed if v.causality == "output"]
    description = ModelDescription(
        fmiVersion="2.0", modelName=system.name, instantiationToken="",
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
    work = Path(tempfile.mkdtemp(prefix="crashfmu_container_"))
    try:
        create_container_fmu(configuration, work, work / "container.fmu")
        shutil.move(str(work / "container.fmu"), target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target
