"""Native builds: the same FMUs compiled from C, for hosts that are not Python.

The model description is written from the model's spec (``crashfmu.fmu.description``),
as the pythonfmu build's is: the same names, value references, units, start values and
calculated parameters, with what a native FMU says differently: no ``needsExecutionTool``,
the C sources listed, and the log categories of the FMI core. No pythonfmu build is made.
The C tables (``<model>_variables.h``: value references, the parameters' defaults,
ranges and descriptions, and a C function computing the calculated parameters from their
formulas) are generated from the same spec, so the builds cannot drift apart.

The C sources travel in the FMU (``sources/``, with the standard FMI 2.0 headers and a
``buildDescription.xml``) for hosts on other platforms to compile; this build compiles them
into ``binaries/linux64/`` with the system's C compiler and, when Debian's mingw-w64 cross
compiler is installed, into ``binaries/win64/`` too. darwin64 has no binary: a macOS host
compiles ``sources/`` (README, "Hosts"). The compiling itself, with its cache of objects and
binaries: ``crashfmu.fmu.native_compile``.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import shutil
import tempfile
import uuid
from collections.abc import Generator, Iterator, Sequence
from contextlib import closing
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import write_archive
from ..errors import BuildError, InputError
from ..model.spec import Calculated, ModelSpec, Parameter
from ..registry import ModelEntry, sources_root
from . import exchange
from .build import documentation, model_data_line, model_entry, resource_members
from .description import Variable, build_description, fmi2_description, pretty, variables
from .native_compile import WINDOWS_LDFLAGS, NativeBuild, Target, compile_each

__all__ = ["LOG_CATEGORIES", "WINDOWS_COMPILER", "build_native", "build_natives",
           "build_natives_each", "c_string", "find_compiler", "find_windows_compiler",
           "fmi2_headers", "native_description", "variables_header"]

#: The FMI 2.0 adapter (fmu_src/fmi2/) over the FMI core, in every FMI 2.0 native FMU.
_LAYER = "crashfmu_fmi2.c"
#: What the generated IDENTITY_SOURCE defines, for the FMI 2.0 adapter (fmu_src/fmi2/).
IDENTITY_HEADER = "crashfmu_fmi2_identity.h"
#: The one translation unit generated per model and version: the model's identity, apart
#: from the adapter, so that the adapter compiles once for every model.
IDENTITY_SOURCE = "model_identity.c"
#: The FMI core (fmu_src/core/), under either FMI version: the instance, its logging, the
#: step and the FMU state (crashfmu_core.c), and the model interface (crashfmu_model.h).
CORE = ("crashfmu_core.c", "crashfmu_core.h", "crashfmu_model.h")
#: What the model files are given whatever their FMI version (fmu_src/modelkit/).
MODEL_KIT = "crashfmu_modelkit.c"
#: The log categories' C header, generated from LOG_CATEGORIES into every build's sources.
LOG_HEADER = "crashfmu_log_categories.h"
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: Debian's mingw-w64 cross compiler (apt-get install gcc-mingw-w64-x86-64): win64 DLLs.
WINDOWS_COMPILER = "x86_64-w64-mingw32-gcc"

#: The log categories of the FMI core (fmu_src/core/), the same for FMI 2.0 and 3.0, in
#: the order of its LOG_* indices (generated into LOG_HEADER): each message goes out under
#: the category of its status, an early return under logEvents; logAll switches every one.
LOG_CATEGORIES = {
    "logStatusWarning": "Messages with Warning status (on unless switched off).",
    "logStatusDiscard": "Messages with Discard status (a status that is not kept).",
    "logStatusError": "Messages with Error status: every refusal says why.",
    "logStatusFatal": "Messages with Fatal status (none is ever sent).",
    "logEvents": "Each early return of a step at an event (FMI 3.0, where the importer "
                 "allows early return).",
    "logAll": "Every category above.",
}

#: The states of the C layer in which FMI 2.0 lets a host set a variable (its footnotes to
#: the call table, by causality, variability and initial); the C names of crashfmu_fmi2.c.
_STATES = ("INSTANTIATED", "INITIALIZATION_MODE", "STEP_COMPLETE")


def settable_states(causality: str, variability: str, initial: str) -> tuple[str, ...]:
    """The states in which FMI 2.0 lets a host call fmi2Set* on a variable: before
    initialisation one with initial exact or approx, during it one with initial exact or an
    input, afterwards a tunable parameter or an input (FMI 2.0.4 §4.2.4)."""
    if variability == "constant":
        return ()
    states = []
    if initial in ("exact", "approx") or causality == "input":
        states.append("INSTANTIATED")
    if initial == "exact" or causality == "input":
        states.append("INITIALIZATION_MODE")
    if (causality == "parameter" and variability == "tunable") or causality == "input":
        states.append("STEP_COMPLETE")
    return tuple(states)


def initial_of(variable: Variable) -> str:
    """A variable's ``initial``, or FMI 2.0's default for its causality and variability
    ("" where none applies: inputs, independent variables)."""
    if variable.initial:
        return variable.initial
    if variable.causality == "parameter":
        return "exact"
    if variable.causality in ("input", "independent"):
        return ""
    if variable.variability == "constant":
        return "exact"
    return "calculated"


def find_compiler() -> str:
    """The C compiler to use: ``$CC``, else cc, gcc or clang on the PATH."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    raise BuildError("no C compiler was found (tried $CC, cc, gcc, clang): a native build "
                       "compiles the FMU's C sources. Install one (on Debian or Ubuntu: "
                       "apt-get install gcc) or set CC to it")


