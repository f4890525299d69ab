"""The parameter values an SSP system binds (SSV: inline in the .ssd or in a .ssv member),
each checked once as it is read, against the component's FMU where it is known: its type,
its unit, its enumeration's items; and how a value is written back (``ssv_value``).

Apart from ``crashfmu.systems.ssp``, which reads the rest of the system.
"""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree as ET

from ..errors import InputError
from .checked_values import check_fmi_integer, finite_number, item_value, xs_int
from .ssd_checks import plain_unit

__all__ = ["SSV", "SSV_TYPES", "Bindings", "enumerations", "ssv_value"]

SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


#: The SSV value types, each as the FMI type it binds.
SSV_TYPES = ("Real", "Integer", "Boolean", "Enumeration", "String")


def ssv_value(kind: str, value: float | str) -> tuple[str, str]:
    """The SSV element and text that bind ``value`` of the FMI type ``kind`` as it was read
    (``SystemDefinition.parameter_types``): every binding was written as ssv:Real, and a
    String's dropped. An enumeration's value is written as its integer (FMI 2.0 sets both
    with fmi2SetInteger; the item's name is not kept)."""
    if kind == "String":
        return "String", str(value)
    if kind in ("Integer", "Enumeration"):
        return "Integer", str(int(value))
    if kind == "Boolean":
        return "Boolean", "true" if value else "false"
    return "Real", repr(float(value))


def enumerations(root: ET.Element | None, where: str = "") -> dict[str, dict[str, int]]:
    """Each Enumeration variable's items by name -> value, from its declared type."""
    if root is None:
        return {}
    types = {t.get("name", ""): {item.get("name", ""): item_value(item, where)
                                 for item in t.iterfind("Enumeration/Item")}
             for t in root.iterfind("TypeDefinitions/SimpleType")}
    return {v.get("name", ""): types.get(typed.get("declaredType", ""), {})
            for v in root.iterfind("ModelVariables/ScalarVariable")
            if (typed := v.find("Enumeration")) is not None}


class Bindings:
    """The bound values of a system as they are read, each checked once."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.values: dict[str, float] = {}
        self.types: dict[str, str] = {}
        self.texts: dict[str, str] = {}

    def add(self, component: str, name: str, parameter: ET.Element, where: str,
            enumerations: dict[str, dict[str, int]],
            declared: dict[str, tuple[str, str, str]] | None = None) -> None:
        """Bind ``component.name`` to ``parameter``; ``declared``: its FMU's variables
        (``ModelIdentity.variables``: type, causality, unit), None where not known."""
        key = f"{component}.{name}"
        typed = next((child for child in parameter
                      if child.tag.startswith(f"{{{SSV}}}")), None)
        kind = typed.tag.partition("}")[2] if typed is not None else ""
        if typed is None or kind not in SSV_TYPES:
            raise InputError(f"{where}: {key} is bound to a value of type {kind or 'none'}; "
                             f"an SSV value is one of {', '.join(SSV_TYPES)}")
        if key in self.values or key in self.texts:
            raise InputError(f"{where}: {key} is bound twice; bind each parameter once")
        fmu_kind = (declared or {}).get(name, ("",))[0]
        # (An enumeration may be bound by its item's integer, as write_ssp writes it.)
        if fmu_kind and fmu_kind != kind and (fmu_kind, kind) != ("Enumeration", "Integer"):
            # The engines set a value by the binding's type: true bound to a Real mass ran
            # a vehicle of 1 kg (libcosim refused it).
            raise InputError(f"{where}: {key} is bound to an ssv:{kind} value, but "
                             f"{component}'s FMU declares {name} a {fmu_kind}; bind it as "
                             f"ssv:{fmu_kind}")
        text = typed.get("value")
        if text is None:
            raise InputError(f"{where}: {key} ({kind}) has no value attribute")
        if kind == "String":
            self.texts[key] = text
            self.types[key] = kind
            return
        if kind == "Enumeration":
            items = enumerations.get(name)
            if items is None or text not in items:
                raise InputError(f"{where}: {key} is bound to the enumeration item "
                                 f"{text!r}, which {component}'s FMU does not declare for "
                                 f"{name}" + (f" (its items: {', '.join(items)})"
                                              if items else ""))
            self.values[key] = float(items[text])
        elif kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise InputError(f"{where}: {key} is bound to {text!r}, which is not a "
                                 f"Boolean (true, false, 1 or 0)")
            self.values[key] = 1.0 if text in ("true", "1") else 0.0
        else:
            try:
                number = xs_int(text) if kind == "Integer" else finite_number(text)
            except ValueError:
                raise InputError(f"{where}: {key} is bound to {text!r}, which is not "
                                 f"{'an integer' if kind == 'Integer' else 'a finite number'}"
                                 ) from None
            self.values[key] = float(number)
            if kind == "Integer":
                check_fmi_integer(number, f"{where}: {key}")
            items = enumerations.get(name) if fmu_kind == "Enumeration" else None
            if items is not None and number not in items.values():
                raise InputError(f"{where}: {key} is bound to {text!r}, which is the value "
                                 f"of no item {component}'s FMU declares for {name} (its "
                                 f"items: {', '.join(f'{k} = {v}' for k, v in items.items())})")
        if kind == "Real":
            units = {v: unit for v, (*_, unit) in declared.items()} if declared else None
            _check_binding_unit(typed.get("unit"), units, component, name, key, where)
        if kind != "Real":
            self.types[key] = kind


def _check_binding_unit(given: str | None, declared_units: dict[str, str] | None,
                        component: str, name: str, key: str, where: str) -> None:
    """A Real binding's ``unit`` must be the FMU's where the FMU declares one: no engine
    converts a bound value, and an SSV unit is the file's own ssc:Unit, so it is refused."""
    declared = (declared_units or {}).get(name, "")
    # (A dimensionless variable, unit "1", takes no other unit either: e in kg ran.)
    if not given or not declared or plain_unit(given) == plain_unit(declared):
        return
    raise InputError(f"{where}: {key} is bound in the unit {given!r}, but {component}'s FMU "
                     f"declares {name} in {declared!r}; a bound value is handed to the FMU "
                     f"as it stands, so bind it in {declared!r}")
