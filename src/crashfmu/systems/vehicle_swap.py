"""A system whose vehicle is an FMU given by its file: ``crashfmu system --vehicle``.

The component of role ``vehicle`` (CrashPulse in the shipped systems) is replaced by the
FMU given, one-way or two-way: a fitted law's vehicle (``crashfmu invert --fmu``), a
CrashPulse built with other defaults, a MeasuredPulse. What the FMU is comes from its
modelDescription alone (``modelName``, ``guid`` or ``instantiationToken``), never from its
file's name, and is checked before anything runs (``read_vehicle_fmu``,
``check_vehicle``):

- its bytes are an FMU's as ``crashfmu.archive.fmu_description`` checks them (member
  names, sizes, links, model identifiers): they are the attacker's;
- it is a co-simulation FMU of the FMI version of the system's FMUs (2.0; 3.0 where the
  system is of 3.0);
- its model is a registered model of role ``vehicle`` (the system's metrics and figure
  find the vehicle by its role, and ``--set`` checks values against its table);
- it has every variable the system's connections and ``[record]`` use of the vehicle,
  with the causality, type and unit of the vehicle it replaces: a two-way system needs
  ``F_ext`` as an input.

The system's own bindings of the vehicle go (they were written for the vehicle it had):
the new vehicle runs with its own start values, which the .ssp binds for it (so that a
follower such as ``occupant.speed`` starts at its speed, and libcosim, which applies
the bindings itself, runs the same). ``--set vehicle.P=...`` then changes a parameter its
modelDescription declares.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import archive_description, fmu_description, open_archive, read_member
from ..errors import InputError
from ..registry import MODELS
from .follows import RULES, vehicle_of
from .measured_pulse import one_way_twin
from .ssp import SystemDefinition, read_ssp
from .ssp_writer import write_ssp

__all__ = ["VehicleFmu", "check_vehicle", "check_vehicle_overrides", "read_vehicle_fmu",
           "the_vehicle", "vehicle_components", "vehicle_system"]

#: (causality, type, unit) of one variable, as its modelDescription declares it.
Declared = tuple[str, str, str]


@dataclass(frozen=True)
class VehicleFmu:
    """A vehicle FMU as its modelDescription describes it, with its checked bytes.

    ``identity``: its ``guid`` (FMI 2.0) or ``instantiationToken`` (FMI 3.0);
    ``variables``: name -> (causality, type, unit); ``starts``: the start value of each
    of its Real (Float64) parameters, in SI units as its table has them.
    """

    source: str
    data: bytes
    model_name: str
    identity: str
    fmi_version: str
    variables: dict[str, Declared]
    starts: dict[str, float]

    @property
    def sha256(self) -> str:
        """The SHA-256 of the FMU's bytes (hex)."""
        return hashlib.sha256(self.data).hexdigest()

    def as_dict(self) -> dict[str, str]:
        """What a run's JSON says of the vehicle that ran: file, model, identity."""
        return {"file": self.source, "model_name": self.model_name,
                "guid": self.identity, "guid_sha256": hashlib.sha256(
                    self.identity.encode()).hexdigest()[:16],
                "fmi_version": self.fmi_version, "sha256": self.sha256}

    @property
    def label(self) -> str:
        """One line naming it, for notes and a figure's title."""
        return (f"{self.model_name} from {Path(self.source).name} (guid "
                f"{self.as_dict()['guid_sha256']})")


def _declared(root: ET.Element) -> tuple[dict[str, Declared], dict[str, float]]:
    """Every variable of a model description (FMI 2.0 or 3.0) as (causality, type, unit),
    and the start values of its Real parameters."""
    variables: dict[str, Declared] = {}
    starts: dict[str, float] = {}
    model_variables = root.find("ModelVariables")
    for element in (model_variables if model_variables is not None else []):
        if root.get("fmiVersion", "").startswith("2"):  # ScalarVariable > Real etc.
            typed = next(iter(element), None)
            kind = typed.tag if typed is not None else ""
        else:  # FMI 3.0: <Float64 .../> itself
            typed, kind = element, element.tag
        name = element.get("name", "")
        causality = element.get("causality", "local")
        unit = typed.get("unit", "") if typed is not None else ""
        variables[name] = (causality, kind, unit)
        start = typed.get("start") if typed is not None else None
        if causality == "parameter" and kind in ("Real", "Float64") and start is not None:
            try:
                starts[name] = float(start)
            except ValueError:
                raise InputError(f"the start of {name!r} ({start!r}) is not a number") \
                    from None
    return variables, starts


