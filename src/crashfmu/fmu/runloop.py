"""The C run loop: native FMUs stepped in C, one ctypes call per case.

``_c/runloop.c`` is compiled with the system's C compiler the first time it is needed (like
the native FMUs) into a cache folder, once per version of its source. Each ``NativeUnit`` is
one instance of a native FMI 2.0 co-simulation FMU (any FMU, the project's or another's),
loaded from its unzipped folder with ``dlopen(RTLD_LOCAL)``, made once and reset between
cases. ``run_plan`` runs one case of a ``RunPlan``: parameters set, values exchanged along
connections, every unit stepped ``n`` times, the recorded values written straight into a
numpy array; Python sees nothing between the steps.

Without a compiler ``runloop_problem`` says why, and callers keep the Python (fmpy) path.
A refusal of an FMU comes back as ``RunRefusedError`` with the FMU's own log message, never as
a crashed process.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from ..archive import (
    archive_description,
    check_model_identifier,
    extract_members,
    open_archive,
    safe_member_path,
)
from ..errors import FmuRefused, InputError

__all__ = ["CompiledPlan", "NativeFmu", "NativeUnit", "RunPlan", "RunRefusedError",
           "binary_of", "is_native", "read_fmu", "run_plan", "runloop_library",
           "runloop_problem"]

_SOURCE = Path(__file__).resolve().parent.parent / "_c" / "runloop.c"
_TYPES = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}


class RunRefusedError(FmuRefused):
    """An FMU refused a call of the run loop; the message is its own (``component: ...``).
    ``rows`` is how many rows were recorded before the refusal."""

    def __init__(self, message: str, rows: int = 0) -> None:
        super().__init__(message, rows=rows)


def _platform() -> tuple[str, str]:
    """FMI's name for this platform's binaries folder, and the library suffix."""
    machine = platform.machine().lower()
    bits = "64" if machine in ("x86_64", "amd64", "aarch64", "arm64") else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}", ".so"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    return f"win{bits}", ".dll"


def _cache_folder() -> Path:
    """``runloop/`` in crashfmu's cache folder: the one ``$CRASHFMU_CACHE`` names (as for
    the downloaded crash tests, ``crashfmu.pulse.fetch``), else ``~/.cache/crashfmu``."""
    if os.environ.get("CRASHFMU_CACHE"):
        return Path(os.environ["CRASHFMU_CACHE"]) / "runloop"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "crashfmu" / "runloop"


_LIBRARY: list[Any] = []  # the loaded run loop, once per process
_PROBLEM: list[str] = []  # or why there is none


def _fmi_headers() -> Path:
    """fmpy's FMI headers (``c-code/``), found without importing fmpy (a second of start-up
    that a cached run loop does not need)."""
    import importlib.util

    found = importlib.util.find_spec("fmpy")
    if found is None or found.origin is None:
        raise RuntimeError("fmpy is not installed: its c-code/ folder has the FMI headers "
                           "the run loop is compiled with")
    return Path(found.origin).parent / "c-code"


def _compile() -> Path:
    from .native import find_compiler

    if sys.platform == "win32":
        raise RuntimeError("the C run loop loads FMUs with dlopen, which Windows does not "
                           "have; the fmpy master runs instead")
    compiler = find_compiler()
    headers = _fmi_headers()
    source = _SOURCE.read_bytes()
    digest = hashlib.sha256(source + compiler.encode() + sys.platform.encode()
                            + (headers / "fmi2FunctionTypes.h").read_bytes()).hexdigest()[:16]
    target = _cache_folder() / f"runloop-{digest}{_platform()[1]}"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    # Compiled beside the target and renamed into place: workers that start together
    # each compile, and whichever finishes last replaces an identical file.
    fd, tmp = tempfile.mkstemp(prefix=".runloop-", suffix=_platform()[1], dir=target.parent)
    os.close(fd)
    command = [compiler, "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
               "-Wall", "-I", str(headers), str(_SOURCE), "-ldl", "-o", tmp]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        Path(tmp).unlink(missing_ok=True)
        raise RuntimeError(f"{compiler} could not compile the run loop ({_SOURCE.name}):\n"
                           f"{done.stderr.strip()}")
    os.replace(tmp, target)
    return target


def runloop_library() -> Any:
    """The compiled run loop (ctypes library), compiled on first use; RuntimeError saying
    why when it cannot be had (no compiler, a failed compilation)."""
    if _LIBRARY:
        return _LIBRARY[0]
    if _PROBLEM:
        raise RuntimeError(_PROBLEM[0])
    try:
        library = ctypes.CDLL(str(_compile()), mode=os.RTLD_LOCAL)
    except (RuntimeError, OSError) as error:
        _PROBLEM.append(f"the C run loop is not available: {error}")
        raise RuntimeError(_PROBLEM[0]) from None
    library.crashfmu_open.restype = ctypes.c_void_p
    library.crashfmu_open.argtypes = [ctypes.c_char_p] * 4 + [ctypes.c_char_p, ctypes.c_size_t]
    library.crashfmu_close.restype = None
    library.crashfmu_close.argtypes = [ctypes.c_void_p]
    library.crashfmu_run.restype = ctypes.c_long
    library.crashfmu_run.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_double,
                                     ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
    _LIBRARY.append(library)
    return library


def runloop_problem() -> str | None:
    """Why the run loop cannot be used here (None: it can)."""
    try:
        runloop_library()
    except RuntimeError as error:
        return str(error)
    return None


def binary_of(root: ET.Element) -> str:
    """The member of an FMU that holds its binary for this platform.

    InputError when the model identifier is no plain C name (``../../lib/evil`` would name
    a library outside the FMU)."""
    cosim = root.find("CoSimulation")
    identifier = cosim.get("modelIdentifier", "") if cosim is not None else ""
    if identifier:
        check_model_identifier(identifier, root.get("modelName") or "the FMU")
    folder, suffix = _platform()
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
            known.folder == _cache_folder() / "fmus" / digest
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
        kind = next((c.tag for c in v if c.tag in _TYPES or c.tag == "String"), "")
        variables[v.get("name", "")] = Variable(
            int(v.get("valueReference", "0")), kind, v.get("causality", "local"))
    folder = _cache_folder() / "fmus" / digest if problem is None else None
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
    if (folder / _MANIFEST).is_file():
        if _intact(folder, fmu.binary):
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


class NativeUnit:
    """One instance of a native FMU in the run loop.

    Parameters
    ----------
    fmu : path of the .fmu, or the FMU as ``read_fmu`` read it (unzipped once into the
        cache).
    name : the instance's name (the component's), which starts its messages.
    """

    def __init__(self, fmu: str | Path | NativeFmu, name: str) -> None:
        library = runloop_library()
        self.name = name
        self._handle: int | None = None
        try:
            self.fmu = fmu if isinstance(fmu, NativeFmu) else read_fmu(fmu)
            if self.fmu.problem is not None or self.fmu.folder is None:
                raise ValueError(f"{name}: the run loop cannot host {self.fmu.name}: "
                                 f"{self.fmu.problem}")
            self.folder = self.fmu.folder
            self.guid = self.fmu.guid
            self.variables = self.fmu.variables
            binary = self.folder / self.fmu.binary
            why = ctypes.create_string_buffer(1024)
            resources = (self.folder / "resources").as_uri()
            handle = library.crashfmu_open(str(binary).encode(), name.encode(),
                                           self.guid.encode(), resources.encode(), why,
                                           len(why))
            if not handle:
                raise RuntimeError(why.value.decode("utf-8", "replace"))
            self._handle = handle
        except BaseException:
            self.close()
            raise

    @property
    def handle(self) -> int:
        if self._handle is None:
            raise RuntimeError(f"{self.name} is closed")
        return self._handle

    def variable(self, name: str) -> Variable:
        """A variable by name (ValueError naming those it has)."""
        try:
            return self.variables[name]
        except KeyError:
            raise ValueError(f"{self.name} has no variable {name!r}; it has: "
                             f"{', '.join(self.variables)}") from None

    def outputs(self) -> list[str]:
        """The names of its outputs, in the model description's order."""
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def close(self) -> None:
        """Free the instance (once). Its unzipped folder stays in the cache."""
        if self._handle is not None:
            runloop_library().crashfmu_close(self._handle)
            self._handle = None

    def __enter__(self) -> NativeUnit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


