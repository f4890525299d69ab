"""Roles declared for a system's components (a study's ``[roles]`` table): which is the
vehicle, the occupant and the restraints, where their models are not crashfmu's own and
so carry no role of their own (``ModelSpec.role``).

A declared component stands in for a spec in ``crashfmu.systems.roles.layout_of`` with
its outputs from its model description: an occupant is one body, ``occupant``, whose
motion is its first Real output in m, in m/s and in m/s2; a vehicle's motion and a
restraint's force are found from the connections, as for crashfmu's models. The
occupant and restraint metrics then follow as for any system laid out by role; the
energy split needs the occupant's mass and initial speed, which only crashfmu's own
occupant's table gives, so a declared occupant has none (its notes say why).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..model.spec import Signal
from .ssp import SystemDefinition
from .variables import ComponentModel

__all__ = ["ROLES", "DeclaredSpec", "annotated_roles", "check_roles", "declared_specs",
           "roles_table"]

#: The roles a component may be given, and how many components may have each.
ROLES = {"vehicle": "one", "occupant": "one", "restraint": "any number"}
#: The one body of a declared occupant: its metrics are named as the lumped occupant's.
BODY = "occupant"


@dataclass(frozen=True)
class DeclaredSpec:
    """What ``layout_of`` reads of a component's spec: its role and its outputs."""

    role: str
    outputs: dict[str, Signal]


def _unit(unit: str) -> str:
    return {"m/s^2": "m/s2"}.get(unit, unit)


def declared_specs(roles: dict[str, str], models: dict[str, ComponentModel]
                   ) -> dict[str, DeclaredSpec]:
    """Each component of ``roles`` (component -> role) as ``layout_of`` reads it."""
    specs = {}
    for component, role in roles.items():
        outputs: dict[str, Signal] = {}
        tagged: set[str] = set()
        for name, variable in models[component].outputs().items():
            if variable.type != "Real":
                continue
            unit = _unit(variable.unit)
            body = ""
            if role == "occupant" and unit in ("m", "m/s", "m/s2") and unit not in tagged:
                body = BODY
                tagged.add(unit)
            outputs[name] = Signal(name, unit, variable.description, body=body)
        specs[component] = DeclaredSpec(role, outputs)
    return specs


def check_roles(table: Any, system: SystemDefinition) -> dict[str, str]:
    """A ``[roles]`` table (role -> component, or a list of them for ``restraint``) as
    component -> role. InputError, one line, for a role or component that is not."""
    if not isinstance(table, dict):
        raise InputError("[roles]: write one role = \"component\" a line, e.g. "
                         "occupant = \"dummy\"")
    found: dict[str, str] = {}
    for role, named in table.items():
        if role not in ROLES:
            raise InputError(f"[roles] {role}: no such role; the roles are "
                             f"{', '.join(ROLES)}")
        names = named if isinstance(named, list) else [named]
        if not names or not all(isinstance(n, str) for n in names) or (
                ROLES[role] == "one" and len(names) != 1):
            raise InputError(f"[roles] {role}: give "
                             + ("one component's name" if ROLES[role] == "one" else
                                "a component's name or a list of them"))
        for name in names:
            if name not in system.components:
                raise InputError(f"[roles] {role}: {name!r} is not a component of "
                                 f"{system.name} (its components: "
                                 f"{', '.join(system.components)})")
            if name in found:
                raise InputError(f"[roles] {role}: {name} has a role already "
                                 f"({found[name]})")
            own = _own_role(system, name)
            if own and own != role:  # (it was passed over: the model's own role applied)
                raise InputError(f"[roles] {role}: {name} is crashfmu's "
                                 f"{system.components[name]}, whose role is its model's "
                                 f"({own}); a declared role is for a component of another "
                                 f"tool's model")
            found[name] = role
    return found


def _own_role(system: SystemDefinition, component: str) -> str:
    """The role of a component that is crashfmu's own model ("" for another's)."""
    from ..registry import MODELS

    identity = system.models.get(component)
    if identity is None or not identity.crashfmu or identity.model_name not in MODELS:
        return ""
    return MODELS[identity.model_name].spec.role or ""


def annotated_roles(ssp: str | Path) -> dict[str, str]:
    """The roles a system file's crashfmu annotation declares (component -> role):
    ``<cf:Role element="dummy" role="occupant"/>`` entries of its ``org.crashfmu.system``
    annotation, which other tools skip. InputError for a role that is not one."""
    from xml.etree import ElementTree as ET

    from ..archive import open_archive, read_member
    from .ssp import ANNOTATION, CRASHFMU, SSC, SSD

    path = Path(ssp)
    if path.is_dir():
        text = (path / "SystemStructure.ssd").read_bytes()
    elif path.suffix.lower() == ".ssd":
        text = path.read_bytes()
    else:
        with open_archive(path, str(path)) as archive:
            text = read_member(archive, "SystemStructure.ssd", str(path))
    namespaces = {"ssd": SSD, "ssc": SSC, "cf": CRASHFMU}
    ours = ET.fromstring(text).find(f"ssd:System/ssd:Annotations/ssc:Annotation"
                                    f"[@type='{ANNOTATION}']/cf:System", namespaces)
    found: dict[str, str] = {}
    for entry in [] if ours is None else ours.iterfind("cf:Role", namespaces):
        role, element = entry.get("role", ""), entry.get("element", "")
        if role not in ROLES:
            raise InputError(f"{path}: the Role of {element!r} is {role!r}; the roles are "
                             f"{', '.join(ROLES)}")
        found[element] = role
    return found


def roles_table(roles: dict[str, str]) -> dict[str, Any]:
    """component -> role as ``check_roles`` reads a table: role -> component(s)."""
    table: dict[str, list[str]] = {}
    for component, role in roles.items():
        table.setdefault(role, []).append(component)
    return {role: (names[0] if ROLES[role] == "one" and len(names) == 1 else names)
            for role, names in table.items()}