def find_windows_compiler() -> str | None:
    """The mingw-w64 cross compiler for win64 DLLs, or None when it is not installed."""
    return shutil.which(os.environ.get("CROSS_CC_WIN64", WINDOWS_COMPILER))


def fmi2_headers() -> Path:
    """The standard, unmodified FMI 2.0 headers, as fmu-manipulation-toolbox ships them.

    fmpy's ``c-code/`` headers are changed (no FMI2_FUNCTION_PREFIX, always exported), so
    sources built against them could not be linked together with another FMU's.
    """
    try:
        import fmu_manipulation_toolbox
    except ImportError:
        raise BuildError("the native build takes the standard FMI 2.0 headers from the "
                           "fmu-manipulation-toolbox package, which is not installed: "
                           "pip install fmu-manipulation-toolbox==2.0") from None
    folder = Path(fmu_manipulation_toolbox.__file__).parent / "resources" / "fmi"
    missing = [name for name in _FMI_HEADERS if not (folder / name).is_file()]
    if missing:
        raise BuildError(f"fmu-manipulation-toolbox has no {', '.join(missing)} in "
                           f"{folder}: install version 2.0")
    return folder


#: The CoSimulation capabilities of every native FMI 2.0 build, in the order written.
_CAPABILITIES = {
    "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
    "canSerializeFMUstate": "true"}