Link = tuple[int, str, int, str]  #: (from unit, output, to unit, input), Real to Real


@dataclass
class RunPlan:
    """What one case does, by unit index and variable name.

    ``values``: (unit, parameter, value) set in initialisation mode, unit by unit.
    ``groups``: lists of links; one group is one exchange (all read, then all set).
    ``settle``: the groups exchanged, in this order, after initialisation and, when
    ``settle_after_step``, after every step; ``before``: the groups exchanged before every
    step. ``order``: the units in the order they step. ``columns``: (unit, variable)
    recorded after the time at every communication point.
    """

    units: list[NativeUnit]
    values: list[tuple[int, str, float]] = field(default_factory=list)
    groups: list[list[Link]] = field(default_factory=list)
    settle: list[int] = field(default_factory=list)
    before: list[int] = field(default_factory=list)
    settle_after_step: bool = False
    order: list[int] | None = None
    columns: list[tuple[int, str]] = field(default_factory=list)


class _Plan(ctypes.Structure):
    _fields_ = [("n_units", ctypes.c_int), ("units", ctypes.c_void_p),
                ("n_values", ctypes.c_int), ("value_unit", ctypes.c_void_p),
                ("value_ref", ctypes.c_void_p), ("value_type", ctypes.c_void_p),
                ("value", ctypes.c_void_p),
                ("n_links", ctypes.c_int), ("link_from", ctypes.c_void_p),
                ("link_from_ref", ctypes.c_void_p), ("link_to", ctypes.c_void_p),
                ("link_to_ref", ctypes.c_void_p),
                ("n_groups", ctypes.c_int), ("group_start", ctypes.c_void_p),
                ("n_settle", ctypes.c_int), ("settle", ctypes.c_void_p),
                ("n_before", ctypes.c_int), ("before", ctypes.c_void_p),
                ("settle_after_step", ctypes.c_int), ("order", ctypes.c_void_p),
                ("n_columns", ctypes.c_int), ("column_unit", ctypes.c_void_p),
                ("column_ref", ctypes.c_void_p), ("column_type", ctypes.c_void_p)]


