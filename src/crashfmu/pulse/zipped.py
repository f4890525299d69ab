"""Zip archives of crash tests: checked as an attacker may have written them, and read.

An ISO-MME or NHTSA test in a ``.zip`` archive, as NHTSA hands them out, is read as it
is (``read_zipped_test``): it is unpacked into a temporary folder, read, and the folder
removed. ``crashfmu.pulse.fetch`` checks a downloaded archive with ``archive_problems``
before it keeps it.

A member's name is a string from the file, not a path: ``../x``, ``/etc/x``, ``C:x`` or
``a\\..\\b`` would reach outside the folder it is unpacked into, and the name must not be
opened as it is either. An archive is checked whole before anything is unpacked: every
name a plain relative name inside the archive (``archive_problems``), no symbolic link, and
sizes that a crash test has. Zip headers state each member's size before it is expanded,
so a zip bomb (a run of zeros deflated a thousandfold) is refused on what it states; and
``zipfile`` stops a member at its stated size and checks its CRC as it is read, so a member
that lies about its size cannot expand further.

Only members that pass are written, each to the path made of its checked name under the
folder, and only those paths are read afterwards.
"""

from __future__ import annotations

import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

from .iso_mme import read_mme_pulse
from .nhtsa import read_nhtsa_pulse
from .record import Pulse, PulseFileError

__all__ = [
    "ARCHIVE_LIMIT",
    "NAME_LIMIT",
    "RATIO_LIMIT",
    "archive_problems",
    "ev5_in_archive",
    "extract_checked",
    "member_problem",
    "read_zipped_test",
]

#: The most an archive may unpack to [bytes]; a real test with hundreds of channels is
#: some hundred MB.
ARCHIVE_LIMIT = 4 * 1024 ** 3
#: The largest expansion of a member larger than ``RATIO_FLOOR`` [uncompressed /
#: compressed]. Channel files are numbers as text and deflate some 3 to 10 times; a run of
#: zeros deflates about 1000 times.
RATIO_LIMIT = 100.0
#: Members up to this size [bytes] are not held to the ratio: a small, regular file (an
#: empty channel, a header) may deflate well and costs nothing.
RATIO_FLOOR = 1024 ** 2
#: The longest member name [characters], and the longest part of one (a file system's).
NAME_LIMIT = 1024
PART_LIMIT = 255


def member_problem(info: zipfile.ZipInfo) -> str | None:
    """Why member ``info`` may not be unpacked (its name or its kind), or None."""
    name = info.filename
    shown = repr(name if len(name) <= 60 else name[:57] + "...")
    if not name or "\x00" in name:
        return f"member {shown} has an empty name or one with a NUL character"
    if len(name) > NAME_LIMIT:
        return f"member {shown} has a name of {len(name)} characters (at most {NAME_LIMIT})"
    if "\\" in name:
        return f"member {shown} has a backslash in its name (a Windows path)"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return f"member {shown} has an absolute name (or a drive, as in C:)"
    parts = PurePosixPath(name).parts
    if any(part in ("..", ".") for part in name.rstrip("/").split("/")):
        return f"member {shown} names a '..' or '.' folder"
    if any(len(part) > PART_LIMIT for part in parts):
        return f"member {shown} has a part longer than {PART_LIMIT} characters"
    if any(":" in part for part in parts):
        return f"member {shown} has a ':' in its name (a drive or a stream on Windows)"
    kind = stat.S_IFMT(info.external_attr >> 16)
    if kind and kind not in (stat.S_IFREG, stat.S_IFDIR):
        what = "a symbolic link" if kind == stat.S_IFLNK else "not a regular file"
        return f"member {shown} is {what}"
    return None


def archive_problems(archive: zipfile.ZipFile, *, limit: int = ARCHIVE_LIMIT,
                     ratio: float = RATIO_LIMIT) -> list[str]:
    """Everything that forbids unpacking ``archive``, one line each, from its headers only
    (nothing is expanded): hostile member names and kinds, a total size over ``limit``
    [bytes], and members that expand more than ``ratio`` times. Empty: it may be unpacked.
    """
    members = archive.infolist()
    problems = [p for p in (member_problem(m) for m in members) if p is not None]
    seen: set[str] = set()
    for m in members:
        key = m.filename.rstrip("/")
        if key in seen:
            problems.append(f"member {key[:60]!r} is in the archive twice")
            break
        seen.add(key)
    total = sum(m.file_size for m in members)
    if total > limit:
        problems.append(f"it unpacks to {total / 1024 ** 2:.1f} MiB, more than the "
                        f"{limit / 1024 ** 2:g} MiB a crash test takes")
    for m in members:
        if m.file_size > RATIO_FLOOR and m.file_size > ratio * max(m.compress_size, 1):
            problems.append(f"member {m.filename[:60]!r} expands {m.file_size:,} bytes from "
                            f"{m.compress_size:,} (more than {ratio:g} times: a zip bomb?)")
            break
    return problems


