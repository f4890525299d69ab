"""FMI 3.0 native builds: the same C models as the FMI 2.0 native FMUs, over the same FMI
core (``fmu_src/core/``), behind the FMI 3.0 co-simulation adapter (``fmu_src/fmi3/``).

The FMI 3.0 model description is written from the model's spec, as the FMI 2.0 ones are
(``crashfmu.fmu.description``), so all say the same names, value references, units,
causalities and start values: ``<Float64>``/``<Int32>`` for ``Real``/``Integer``, the
independent variable ``time`` (a model's own ``time`` variable, Belt's clock, becomes it;
other models get one of their own), ``ModelStructure`` by value reference, an
``instantiationToken`` derived from the content. No other build is made first. The C
variable table is the FMI 2.0 build's generator's, from the same spec, so the model files
compile unchanged under either version. Sources
travel in ``sources/`` with ``buildDescription.xml``; the binaries are
``binaries/x86_64-linux/`` (the system's C compiler) and ``binaries/x86_64-windows/``
where the mingw-w64 cross compiler is installed.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import sys
import tempfile
import uuid
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import write_archive
from ..errors import BuildError, InputError
from ..registry import ModelEntry, sources_root
from .build import model_entry
from .description import fmi3_description, pretty
from .native import (
    CORE,
    LOG_CATEGORIES,
    MODEL_KIT,
    WINDOWS_COMPILER,
    Target,
    _note,
    build_description,
    compile_binaries,
    copy_core,
    documentation_members,
    find_compiler,
    find_windows_compiler,
    variables_header,
)

__all__ = ["FMI3_HEADERS", "WINDOWS", "build_native3", "cross_compilers", "fmi3_headers",
           "model_description3"]

#: The FMI 3.0 adapter (fmu_src/fmi3/) over the FMI core it shares with 2.0.
_LAYER = "crashfmu_fmi3.c"
#: The standard FMI 3.0 headers, as fmu-manipulation-toolbox ships them (unmodified).
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
#: FMI 3.0's name of the Windows platform, built with native.WINDOWS_COMPILER.
WINDOWS = "x86_64-windows"


def fmi3_headers() -> Path:
    """The folder of the standard FMI 3.0 headers (fmu-manipulation-toolbox's resources).

    fmpy's ``c-code/`` has FMI 3.0 headers too (standard 3.0.1 ones, apart from its FMI 2.0
    headers, which it changed); the toolbox's are the standard's 3.0.2, whose callback
    types are declared with ``(void)`` and so compile clean under -Wstrict-prototypes.
    """
    import fmu_manipulation_toolbox

    return Path(fmu_manipulation_toolbox.__file__).parent / "resources" / "fmi"


def _host_platform() -> str:
    """This machine's FMI 3.0 platform tuple, for the system compiler's binary."""
    if not sys.platform.startswith("linux"):
        raise BuildError(f"the FMI 3.0 build compiles on Linux (this is {sys.platform}); "
                           f"elsewhere, compile the FMU's sources/ (buildDescription.xml)")
    return f"{platform.machine()}-linux"


def cross_compilers() -> dict[str, str | None]:
    """The cross compiler of each platform other than this one's (None: not installed)."""
    return {WINDOWS: find_windows_compiler()}


def model_description3(source: ModelEntry, token: str) -> ET.Element:
    """The FMI 3.0 model description of a model's native build, from its spec."""
    return fmi3_description(source.spec, token=token, model_identifier=source.name,
                            log_categories=LOG_CATEGORIES, events=source.events)


def build_native3(model: str | ModelEntry, out_dir: str | Path) -> Path:
    """Build a model (its registered name or entry) as an FMI 3.0 native co-simulation FMU
    into ``out_dir``; returns the .fmu path.

    Raises ValueError for a model with no C model file, BuildError when no C compiler
    is found or a compilation fails (with the compiler's message).
    """
    source = model_entry(model)
    model_name = source.name
    if source.c_file is None:
        raise InputError(f"{model_name} has no C model file, so no native build")
    compiler = find_compiler()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crashfmu_fmi3_") as tmp:
        work = Path(tmp)
        src = work / "sources"
        src.mkdir()
        fmu_src = sources_root("fmu_src")
        shutil.copy2(fmu_src / "fmi3" / _LAYER, src / _LAYER)
        copy_core(src)
        shutil.copy2(source.path() / source.c_file, src / source.c_file)
        for name in FMI3_HEADERS:
            shutil.copy2(fmi3_headers() / name, src / name)
        compiled = [_LAYER, CORE[0], MODEL_KIT, source.c_file]
        stem = source.c_file.removesuffix("_model.c")
        (src / f"{stem}_variables.h").write_text(variables_header(source.spec, model_name))
        root = model_description3(source, "")
        time_vr = next(v.get("valueReference") for v in root.iter()
                       if v.get("causality") == "independent")
        # The token follows the content, and the binaries are built with it.
        content = hashlib.sha256(ET.tostring(root))
        for path in sorted(src.iterdir()):
            content.update(path.name.encode())
            content.update(path.read_bytes())
        token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, content.hexdigest())) + "}"
        root = model_description3(source, token)
        identity = [f'#define MODEL_NAME "{model_name}"', f'#define MODEL_TOKEN "{token}"',
                    f"#define VR_TIME {time_vr}u"]
        if source.events:
            identity.append("#define CRASHFMU_MODEL_EVENTS 1")
        (src / "model_identity.h").write_text("\n".join(identity) + "\n")
        (src / "buildDescription.xml").write_bytes(build_description(model_name, compiled))
        members = {"modelDescription.xml": pretty(root), **documentation_members(source)}
        targets = [Target(compiler, ("-fPIC",), f"binaries/{_host_platform()}/{model_name}.so")]
        windows = find_windows_compiler()
        if windows is not None:
            # Statically linked runtime: the DLL needs nothing beside Windows' own.
            targets.append(Target(windows, ("-static-libgcc",),
                                  f"binaries/{WINDOWS}/{model_name}.dll"))
        else:
            _note(f"no {WINDOWS} binary: {WINDOWS_COMPILER} is not installed (on Debian: "
                  f"apt-get install gcc-mingw-w64-x86-64); Windows hosts compile sources/")
        members.update(compile_binaries(src, compiled, targets, model_name))
        for path in sorted(src.iterdir()):
            members[f"sources/{path.name}"] = path.read_bytes()
        return write_archive(members, out / f"{model_name}.fmu")
