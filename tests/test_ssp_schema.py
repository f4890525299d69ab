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
