"""What an .ssd may not ask of crashfmu's engines, checked as ``crashfmu.systems.ssp``
reads it: bindings of the system itself and systems within it (which no engine applies),
and each connection against its FMUs (no transformation, from no input, of one unit).

Each was run before without a word, or run otherwise by libcosim than by crashfmu's
masters.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Protocol
from xml.etree import ElementTree as ET

from ..errors import InputError

__all__ = ["Connection", "checked_connection", "plain_unit", "refuse_what_no_engine_applies",
           "unit_bases"]


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class Identity(Protocol):
    """What these checks read of ``crashfmu.systems.ssp.ModelIdentity`` (which imports
    this module)."""

    @property
    def variables(self) -> dict[str, tuple[str, str, str]]: ...

    @property
    def unit_bases(self) -> dict[str, tuple[float, ...]]: ...


def unit_bases(root: ET.Element) -> dict[str, tuple[float, ...]]:
    """``ModelIdentity.unit_bases`` of a model description (a number that is none: the
    unit is left out, and compared by its name)."""
    bases = {}
    for unit in root.iterfind("UnitDefinitions/Unit"):
        base = unit.find("BaseUnit")
        if base is None:
            continue
        try:
            bases[unit.get("name", "")] = (
                *(float(base.get(b, "0")) for b in _BASE_UNITS),
                float(base.get("factor", "1")), float(base.get("offset", "0")))
        except ValueError:
            continue
    return bases


def _same_unit(a: str, first: Identity, b: str, second: Identity) -> bool:
    """Whether the unit ``a`` of ``first``'s FMU is ``b`` of ``second``'s: the same name,
    or the same BaseUnit where both FMUs define one, or names that differ only in how a
    power is written ("m/s2", "m/s^2", "m/s**2", "m/s²")."""
    if a == b:
        return True
    if a in first.unit_bases and b in second.unit_bases:
        return first.unit_bases[a] == second.unit_bases[b]
    return plain_unit(a) == plain_unit(b)


def plain_unit(unit: str) -> str:
    """A unit's name with its powers written one way ("m/s^2", "m/s**2", "m/s²": "m/s2")."""
    return (unit.replace(" ", "").replace("**", "").replace("^", "").replace("²", "2")
            .replace("³", "3"))


def refuse_what_no_engine_applies(system: ET.Element, path: Path,
                                  ns: dict[str, str]) -> None:
    """Refuse parts of an SSP system that crashfmu's engines do not apply (each was
    passed over without a word): bindings of the system itself, and systems within it."""
    if system.find("ssd:ParameterBindings/ssd:ParameterBinding", ns) is not None:
        raise InputError(f"{path}: the system itself has ParameterBindings, which crashfmu "
                         f"does not apply; bind each parameter in its component's "
                         f"ParameterBindings")
    if system.find("ssd:Elements/ssd:System", ns) is not None:
        raise InputError(f"{path}: the system holds a system of its own (an ssd:System in "
                         f"ssd:Elements), which crashfmu does not run; give every FMU as an "
                         f"ssd:Component of the one system")


Connection = tuple[tuple[str, str], tuple[str, str]]


def checked_connection(element: ET.Element, path: Path,
                       models: Mapping[str, Identity]) -> Connection:
    """One ssd:Connection, checked where its components' FMUs are known: it starts at no
    input, joins variables of one unit where both declare one, and transforms nothing
    (no engine of crashfmu's applies a LinearTransformation or a mapping; libcosim does,
    so the engines would disagree without a word)."""
    start = (element.get("startElement", ""), element.get("startConnector", ""))
    end = (element.get("endElement", ""), element.get("endConnector", ""))
    said = f"{path}: the connection {'.'.join(start)} -> {'.'.join(end)}"
    changes = sorted({child.tag.partition("}")[2] for child in element
                      if child.tag.endswith("Transformation")})
    if changes:
        raise InputError(f"{said} has a {', '.join(changes)}, which crashfmu does not "
                         f"apply; connect the variables as they are (a scale or an offset "
                         f"belongs in an FMU)")
    (a, av), (b, bv) = start, end
    first = models[a].variables.get(av) if a in models else None
    second = models[b].variables.get(bv) if b in models else None
    if first is not None and first[1] == "input":
        raise InputError(f"{said} starts at {a}.{av}, an input; a connection starts at an "
                         f"output")
    if first is not None and second is not None and first[2] and second[2] \
            and not _same_unit(first[2], models[a], second[2], models[b]):
        raise InputError(f"{said} joins {first[2]!r} to {second[2]!r}; no engine converts "
                         f"a connected value, so a connection joins variables of one unit")
    return start, end