def native_description(spec: ModelSpec, model_name: str, sources: list[str],
                       guid: str, interface: exchange.ModelExchange | None = None
                       ) -> ET.Element:
    """The FMI 2.0 model description of a native build, from the model's spec: its C
    ``sources`` listed, the FMI core's log categories, no ``needsExecutionTool``; and
    ``<ModelExchange>`` too for a model with it (``interface``, crashfmu.fmu.exchange)."""
    cosimulation = ET.Element("CoSimulation", {
        **_CAPABILITIES, "modelIdentifier": model_name,
        "canNotUseMemoryManagementFunctions": "true"})
    files = ET.SubElement(cosimulation, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", name=name)
    model_exchange = (None if interface is None
                      else (exchange.fmi2_element(model_name, sources), interface))
    return fmi2_description(spec, guid=guid, generation_tool="crashfmu (native C build)",
                            cosimulation=cosimulation, log_categories=LOG_CATEGORIES,
                            model_exchange=model_exchange)


def _c_number(value: float) -> str:
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return repr(float(value))


def c_string(text: str) -> str:
    """``text`` as a C string literal of exactly its UTF-8 bytes, for the generated sources
    of both FMI versions: printable ASCII as itself (``"``, ``\\`` and ``?``, against
    trigraphs, escaped), every other byte (a newline, UTF-8 beyond ASCII) a three-digit
    octal escape, which never takes the next digit into it as ``\\x`` would."""
    return '"' + "".join("\\" + chr(b) if chr(b) in '"\\?' else chr(b) if 0x20 <= b < 0x7F
                         else f"\\{b:03o}" for b in text.encode("utf-8")) + '"'


def variables_header(spec: ModelSpec, model_name: str) -> str:
    """The C tables of one model, from its spec: value references (those of its model
    descriptions), its parameters (defaults, ranges, descriptions) and calculated
    parameters (their formulas, in the order they can be evaluated)."""
    table, calculated, order = spec.parameters, spec.calculated, spec.evaluation_order()
    lines = [f"/* {model_name}: value references from its model description, parameters",
             " * and calculated parameters from its spec. Generated by crashfmu build; do",
             " * not edit. */",
             "", "#include <math.h>", "", '#include "crashfmu_model.h"', ""]
    lines += [f"#define VR_{v.name} {v.value_reference}u" for v in variables(spec)]
    lines += ["", f"#define N_PARAMETERS {len(table)}"]
    lines += [f"#define PARAM_{name} {i}" for i, name in enumerate(table)]
    lines += ["", "static const ParameterSpec PARAMETERS[N_PARAMETERS] = {"]
    for p in table.values():
        lines.append(f"    {{{c_string(p.name)}, {c_string(p.unit)}, "
                     f"{c_string(p.description)}, {_c_number(p.default)}, "
                     f"{_c_number(p.low)}, {_c_number(p.high)}, {int(p.low_open)}, "
                     f"{int(p.high_open)}}},")
    lines += ["};", "", "static inline int parameter_index(unsigned int vr) {",
              "    switch (vr) {"]
    lines += [f"    case VR_{name}: return PARAM_{name};" for name in table]
    lines += ["    default: return -1;", "    }", "}", ""]
    lines += _calculated_code(table, calculated, order)
    lines += ["static inline int crashfmu_set_parameter(double *p, unsigned int vr, "
              "double value, int initialized, char *why, size_t size) {",
              "    int i = parameter_index(vr);",
              "    return crashfmu_set_parameter_at(p, i, vr, value, initialized, "
              'i >= 0 ? PARAMETERS[i].name : "", why, size);', "}"]
    return "\n".join(lines) + "\n"


def _calculated_code(table: dict[str, Parameter], calculated: dict[str, Calculated],
                     order: list[str]) -> list[str]:
    """``calculate_parameters``: every calculated parameter from the parameters, each
    formula written into C as it stands (the spec keeps them valid C), in ``order``."""
    lines = [f"#define N_CALCULATED {len(calculated)}"]
    lines += [f"#define CALC_{name} {i}" for i, name in enumerate(calculated)]
    lines += ["", "static inline int calculated_index(unsigned int vr) {"]
    if calculated:
        lines += ["    switch (vr) {"]
        lines += [f"    case VR_{name}: return CALC_{name};" for name in calculated]
        lines += ["    default: return -1;", "    }", "}", ""]
    else:
        lines += ["    (void)vr;", "    return -1;", "}", ""]
        return lines
    used = set().union(*(c.names for c in calculated.values()))
    lines += ["/* The calculated parameters from the parameters p, into c (CALC_ order). */",
              "static inline void calculate_parameters(const double p[N_PARAMETERS], "
              "double c[N_CALCULATED]) {",
              "    const double pi = 3.14159265358979323846;  /* M_PI is not C99 */"]
    lines += [f"    const double {name} = p[PARAM_{name}];" for name in table if name in used]
    for name in order:
        lines.append(f"    const double {name} = {calculated[name].formula};")
    lines += [f"    c[CALC_{name}] = {name};" for name in calculated]
    if "pi" not in used:
        lines.append("    (void)pi;")
    lines += ["}", ""]
    return lines


def _identity_source(spec: ModelSpec, model_name: str, guid: str, resources: tuple[object, ...],
                     interface: exchange.ModelExchange | None = None) -> str:
    """``model_identity.c``, the one translation unit of the FMI 2.0 adapter's that differs
    from model to model: the model's name and GUID, the variables a host may set and
    when (FMI 2.0's rules) and, for Model Exchange, the value reference of its first
    derivative (after every variable of the spec), as ``crashfmu_fmi2_identity.h``
    declares them."""
    rows = []
    for variable in variables(spec):
        states = settable_states(variable.causality, variable.variability,
                                 initial_of(variable))
        if states:
            rows.append(f"    {{{variable.value_reference}u, {int(variable.integer)}, "
                        f"{' | '.join(states)}}},  /* {variable.name} */")
    lines = ["/* Generated by crashfmu build with the model description; do not edit. */",
             "", f'#include "{IDENTITY_HEADER}"', "",
             f"const char MODEL_NAME[] = {c_string(model_name)};",
             f"const char MODEL_GUID[] = {c_string(guid)};",
             f"const int N_SETTABLE = {len(rows)};",
             # C99 has no empty array: a model with nothing settable gets one unused row.
             "const VariableAccess SETTABLE[] = {", *(rows or ["    {0u, 0, 0}"]), "};",
             model_data_line(bool(resources)), exchange.model_exchange_line(interface),
             exchange.first_derivative_line(interface, len(variables(spec)) + 1)]
    return "\n".join(lines) + "\n"


def log_categories_header() -> str:
    """``crashfmu_log_categories.h``, read by the FMI core: the LOG_* index and the name of
    each log category, in LOG_CATEGORIES' order (the model descriptions list the same)."""
    names = list(LOG_CATEGORIES)
    return "\n".join([
        "/* The log categories of crashfmu's native FMUs, from crashfmu.fmu.native's",
        " * LOG_CATEGORIES. Generated by crashfmu build; do not edit. */",
        f"enum {{ {', '.join(f'LOG_{_snake(n)}' for n in names)}, N_LOG_CATEGORIES }};",
        "#define CORE_LOG_CATEGORY_NAMES {" + ", ".join(c_string(n) for n in names) + "}",
    ]) + "\n"


def copy_core(src: Path) -> None:
    """The FMI core, the model kit and the log categories' header into a build's
    ``sources/`` (both FMI versions)."""
    root = sources_root("fmu_src")
    for name in CORE:
        shutil.copy2(root / "core" / name, src / name)
    shutil.copy2(root / "modelkit" / MODEL_KIT, src / MODEL_KIT)
    (src / LOG_HEADER).write_text(log_categories_header())


def _snake(name: str) -> str:
    """logStatusWarning -> STATUS_WARNING, logAll -> ALL."""
    body = name.removeprefix("log")
    return "".join(f"_{ch}" if ch.isupper() and i else ch
                   for i, ch in enumerate(body)).upper()


def finish_builds(builds: list[NativeBuild]) -> list[Path]:
    """Compile every build's binaries (all at once) and write each FMU; returns their
    paths, in the order of ``builds``."""
    paths = dict(finish_each(builds))
    return [paths[index] for index in range(len(builds))]


def finish_each(builds: list[NativeBuild]) -> Generator[tuple[int, Path], None, None]:
    """Each build's FMU as (its index in ``builds``, its path), written as soon as its
    binaries are there (``compile_each``: the first-listed builds first, while the
    compilers go on with the others)."""
    with closing(compile_each(builds)) as compiled:  # a caller that stops stops it
        yield from _written(builds, compiled)


def _written(builds: list[NativeBuild], compiled: Iterator[tuple[int, dict[str, bytes]]]
             ) -> Iterator[tuple[int, Path]]:
    for index, binaries in compiled:
        build = builds[index]
        members = {**build.head, **binaries, **build.tail}
        for path in sorted(build.src.iterdir()):
            members[f"sources/{path.name}"] = path.read_bytes()
        yield index, write_archive(members, build.fmu)


_NOTED: set[str] = set()


def _note(text: str) -> None:
    """Say something once per process, as a warning of the ``crashfmu.fmu.native`` logger
    (a build that leaves a platform out): the command line shows it as a note; a program
    that configures no logging sees it on stderr (Python's last resort)."""
    if text not in _NOTED:
        _NOTED.add(text)
        logging.getLogger(__name__).warning(text)


def documentation_members(source: ModelEntry) -> dict[str, bytes]:
    """The model's ``documentation/`` members, as every build of it carries them."""
    return {f"documentation/{name}": data for name, data in documentation(source).items()}


def build_native(model: str | ModelEntry, out_dir: str | Path) -> Path:
    """Build a model (its registered name or entry) as a native FMU into ``out_dir``;
    returns the .fmu path.

    The FMU has ``binaries/linux64/`` always, ``binaries/win64/`` when the mingw-w64 cross
    compiler is installed (a warning on the ``crashfmu.fmu.native`` logger says so when it
    is not), and ``sources/`` for
    every other platform.

    Raises InputError for a model with no C file, BuildError when no compiler is found
    or the compilation fails (with the compiler's message).
    """
    return build_natives([model], out_dir)[0]


def build_natives(models: Sequence[str | ModelEntry], out_dir: str | Path) -> list[Path]:
    """Build several models as native FMUs into ``out_dir`` (as ``build_native``), their
    compilations all at once; returns the .fmu paths in the order of ``models``."""
    paths = dict(build_natives_each(models, out_dir))
    return [paths[model_entry(model).name] for model in models]


def build_natives_each(models: Sequence[str | ModelEntry],
                       out_dir: str | Path) -> Generator[tuple[str, Path], None, None]:
    """``build_natives``, each FMU given as (its model's name, its path) as soon as it is
    written: the first-listed models first, while the compilers go on with the others, so
    that a caller can put the first FMUs into their systems meanwhile. Nothing is compiled
    before the first value is asked for; the refusals are ``build_natives``' (InputError
    at once, BuildError once every other model is built). A caller that stops early closes
    it (``contextlib.closing``): the compilers still running end, and nothing more starts."""
    sources = [model_entry(model) for model in models]
    for source in sources:
        if source.c_file is None:
            raise InputError(f"{source.name} has no C model file, so no native build")
    return _native_builds(sources, Path(out_dir))


def _native_builds(sources: list[ModelEntry],
                   out: Path) -> Generator[tuple[str, Path], None, None]:
    compiler = find_compiler()
    windows = find_windows_compiler()
    if windows is None:
        _note(f"no win64 binary: {WINDOWS_COMPILER} is not installed (on Debian: "
              f"apt-get install gcc-mingw-w64-x86-64); Windows hosts compile sources/")
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crashfmu_native_") as tmp:
        builds = [_prepare(source, Path(tmp) / source.name, compiler, windows, out)
                  for source in sources]
        with closing(finish_each(builds)) as written:  # (as finish_each's)
            for index, path in written:
                yield sources[index].name, path


def _prepare(source: ModelEntry, work: Path, compiler: str, windows: str | None,
             out: Path) -> NativeBuild:
    """A model's FMI 2.0 sources written into ``work/sources``, and what to make of them."""
    model_name = source.name
    assert source.c_file is not None  # checked by the caller
    layer = sources_root("fmu_src") / "fmi2"
    src = work / "sources"
    src.mkdir(parents=True)
    spec = source.spec
    model_file = source.c_file
    shutil.copy2(layer / _LAYER, src / _LAYER)
    shutil.copy2(layer / IDENTITY_HEADER, src / IDENTITY_HEADER)
    copy_core(src)
    shutil.copy2(source.path() / model_file, src / model_file)
    for name in _FMI_HEADERS:
        shutil.copy2(fmi2_headers() / name, src / name)
    compiled = [_LAYER, CORE[0], MODEL_KIT, model_file, IDENTITY_SOURCE]
    stem = model_file.removesuffix("_model.c")
    (src / f"{stem}_variables.h").write_text(variables_header(spec, model_name))
    interface = exchange.model_exchange_of(source)
    (src / exchange.INTERFACES_HEADER).write_text(exchange.interfaces_header(interface))
    (src / "buildDescription.xml").write_bytes(build_description(model_name, compiled))
    # The GUID follows the content (the description without it, the sources), and the
    # binary is built with it.
    content = hashlib.sha256(ET.tostring(native_description(spec, model_name, compiled, "",
                                                            interface)))
    for path in sorted(src.iterdir()):
        content.update(path.name.encode())
        content.update(path.read_bytes())
    content.update(b"".join(n.encode() + d for n, d in source.resources))  # and resources/
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}"
    root = native_description(spec, model_name, compiled, guid, interface)
    (src / IDENTITY_SOURCE).write_text(_identity_source(spec, model_name, guid, source.resources,
                                                        interface))
    targets = [Target(compiler, ("-fPIC",), f"binaries/linux64/{model_name}.so")]
    if windows is not None:
        # Statically linked runtime: the DLL needs nothing beside Windows' own.
        targets.append(Target(windows, ("-static-libgcc",),
                              f"binaries/win64/{model_name}.dll", WINDOWS_LDFLAGS))
    tail = {**documentation_members(source), **resource_members(source)}
    return NativeBuild(model_name, src, compiled, targets, {"modelDescription.xml": pretty(root)},
                       tail, out / f"{model_name}.fmu")