def _check_index(field: str, index: object, count: int, what: str) -> None:
    """An index the C loop will follow: an integer in ``range(count)``, else InputError."""
    if (isinstance(index, bool) or not isinstance(index, (int, np.integer))
            or not 0 <= index < count):
        allowed = f"0 to {count - 1}" if count else "none (the plan has none)"
        raise InputError(f"RunPlan.{field} = {index!r} is not a {what} of the plan: allowed "
                         f"is an integer from {allowed} ({count} {what}s)")


def _check_plan(plan: RunPlan) -> None:
    """Every index of a plan in range before it reaches C, where an index out of range
    reads or writes past an array (a crash, or worse). InputError naming the field and
    the allowed range."""
    units, groups = len(plan.units), len(plan.groups)
    if units < 1:
        raise InputError("RunPlan.units is empty: a plan needs at least one unit")
    for k, item in enumerate(plan.values):
        _check_index(f"values[{k}] unit", item[0], units, "unit")
    for g, group in enumerate(plan.groups):
        for k, (a, _, b, _) in enumerate(group):
            _check_index(f"groups[{g}][{k}] from", a, units, "unit")
            _check_index(f"groups[{g}][{k}] to", b, units, "unit")
    for name in ("settle", "before"):
        for k, g in enumerate(getattr(plan, name)):
            _check_index(f"{name}[{k}]", g, groups, "group")
    if plan.order is not None:
        for k, u in enumerate(plan.order):
            _check_index(f"order[{k}]", u, units, "unit")
        if sorted(int(u) for u in plan.order) != list(range(units)):
            raise InputError(f"RunPlan.order = {list(plan.order)!r} does not name every unit "
                             f"once: allowed is a permutation of 0 to {units - 1}")
    for k, (u, _) in enumerate(plan.columns):
        _check_index(f"columns[{k}] unit", u, units, "unit")


