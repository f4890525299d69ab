"""Binaries of a native FMU as an importer makes or inspects them (a helper of the
conformance and FMI 3.0 tests, not a test module).

An importer on another platform compiles ``sources/`` itself: the files that
``sources/buildDescription.xml`` lists, with a plain ``cc -shared -fPIC`` (no flag of ours)
or with fmpy's CMake build (``fmpy.build.build_platform_binary``). What a shipped binary
needs from the C library (``objdump -T``) and whether it is stripped (``readelf -S``, and
mingw's ``objdump`` for a DLL) are read with binutils.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path
from xml.etree import ElementTree as ET

#: The newest glibc symbol version a shipped binary may need: manylinux2014's glibc (2.17;
#: RHEL 8 has 2.28), the oldest that industrial Linux hosts still run.
GLIBC_LIMIT = (2, 17)
#: mingw-w64's binutils, for the win64 DLLs.
MINGW_OBJDUMP = "x86_64-w64-mingw32-objdump"


def source_files(folder: Path) -> list[str]:
    """The C files an extracted FMU's ``sources/buildDescription.xml`` says to compile."""
    root = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    return [f.get("name", "") for f in root.iter("SourceFile")]


def copy_without_binaries(folder: Path, into: Path) -> Path:
    """A copy of an extracted FMU with no binary of ours in it."""
    shutil.copytree(folder, into)
    shutil.rmtree(into / "binaries")
    return into


def compile_plain(compiler: str, folder: Path, library: Path) -> Path:
    """``cc -shared -fPIC`` on the listed sources, as an importer's makefile would: no
    visibility flag, no warning flags, nothing of crashfmu's own build."""
    sources = folder / "sources"
    library.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run([compiler, "-shared", "-fPIC", "-I", str(sources),
                    *(str(sources / name) for name in source_files(folder)), "-lm", "-o",
                    str(library)], check=True, capture_output=True, text=True)
    return library


def compile_fmpy(folder: Path, build_dir: Path) -> None:
    """fmpy's build from sources (CMake, reading buildDescription.xml) into ``folder``'s
    ``binaries/``."""
    from fmpy.build import build_platform_binary

    build_dir.mkdir(parents=True, exist_ok=True)
    build_platform_binary(folder, build_dir=build_dir)


def exported(library: Path) -> set[str]:
    """The names a shared library exports (``nm -D --defined-only``)."""
    done = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True,
                          text=True, check=True)
    return {line.split()[-1] for line in done.stdout.splitlines() if line.strip()}


def glibc_needs(library: Path) -> dict[str, tuple[int, ...]]:
    """Each symbol the library takes from glibc, with the symbol version it needs
    (``objdump -T``: the dynamic symbol table)."""
    done = subprocess.run(["objdump", "-T", str(library)], capture_output=True, text=True,
                          check=True)
    needs = {}
    for line in done.stdout.splitlines():
        found = re.search(r"\(?GLIBC_([0-9.]+)\)?\s+(\S+)$", line)
        if found:
            needs[found.group(2)] = tuple(int(p) for p in found.group(1).split("."))
    return needs


def elf_sections(library: Path) -> set[str]:
    """The section names of an ELF file (``readelf -S -W``)."""
    done = subprocess.run(["readelf", "-S", "-W", str(library)], capture_output=True,
                          text=True, check=True)
    return set(re.findall(r"\]\s+(\.\S+)", done.stdout))


def pe_sections_and_symbols(dll: Path) -> tuple[set[str], list[str]]:
    """The section names of a win64 DLL and the entries of its COFF symbol table (the
    export table is apart from it), read with mingw's objdump."""
    headers = subprocess.run([MINGW_OBJDUMP, "-h", str(dll)], capture_output=True,
                             text=True, check=True).stdout
    sections = set(re.findall(r"^\s*\d+\s+(\.\S+)", headers, re.MULTILINE))
    table = subprocess.run([MINGW_OBJDUMP, "-t", str(dll)], capture_output=True, text=True,
                           check=True).stdout
    symbols = [line for line in table.splitlines() if re.match(r"^\[\s*\d+\]", line)]
    return sections, symbols
