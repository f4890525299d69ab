"""The content cache of the C run loop: FMUs read once per content, native builds unzipped
once into the cache by the SHA-256 of their archive, each entry checked against its
manifest before use.

``read_fmu`` opens an FMU through ``crashfmu.archive.open_archive`` (member names, sizes,
links checked before anything is unpacked), parses its model description once per content
and process, and unzips a native build's binary and resources into
``<cache>/runloop/fmus/<digest>/``, with a manifest (``.complete``: the size and SHA-256 of
each file) that is checked before the entry is used; a damaged entry is unpacked anew.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import (
    archive_description,
    check_model_identifier,
    extract_members,
    open_archive,
    safe_member_path,
)
from .cache_trust import own_folder, own_tree
from .compiler_cache import cache_folder, host_platform

__all__ = ["TYPE_CODES", "NativeFmu", "Variable", "binary_of", "is_native", "read_fmu"]

#: The run loop's code of each FMI type it reads and sets (Integer and Enumeration alike).
TYPE_CODES = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}


def binary_of(root: ET.Element) -> str:
    """The member of an FMU that holds its binary for this platform.

    InputError when the model identifier is no plain C name (``../../lib/evil`` would name
    a library outside the FMU)."""
    cosim = root.find("CoSimulation")
    identifier = cosim.get("modelIdentifier", "") if cosim is not None else ""
    if identifier:
        check_model_identifier(identifier, root.get("modelName") or "the FMU")
    folder, suffix = host_platform()
    return f"binaries/{folder}/{identifier}{suffix}"


def is_native(fmu: str | Path | NativeFmu) -> bool:
    """Whether an FMU is a native build the run loop can host: FMI 2.0 co-simulation, a
    binary for this platform, and no execution tool needed (a pythonfmu build needs a
    Python interpreter and stays on the fmpy path)."""
    if isinstance(fmu, NativeFmu):
        return fmu.problem is None
    try:
        return read_fmu(fmu).problem is None
    except (OSError, ValueError):
        return False


@dataclass(frozen=True)
class Variable:
    """A variable of a unit: value reference, type (Real, Integer, Boolean), causality."""

    ref: int
    type: str
    causality: str


@dataclass(frozen=True)
class NativeFmu:
    """What the run loop needs of one FMU, read once from its archive (``read_fmu``).

    ``digest``: of the archive's bytes; ``folder``: where its binary and resources are
    unzipped in the cache (``fmus/<digest>``), when it is a native build; ``problem``: why
    the run loop cannot host it (None: it can). ``root``: its model description.
    """

    name: str
    digest: str
    root: ET.Element
    guid: str
    variables: dict[str, Variable]
    binary: str
    folder: Path | None
    problem: str | None

    def dependencies(self) -> dict[str, set[str]]:
        """For each output, the inputs it depends on directly (``host.dependencies_in``),
        read from the description once."""
        if "_dependencies" not in self.__dict__:
            from .host import dependencies_in

            # a frozen dataclass: the cache goes into __dict__ past __setattr__
            self.__dict__["_dependencies"] = dependencies_in(self.root)
        return {k: set(v) for k, v in self.__dict__["_dependencies"].items()}


_READ: dict[str, NativeFmu] = {}  # per process, by content: what does not change


def read_fmu(source: str | Path | bytes, name: str = "") -> NativeFmu:
    """An FMU (a path or its bytes, ``name`` for messages), its archive opened and its model
    description parsed once per content and process; a native build is unzipped once into
    the cache (by whichever process comes first) with what a run needs, the binary of this
    platform and the resources.

    A run from scratch used to read every archive and parse every description twice or
    three times (the check, the unzipping, the dependencies), nine times the run itself.
    The archive is opened through ``crashfmu.archive.open_archive`` (member names, sizes,
    links checked before anything is unpacked) and its model identifier must be a plain C
    name. Raises InputError (a ValueError) when the bytes are no FMU (a zip with a
    modelDescription.xml) or are refused.
    """
    if isinstance(source, bytes):
        data = source
    else:
        name = name or Path(source).name
        data = Path(source).read_bytes()
    digest = hashlib.sha256(data).hexdigest()[:24]
    known = _READ.get(digest)
    if known is not None and (known.folder is None or (
            known.folder == cache_folder() / "fmus" / digest
            and (known.folder / ".complete").is_file())):
        return replace(known, name=name) if name and name != known.name else known
    where = name or "these bytes"
    with open_archive(data, where) as archive:
        root = archive_description(archive, where)
        names = set(archive.namelist())
        facts = _facts(root, names, name, digest)
        if facts.problem is None:
            _unzip(archive, facts)
    _READ[digest] = facts
    return facts


def _facts(root: ET.Element, names: set[str], name: str, digest: str) -> NativeFmu:
    cosim = root.find("CoSimulation")
    problem = None
    if root.get("fmiVersion") != "2.0" or cosim is None:
        no_cosim = "" if cosim is not None else " with no CoSimulation"
        problem = (f"the run loop runs FMI 2.0 co-simulation FMUs; this one is FMI "
                   f"{root.get('fmiVersion')}{no_cosim}")
    elif cosim.get("needsExecutionTool") == "true":
        problem = "it needs an execution tool (a pythonfmu build needs Python)"
    elif binary_of(root) not in names:
        problem = f"it has no binary for this platform ({binary_of(root)})"
    variables = {}
    for v in root.iter("ScalarVariable"):
        kind = next((c.tag for c in v if c.tag in TYPE_CODES or c.tag == "String"), "")
        variables[v.get("name", "")] = Variable(
            int(v.get("valueReference", "0")), kind, v.get("causality", "local"))
    folder = cache_folder() / "fmus" / digest if problem is None else None
    return NativeFmu(name, digest, root, root.get("guid", ""), variables, binary_of(root),
                     folder, problem)


#: The mark of a finished cache entry (``fmus/<digest>/``): the size and SHA-256 of each
#: file unpacked into it, as JSON, checked before the entry is used.
_MANIFEST = ".complete"


def _manifest(folder: Path) -> dict[str, list[int | str]]:
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != _MANIFEST)
    return {p.relative_to(folder).as_posix(): [p.stat().st_size, _sha256(p)] for p in files}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1024**2), b""):
            digest.update(block)
    return digest.hexdigest()


def _intact(folder: Path, binary: str) -> bool:
    """Whether a cache entry is as it was unpacked: its ``binary`` listed in its manifest,
    every file of the manifest there, of its size and SHA-256. A truncated binary would end
    the process that loads it (SIGBUS)."""
    try:
        listed = json.loads((folder / _MANIFEST).read_text(encoding="utf-8"))
        if not isinstance(listed, dict) or binary not in listed:
            return False
        for relative, (size, digest) in listed.items():
            path = safe_member_path(folder, relative, str(folder))
            if path.is_symlink() or not path.is_file() or path.stat().st_size != size:
                return False
            if _sha256(path) != digest:
                return False
    except (OSError, ValueError, TypeError):  # no manifest, unreadable, or not ours
        return False
    return True


def _unzip(archive: zipfile.ZipFile, fmu: NativeFmu) -> None:
    """The binary and resources of ``fmu`` into its cache folder, once: unzipping for every
    run cost more than the run (3 FMUs: 10 to 20 ms against 0.4 ms). Instances of one FMU
    then share one loaded library, as FMI's instantiation is made for; different FMUs are
    different files, each loaded with RTLD_LOCAL.

    An entry found in the cache is checked first (``_intact``: sizes and SHA-256 against
    its manifest); a damaged one is set aside and unpacked anew. Members are unpacked
    where ``safe_member_path`` puts them, never outside the entry."""
    folder = fmu.folder
    assert folder is not None
    own_folder(folder.parent, "unpacked native FMUs")  # (their binaries are loaded)
    if (folder / _MANIFEST).is_file():
        # (Its manifest is in it: whoever may write the entry may write both, so the
        # entry must be the user's own too.)
        if own_tree(folder) and _intact(folder, fmu.binary):
            return
        aside = Path(tempfile.mkdtemp(prefix=".damaged-", dir=folder.parent))
        with contextlib.suppress(OSError):  # another process may have set it aside first
            os.replace(folder, aside / "entry")
        shutil.rmtree(aside, ignore_errors=True)
    folder.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".unzip-", dir=folder.parent))
    try:
        wanted = (f"{Path(fmu.binary).parent.as_posix()}/", "resources/")
        extract_members(archive, [n for n in archive.namelist() if n.startswith(wanted)],
                        work, fmu.name or "the FMU")
        (work / _MANIFEST).write_text(json.dumps(_manifest(work)), encoding="utf-8")
        try:
            os.replace(work, folder)
        except OSError:  # another process was first: its copy is the same
            if not (folder / _MANIFEST).is_file():
                raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