class CompiledPlan:
    """A ``RunPlan`` laid out as the C loop reads it (its arrays kept alive here)."""

    def __init__(self, plan: RunPlan) -> None:
        _check_plan(plan)  # the C loop trusts every index it is given
        units = self.units = list(plan.units)
        self._keep: list[Any] = []

        handles = (ctypes.c_void_p * max(len(units), 1))(*(u.handle for u in units))
        self._keep.append(handles)
        links = [link for group in plan.groups for link in group]
        starts = [0]
        for group in plan.groups:
            starts.append(starts[-1] + len(group))
        for a, av, b, bv in links:
            self._typed(a, av, ("Real",), "connects")
            self._typed(b, bv, ("Real",), "connects")
        columns = [(u, self._typed(u, name, ("Real", "Integer", "Enumeration", "Boolean"),
                                   "records")) for u, name in plan.columns]
        order = plan.order if plan.order is not None else list(range(len(units)))
        self.n_columns = len(columns)
        ints = self._array
        self.struct = _Plan(
            len(units), ctypes.cast(handles, ctypes.c_void_p).value,
            0, ints([]), ints([], np.uint32), ints([]), ints([], np.float64),
            len(links), ints([a for a, _, _, _ in links]),
            ints([units[a].variable(av).ref for a, av, _, _ in links], np.uint32),
            ints([b for _, _, b, _ in links]),
            ints([units[b].variable(bv).ref for _, _, b, bv in links], np.uint32),
            len(plan.groups), ints(starts),
            len(plan.settle), ints(plan.settle), len(plan.before), ints(plan.before),
            int(plan.settle_after_step), ints(order),
            len(columns), ints([u for u, _ in columns]),
            ints([v.ref for _, v in columns], np.uint32),
            ints([_TYPES[v.type] for _, v in columns]))
        self._set_values(plan.values)

    def _array(self, values: list[int] | list[float], kind: Any = np.int32) -> int:
        array = np.ascontiguousarray(values if values else [0], dtype=kind)
        self._keep.append(array)
        return int(array.ctypes.data)

    def _typed(self, unit: int, name: str, allowed: tuple[str, ...], what: str) -> Variable:
        variable = self.units[unit].variable(name)
        if variable.type not in allowed:
            raise ValueError(f"{self.units[unit].name}.{name} is {variable.type or 'String'}: "
                             f"the run loop {what} only {', '.join(allowed)} variables")
        return variable

    def _set_values(self, values: list[tuple[int, str, float]]) -> None:
        for k, item in enumerate(values):
            _check_index(f"values[{k}] unit", item[0], len(self.units), "unit")
        typed = [(u, self._typed(u, name, ("Real", "Integer", "Enumeration"), "sets"), value)
                 for u, name, value in values]
        struct = self.struct
        struct.n_values = len(typed)
        struct.value_unit = self._array([u for u, _, _ in typed])
        struct.value_ref = self._array([v.ref for _, v, _ in typed], np.uint32)
        struct.value_type = self._array([_TYPES[v.type] for _, v, _ in typed])
        struct.value = self._array([value for _, _, value in typed], np.float64)

    def with_values(self, values: list[tuple[int, str, float]]) -> CompiledPlan:
        """The same plan with other values set in initialisation mode (unit, name, value):
        what changes from case to case of a study, at the cost of four small arrays."""
        twin = copy.copy(self)
        twin._keep = self._keep[:-4]  # all but this plan's values
        twin.struct = _Plan.from_buffer_copy(self.struct)
        twin._set_values(values)
        return twin


def run_plan(plan: RunPlan | CompiledPlan, n: int, h: float,
             out: np.ndarray | None = None) -> np.ndarray:
    """Run one case: ``n`` steps of ``h`` seconds. Returns ``out`` (or a new array), of
    ``n + 1`` rows of the time and the recorded columns (float64, C order; a structured
    array of as many float64 fields serves as well).

    Raises RunRefusedError with the FMU's message when one refuses a call; what was recorded
    before the refusal stays in ``out``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"run_plan: n = {n!r} steps; allowed is an integer >= 0")
    if not (isinstance(h, (int, float, np.floating)) and math.isfinite(h) and h > 0):
        raise InputError(f"run_plan: h = {h!r} s; allowed is a finite number > 0 s")
    compiled = plan if isinstance(plan, CompiledPlan) else CompiledPlan(plan)
    for unit in compiled.units:  # the plan holds their addresses: none may be freed
        _ = unit.handle
    width = 1 + compiled.n_columns
    if out is None:
        out = np.empty((n + 1, width))
    if out.nbytes != (n + 1) * width * 8 or not out.flags.c_contiguous:
        raise ValueError(f"out must be C-contiguous float64 of {n + 1} rows of {width}")
    fields: dict[str, Any] = dict(out.dtype.fields or {})
    if any(kind != np.float64 for kind, *_ in fields.values()):
        raise ValueError("out must hold float64 fields only")
    why = ctypes.create_string_buffer(1024)
    rows = runloop_library().crashfmu_run(ctypes.byref(compiled.struct), n, h,
                                          out.ctypes.data, why, len(why))
    if rows != n + 1:
        raise RunRefusedError(why.value.decode("utf-8", "replace"), int(rows))
    return out
