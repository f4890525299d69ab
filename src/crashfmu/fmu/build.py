"""Building the project's FMUs with pythonfmu, and giving them the spec's model description.

pythonfmu 0.7.0 writes neither units nor ``ModelStructure/InitialUnknowns``; without the
latter, ``fmpy validate`` rejects an FMU that has calculated parameters. ``build_fmu``
therefore replaces pythonfmu's ``modelDescription.xml`` with the one written from the
model's spec (``crashfmu.fmu.description``), keeping what pythonfmu's wrapper needs from
its own (``needsExecutionTool``, its capability flags and log categories), and repacks the
archive with fixed time stamps and a GUID derived from its content, so that the same
sources give the same bytes.

The build runs pythonfmu in a child process: pythonfmu imports the slave script to read its
variables and leaves its folder on ``sys.path``, which would let a later load of the FMU in
the same process run the build's copy of the code instead of the archive's.
"""

from __future__ import annotations

import ast
import hashlib
import html
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

from ..archive import write_archive
from ..errors import BuildError
from ..model.spec import ModelSpec
from ..registry import ModelEntry, entry, sources_root
from .description import fmi2_description, pretty, pythonfmu_parts_of

__all__ = [
    "build_fmu",
    "documentation",
    "model_data_line",
    "model_entry",
    "resource_members",
]

_PACKAGE = Path(__file__).resolve().parents[1]
#: The slave kit (fmu_src/slavekit/), bundled into each FMU under a name of its own.
SLAVE_KIT = "crashfmu_slavekit.py"


def model_entry(model: str | ModelEntry) -> ModelEntry:
    """A model given by its registered name, or its entry itself."""
    return model if isinstance(model, ModelEntry) else entry(model)


def build_fmu(model: str | ModelEntry, out_dir: str | Path) -> Path:
    """Build one model's pythonfmu FMU into ``out_dir``; returns the ``.fmu`` path.

    ``model`` is a registered model's name or its ``ModelEntry``. The FMU carries the
    slave, the physics package under the model's own name, the slave kit, and the README
    as its documentation.
    """
    source = model_entry(model)
    folder = source.path()
    _check_bundled_names(source, folder / source.slave)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crashfmu_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        shutil.copy2(folder / source.slave, stage / source.slave)
        bundle = stage / source.package
        bundle.mkdir()
        for module in sorted((_PACKAGE / "model").glob("*.py")):
            shutil.copy2(module, bundle / module.name)
        if source.physics:  # a model's own physics travels in the same package
            shutil.copy2(folder / source.physics, bundle / Path(source.physics).name)
        kit = stage / f"{source.kit}.py"
        shutil.copy2(sources_root("fmu_src") / "slavekit" / SLAVE_KIT, kit)
        extra = []  # the entry's resources: pythonfmu puts project files in resources/
        for name, data in resource_members(source).items():
            extra.append(stage / name.removeprefix("resources/"))
            extra[-1].write_bytes(data)
        docs = Path(tmp) / "documentation"
        docs.mkdir()
        for name, data in documentation(source).items():
            (docs / name).write_bytes(data)
        raw = Path(tmp) / "raw"
        command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(stage / source.slave),
                   "-d", str(raw), "--doc", str(docs), "--handle-state", "--serialize-state",
                   str(bundle), str(kit), *map(str, extra)]
        done = subprocess.run(command, cwd=stage, capture_output=True, text=True,
                              check=False, env=_child_env())
        built = raw / f"{source.name}.fmu"
        if done.returncode != 0 or not built.is_file():
            raise BuildError(f"pythonfmu could not build {source.name}:\n"
                               f"{done.stderr.strip() or done.stdout.strip()}")
        target = out / f"{source.name}.fmu"
        _finish(built, target, source.spec)
    return target


def model_data_line(has_data: bool) -> str:
    """The identity's ``crashfmu_model_data``: the data hooks (crashfmu_model.h) or NULL."""
    hooks = "{model_load_data, model_bind_data, model_free_data, model_note}"
    return (f"static const ModelData DATA = {hooks};\nconst ModelData *const "
            f"crashfmu_model_data = &DATA;" if has_data else
            "const ModelData *const crashfmu_model_data = NULL;")


def resource_members(source: ModelEntry) -> dict[str, bytes]:
    """The entry's ``resources`` as archive members (``resources/NAME``), each name checked
    to be a plain file name, which lands in ``resources/`` and nowhere else, in every build."""
    members = {}
    for name, data in source.resources:
        if (not name or name in (".", "..") or "/" in name or "\\" in name
                or name.startswith(".") or name.endswith((".py", ".pyc"))):
            raise BuildError(f"{source.name}: the resource name {name!r} is not allowed: a "
                             f"resource is a plain file name (no folder, no leading dot, no "
                             f"Python module) inside the FMU's resources/")
        members[f"resources/{name}"] = bytes(data)
    return members


def _check_bundled_names(source: ModelEntry, slave: Path) -> None:
    """Refuse a slave that imports the kit or the physics by a name they do not travel
    under in its FMU (``crashfmu_seat_cushion_kit`` for ``crashfmu_seatcushion_kit``):
    pythonfmu would only say that a module is missing, in a traceback."""
    try:
        tree = ast.parse(slave.read_text(encoding="utf-8"), filename=str(slave))
    except (OSError, SyntaxError, ValueError):
        return  # pythonfmu reports those in its own words
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module and not node.level}
    for name in sorted(imported):
        top = name.partition(".")[0]
        if (top.startswith("crashfmu_") and top.endswith(("_kit", "_model"))
                and top not in (source.kit, source.package)):
            raise BuildError(f"{slave.name} imports {top}, which {source.name}'s FMU does "
                             f"not carry: import the kit as {source.kit} and the physics as "
                             f"{source.package} (crashfmu_ and the model's name in lower case)")


def _child_env() -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # no __pycache__ in the staged sources
    return env


def documentation(model: str | ModelEntry) -> dict[str, bytes]:
    """A model's ``documentation/`` folder, by file name: its README, and the README as
    ``index.html`` (FMI's entry point for documentation). The same in every build."""
    source = model_entry(model)
    text = (source.path() / "README.md").read_text(encoding="utf-8")
    index = (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{source.name}"
             f"</title></head>\n<body><pre>{html.escape(text)}</pre></body></html>\n")
    return {"README.md": text.encode("utf-8"), "index.html": index.encode("utf-8")}


def _finish(built: Path, target: Path, spec: ModelSpec) -> None:
    with zipfile.ZipFile(built) as archive:
        members = {name: archive.read(name) for name in sorted(archive.namelist())
                   if not name.endswith("/")}
    content = hashlib.sha256()
    for name, data in members.items():
        if name != "modelDescription.xml":
            content.update(name.encode())
            content.update(data)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}"
    tool, cosimulation, categories = pythonfmu_parts_of(members["modelDescription.xml"], spec)
    members["modelDescription.xml"] = pretty(fmi2_description(
        spec, guid=guid, generation_tool=tool, cosimulation=cosimulation,
        log_categories=categories))
    write_archive(members, target)