def the_vehicle(system: SystemDefinition) -> str:
    """The system's one component of a model of role ``vehicle``: the one an FMU given
    with --vehicle replaces. InputError for none or several."""
    vehicles = [c for c, m in system.components.items()
                if m in MODELS and MODELS[m].spec.role == "vehicle"]
    if len(vehicles) != 1:
        found = f"{len(vehicles)} ({', '.join(vehicles)})" if vehicles else "none"
        raise InputError(f"--vehicle: {system.name} has {found} of its components of a "
                         f"model of role vehicle ({', '.join(_vehicle_models())}); the FMU "
                         f"takes the place of the one such component, so it needs one")
    return vehicles[0]


def _vehicle_models() -> list[str]:
    return [name for name, entry in MODELS.items() if entry.spec.role == "vehicle"]


def read_vehicle_fmu(path: str | Path) -> VehicleFmu:
    """The vehicle FMU at ``path``, read once and checked as an FMU, a co-simulation one,
    of a registered model of role vehicle. InputError, in one line naming the file, for
    what is none of these."""
    where = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"--vehicle {where}: no such file; give an FMU (crashfmu invert "
                         f"--fmu or crashfmu build writes one)") from None
    except IsADirectoryError:
        raise InputError(f"--vehicle {where}: is a folder; give an FMU file") from None
    except OSError as error:
        raise InputError(f"--vehicle {where}: cannot be read "
                         f"({error.strerror or error})") from None
    root = fmu_description(data, f"--vehicle {where}")
    version = root.get("fmiVersion", "")
    if version not in ("2.0", "3.0"):
        raise InputError(f"--vehicle {where}: is an FMU of FMI version {version!r}; a "
                         f"system takes FMI 2.0 co-simulation FMUs (3.0 where the system "
                         f"is of FMI 3.0)")
    if root.find("CoSimulation") is None:
        raise InputError(f"--vehicle {where}: is not a co-simulation FMU (its "
                         f"modelDescription has no CoSimulation element); a system "
                         f"steps co-simulation FMUs only")
    name = root.get("modelName", "")
    vehicles = _vehicle_models()
    if name not in MODELS or MODELS[name].spec.role != "vehicle":
        raise InputError(f"--vehicle {where}: its modelDescription names the model "
                         f"{name[:60]!r}, which is not a model of role vehicle; allowed: "
                         f"{', '.join(vehicles)} (the system's metrics find the vehicle "
                         f"by its model's role)")
    identity = root.get("guid" if version == "2.0" else "instantiationToken", "")
    if not identity:
        raise InputError(f"--vehicle {where}: its modelDescription has no "
                         f"{'guid' if version == '2.0' else 'instantiationToken'}; every "
                         f"FMU of FMI {version} has one")
    try:
        variables, starts = _declared(root)
    except InputError as error:
        raise InputError(f"--vehicle {where}: {error}") from None
    return VehicleFmu(where, data, name, identity, version, variables, starts)


def _system_vehicle(ssp: str | Path, system: SystemDefinition, vehicle: str
                    ) -> ET.Element:
    """The modelDescription of the FMU the system's vehicle has now (checked)."""
    with open_archive(ssp, str(ssp), "an SSP archive, a zip with a SystemStructure.ssd"
                      ) as archive:
        source = system.sources[vehicle]
        data = read_member(archive, source, str(ssp), f"{vehicle}'s FMU")
    with open_archive(data, f"{ssp}: {vehicle}'s FMU {source}") as fmu:
        return archive_description(fmu, f"{ssp}: {vehicle}'s FMU {source}")


def _used(system: SystemDefinition, vehicle: str) -> dict[str, str]:
    """The vehicle's variables the system uses, each with where (a connection or the
    record)."""
    used: dict[str, str] = {}
    for (a, x), (b, y) in system.connections:
        if a == vehicle:
            used.setdefault(x, f"{a}.{x} -> {b}.{y}")
        if b == vehicle:
            used.setdefault(y, f"{a}.{x} -> {b}.{y}")
    for column, (component, variable) in system.record.items():
        if component == vehicle:
            used.setdefault(variable, f"[record] {column} = {component}.{variable}")
    return used