def extract_checked(archive: zipfile.ZipFile, folder: Path) -> list[Path]:
    """Unpack the files of ``archive`` (checked by ``archive_problems`` first: this refuses
    nothing itself) under ``folder``, each to its own name there, and return their paths.

    Each member is streamed through ``zipfile``, which stops at its stated size and raises
    ``zipfile.BadZipFile`` on a CRC that does not match.
    """
    written = []
    root = folder.resolve()
    for info in archive.infolist():
        if info.is_dir():
            continue
        target = root.joinpath(*PurePosixPath(info.filename).parts)
        if root not in target.parents:  # checked already; a second lock on the door
            raise PulseFileError(f"member {info.filename!r} leaves {root}")
        target.parent.mkdir(parents=True, exist_ok=True)
        with archive.open(info) as source, target.open("xb") as sink:
            shutil.copyfileobj(source, sink, 1024 ** 2)
        written.append(target)
    return written


def read_zipped_test(path: Path, channel: str | None = None) -> Pulse:
    """An ISO-MME or NHTSA test in a zip archive (the form NHTSA hands them out in).

    The archive is checked whole first (``archive_problems``: member names, kinds and
    sizes); then its files are unpacked into a temporary folder, and only the paths
    made there are opened, never a member's name as it is.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            problems = archive_problems(archive)
            if problems:
                more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
                raise PulseFileError(f"{path}: not unpacked: {problems[0]}{more}; a crash "
                                     f"test's archive holds plain files under plain names")
            names = [m.filename for m in archive.infolist() if not m.is_dir()]
            if not any(n.upper().endswith((".EV5", ".MME")) for n in names):
                raise PulseFileError(f"{path}: holds no .EV5 file (NHTSA) and no .mme file "
                                     f"(ISO-MME); it has {len(names)} other file(s)")
            with tempfile.TemporaryDirectory(prefix="crashfmu-") as folder:
                files = extract_checked(archive, Path(folder))
                ev5 = [f for f in files if f.suffix.upper() == ".EV5"]
                mme = [f for f in files if f.suffix.lower() == ".mme"]
                inner = (ev5 or mme)[0]
                prefix = f"{Path(folder).resolve()}/"
                try:
                    pulse = (read_nhtsa_pulse(inner, channel=channel) if ev5 else
                             read_mme_pulse(inner, channel=channel))
                except PulseFileError as error:
                    # Name the archive's members, not the temporary folder, now gone.
                    raise PulseFileError(str(error).replace(prefix, f"{path}:")) from None
    except zipfile.BadZipFile as error:
        raise PulseFileError(f"{path}: not a zip archive, or a damaged one ({error})"
                             .replace(" (File is not a zip file)", "")) from None
    except OSError as error:
        raise PulseFileError(f"{path}: cannot be unpacked ({error.strerror or error})"
                             ) from None
    # The samples are in memory; name the archive and the member(s) they came from.
    pulse.source = pulse.source.replace(prefix, f"{path}:")
    for key, value in pulse.info.items():
        pulse.info[key] = value.replace(prefix, f"{path}:")
    return pulse


def ev5_in_archive(path: Path) -> tuple[str, str]:
    """The name and the text (Latin-1) of the EV5 file in the NHTSA archive ``path``,
    read from the archive without unpacking it; an archive that may not be unpacked
    (``archive_problems``), is no zip, or holds no EV5 file is refused."""
    try:
        with zipfile.ZipFile(path) as archive:
            problems = archive_problems(archive)
            if problems:
                raise PulseFileError(f"{path}: not read: {problems[0]}")
            member = next((n for n in archive.namelist() if n.upper().endswith(".EV5")),
                          None)
            if member is None:
                raise PulseFileError(f"{path}: holds no .EV5 file, so it is no NHTSA test")
            return member, archive.read(member).decode("latin-1")
    except zipfile.BadZipFile as error:
        raise PulseFileError(f"{path}: not a zip archive, or a damaged one ({error})"
                             .replace(" (File is not a zip file)", "")) from None
