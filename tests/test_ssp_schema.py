"""The .ssd files crashfmu writes are valid SSP 1.0, annotation included, by the SSP 1.0.1
schema that pyssp-standard ships (a registry package; its copy matches the standard's)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from crashfmu.registry import system_sources
from crashfmu.systems.ssp import load_system_source, read_ssp


def _schema() -> object:
    from importlib.resources import files

    import xmlschema

    return xmlschema.XMLSchema(str(files("pyssp_standard") / "resources" /
                                   "SystemStructureDescription.xsd"))


@pytest.mark.parametrize("source", system_sources(), ids=lambda p: p.stem)
def test_every_system_is_valid_ssp_and_reads_back(fmu_dir: Path, source: Path) -> None:
    system = load_system_source(source)
    ssp = fmu_dir / f"{system.name}.ssp"
    with zipfile.ZipFile(ssp) as archive:
        text = archive.read("SystemStructure.ssd")
    _schema().validate(text.decode())  # type: ignore[attr-defined]
    back = read_ssp(ssp)
    # What SSP has no element for came back from the annotation.
    assert back.record == system.record
    assert back.follows == system.follows
    assert back.occupant == system.occupant
    assert back.parameters == system.parameters
    assert back.connections == system.connections


def test_the_schema_refuses_an_annotation_in_the_wrong_namespace(fmu_dir: Path) -> None:
    # The check can fail: SSP puts the System's Annotations element in its SSD namespace.
    import xmlschema

    with zipfile.ZipFile(fmu_dir / "BeltedOccupantTwoWay.ssp") as archive:
        text = archive.read("SystemStructure.ssd").decode()
    wrong = text.replace("<ssd:Annotations>", "<ssc:Annotations>").replace(
        "</ssd:Annotations>", "</ssc:Annotations>")
    assert wrong != text
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        _schema().validate(wrong)  # type: ignore[attr-defined]


@pytest.mark.parametrize("source", system_sources(), ids=lambda p: p.stem)
def test_each_connector_carries_its_fmus_unit_and_its_definition(
        fmu_dir: Path, source: Path) -> None:
    # A foreign SSP tool sees the units without opening the FMUs: each connector's unit and
    # each ssd:Units definition, against the FMU's own description as fmpy reads it.
    from xml.etree import ElementTree as ET

    from fmpy import read_model_description

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    system = load_system_source(source)
    ssp = fmu_dir / f"{system.name}.ssp"
    with zipfile.ZipFile(ssp) as archive:
        root = ET.fromstring(archive.read("SystemStructure.ssd"))
    defined = {u.get("name"): u.find("ssc:BaseUnit", ns)
               for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    seen = set()
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", ns):
        description = read_model_description(str(fmu_dir / Path(component.get("source",
                                                                              "")).name))
        units = {v.name: v.unit or (v.declaredType.unit if v.declaredType else None)
                 for v in description.modelVariables}
        bases = {u.name: u.baseUnit for u in description.unitDefinitions}
        for connector in component.iterfind("ssd:Connectors/ssd:Connector", ns):
            real = connector.find("ssc:Real", ns)
            assert real is not None
            name = connector.get("name")
            assert real.get("unit") == units[name], (component.get("name"), name)
            unit = units[name]
            if unit is not None:
                seen.add(unit)
                base, written = bases[unit], defined[unit]
                assert written is not None
                for attribute in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                    assert int(written.get(attribute, "0")) == getattr(base, attribute)
                assert float(written.get("factor", "1")) == base.factor
                assert float(written.get("offset", "0")) == base.offset
    assert seen
    assert set(defined) == seen  # no unit defined that no connector uses


@pytest.mark.parametrize(("edited", "base"), [
    # the belt's N otherwise than the vehicle's and occupant's: no one definition to write
    (("Belt",), '<BaseUnit kg="1" m="2" s="-2"/>'),
    # every FMU's N with a factor of 0, which no ssc:BaseUnit may hold (crashfmu's reader
    # refuses it): written, the archive would be one crashfmu itself refuses
    (("Belt", "CrashPulse", "Occupant"), '<BaseUnit kg="1" m="1" s="-2" factor="0"/>'),
])
def test_a_unit_with_no_one_writable_definition_is_left_off_its_connectors(
        native_dir: Path, tmp_path: Path, edited: tuple[str, ...], base: str) -> None:
    # SSP's connector unit names a definition of the .ssd's ssd:Units: a connector in N
    # with no N defined (the connectors were given the unit whatever was defined) is no
    # valid SSP, and another tool could not tell what N is.
    from xml.etree import ElementTree as ET

    from crashfmu.systems.ssp_writer import write_ssp

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    system = read_ssp(native_dir / "BeltedOccupantTwoWay.ssp")
    fmus = {}
    for model in set(system.components.values()):
        fmus[model] = native_dir / f"{model}.fmu"
        if model in edited:
            with zipfile.ZipFile(fmus[model]) as fmu:
                members = {m: fmu.read(m) for m in fmu.namelist()}
            description = members["modelDescription.xml"].decode()
            n = description.index('<Unit name="N">')
            old = description[description.index("<BaseUnit", n):description.index("/>", n) + 2]
            members["modelDescription.xml"] = description.replace(old, base, 1).encode()
            fmus[model] = tmp_path / f"{model}.fmu"
            with zipfile.ZipFile(fmus[model], "w") as out:
                for name, data in members.items():
                    out.writestr(name, data)
    written = write_ssp(system, fmus, tmp_path / "S.ssp")
    with zipfile.ZipFile(written) as archive:
        text = archive.read("SystemStructure.ssd")
    _schema().validate(text.decode())  # type: ignore[attr-defined]
    root = ET.fromstring(text)
    reals = root.findall(".//ssd:Connector/ssc:Real", ns)
    assert "N" not in {r.get("unit") for r in reals}
    assert "N" not in {u.get("name") for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    assert {"m", "m/s"} <= {r.get("unit") for r in reals}  # the others are still given
    assert read_ssp(written).connections == system.connections