def check_vehicle(ssp: str | Path, system: SystemDefinition, fmu: VehicleFmu) -> str:
    """The system's vehicle component, once ``fmu`` is found fit to take its place:
    of the FMI version of the vehicle it replaces, with every variable the system uses of
    that vehicle (``_used``) of the same causality, type and unit. InputError, in one line
    naming what is wrong and what is allowed, else."""
    vehicle = the_vehicle(system)
    now = _system_vehicle(ssp, system, vehicle)
    version = now.get("fmiVersion", "")
    if fmu.fmi_version != version:
        raise InputError(f"--vehicle {fmu.source}: is an FMI {fmu.fmi_version} FMU, and "
                         f"{system.name}'s FMUs are of FMI {version}; give an FMI {version} "
                         f"co-simulation FMU")
    wanted, _ = _declared(now)
    for variable, where in _used(system, vehicle).items():
        need = wanted.get(variable)
        if need is None:
            continue  # the system's own vehicle lacks it: its own run would fail alike
        has = fmu.variables.get(variable)
        if has == need:
            continue
        causality, kind, unit = need
        needed = f"{causality} {variable} of type {kind}" + (f" in {unit}" if unit else "")
        two_way = causality == "input"
        twin = one_way_twin(system) if two_way else None
        hint = (f"; a two-way system needs {variable} as an input (the restraints' pull on "
                f"the vehicle)" + (f", or run its one-way twin {twin}" if twin else "")
                if two_way else "")
        found = ("has no such variable" if has is None else
                 f"has it as {has[0]} of type {has[1]}" + (f" in {has[2]}" if has[2] else ""))
        raise InputError(f"--vehicle {fmu.source}: {fmu.model_name} {found}; {system.name} "
                         f"uses {vehicle}.{variable} ({where}), so the vehicle must have "
                         f"an {needed}{hint}")
    return vehicle


def vehicle_components(system: SystemDefinition, fmu: VehicleFmu) -> dict[str, str]:
    """The system's components with its vehicle's model that of ``fmu``."""
    return {**system.components, the_vehicle(system): fmu.model_name}


def check_vehicle_overrides(fmu: VehicleFmu, vehicle: str,
                            overrides: dict[str, float] | None) -> None:
    """Refuse an override of the vehicle that its modelDescription does not declare as a
    parameter (the registered table may have more than a given FMU declares)."""
    declared = [n for n, (causality, _, _) in fmu.variables.items()
                if causality == "parameter"]
    for key in overrides or {}:
        component, _, param = key.partition(".")
        if component == vehicle and param not in declared:
            raise InputError(f"--set {key}: {fmu.model_name} ({fmu.source}) declares no "
                             f"parameter {param}; it has {', '.join(declared) or 'none'}")


def vehicle_system(ssp: str | Path, fmu: VehicleFmu, folder: str | Path,
                   overrides: dict[str, float] | None = None
                   ) -> tuple[Path, dict[str, float], list[str]]:
    """Write into ``folder`` the system of ``ssp`` with its vehicle replaced by ``fmu``
    (checked first: ``check_vehicle``, ``check_vehicle_overrides``), and give its path,
    the values it binds for the vehicle (its start values) and notes.

    A parameter that follows a rule of the closed-form vehicle (the airbag's 5-30 fire
    time) keeps following it where the new vehicle is a closed-form one (CrashPulse);
    for another vehicle it must be given in ``overrides`` (InputError says so).
    """
    from ..model.spec import check_parameter
    from .master import system_fmus

    system = read_ssp(ssp)
    vehicle = check_vehicle(ssp, system, fmu)
    check_vehicle_overrides(fmu, vehicle, overrides)
    table = MODELS[fmu.model_name].spec.parameters
    values = {f"{vehicle}.{p}": v for p, v in fmu.starts.items() if p in table}
    kept = {k: v for k, v in system.parameters.items() if k.partition(".")[0] != vehicle}
    swapped = dataclasses.replace(
        system, components=vehicle_components(system, fmu), parameters=kept,
        description=f"{system.description}; vehicle: {fmu.model_name} "
                    f"({Path(fmu.source).name})".lstrip("; "),
        container=False)
    follows = dict(system.follows)
    for follower, source in system.follows.items():
        if source in RULES:
            try:
                vehicle_of(swapped)
            except InputError:
                if follower not in (overrides or {}):
                    raise InputError(f"{system.name}: {follower} follows the {source} "
                                     f"rule of a closed-form vehicle, and {fmu.model_name} "
                                     f"is none; give it a value (--set {follower}=...)"
                                     ) from None
                del follows[follower]
        elif source in values:  # a follower starts with what it follows
            values[follower] = values[source]
    swapped = dataclasses.replace(swapped, follows=follows)
    for key, value in values.items():  # a start value the table refuses, refused here
        component, _, param = key.partition(".")
        check_parameter(param, value, MODELS[swapped.components[component]].spec.parameters)
    swapped = swapped.with_parameters(values)
    notes = [f"{vehicle}: {fmu.label}, FMI {fmu.fmi_version}; its own start values "
             f"(the system's bindings of {vehicle} are not used)"]
    folder = Path(folder)
    (folder / "vehicle").mkdir(parents=True, exist_ok=True)
    # The bytes checked, not the file again (it may have changed since).
    copy = folder / "vehicle" / f"{fmu.model_name}.fmu"
    copy.write_bytes(fmu.data)
    with system_fmus(ssp) as (_, fmus):
        paths = {model: fmus[c] for c, model in system.components.items() if c != vehicle}
        paths[fmu.model_name] = copy
        target = write_ssp(swapped, paths, folder / f"{system.name}.ssp")
    return target, values, notes
