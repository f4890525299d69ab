"""Zip archives of crash tests: checked as an attacker may have written them, and read.

An ISO-MME or NHTSA test in a ``.zip`` archive, as NHTSA hands them out, is read as it
is (``read_zipped_test``): it is unpacked into a temporary folder, read, and the folder
removed. ``crashfmu.pulse.fetch`` checks a downloaded archive with ``check_test_archive``
before it keeps it.

A member's name is a string from the file, not a path: ``../x``, ``/etc/x``, ``C:x`` or
``a\\..\\b`` would reach outside the folder it is unpacked into, and the name must not be
opened as it is either. An archive is checked whole before anything is unpacked, by the same
rules as every FMU and SSP (``crashfmu.archive.check_archive``): every name a plain relative
name inside the archive, only files and folders, and sizes that a crash test has (up to
``ARCHIVE_LIMIT`` in all, larger than an FMU's limit). Zip headers state each member's
size before it is expanded, so a zip bomb (a run of zeros deflated a thousandfold) is
refused on what it states; and ``zipfile`` stops a member at its stated size and checks
its CRC as it is read, so a member that lies about its size cannot expand further.

Only members that pass are written, each to the path made of its checked name under the
folder, and only those paths are read afterwards.
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

from ..archive import check_archive, extract_members
from ..errors import InputError
from .iso_mme import read_mme_pulse
from .nhtsa import read_nhtsa_pulse
from .record import Pulse, PulseFileError

__all__ = ["ARCHIVE_LIMIT", "check_test_archive", "ev5_in_archive", "read_zipped_test"]

#: The most a crash test's archive may unpack to [bytes]; a real test with hundreds of
#: channels is some hundred MB (an FMU may unpack to far less:
#: ``crashfmu.archive.MAX_UNPACKED_BYTES``).
ARCHIVE_LIMIT = 4 * 1024 ** 3


def check_test_archive(archive: zipfile.ZipFile, where: str,
                       limit: int = ARCHIVE_LIMIT) -> None:
    """Refuse a crash test's archive that may not be unpacked, from its headers only
    (nothing is expanded): ``crashfmu.archive.check_archive``'s rules, with at most
    ``limit`` [bytes] unpacked in all. PulseFileError (one line, naming ``where``)."""
    try:
        check_archive(archive, where, max_unpacked_bytes=limit)
    except InputError as error:
        raise PulseFileError(f"{error}; a crash test's archive holds plain files under "
                             f"plain names") from None


def read_zipped_test(path: Path, channel: str | None = None) -> Pulse:
    """An ISO-MME or NHTSA test in a zip archive (the form NHTSA hands them out in).

    The archive is checked whole first (``check_test_archive``: member names, kinds and
    sizes); then its files are unpacked into a temporary folder, and only the paths
    made there are opened, never a member's name as it is.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            check_test_archive(archive, str(path))
            names = [m.filename for m in archive.infolist() if not m.is_dir()]
            if not any(n.upper().endswith((".EV5", ".MME")) for n in names):
                raise PulseFileError(f"{path}: holds no .EV5 file (NHTSA) and no .mme file "
                                     f"(ISO-MME); it has {len(names)} other file(s)")
            with tempfile.TemporaryDirectory(prefix="crashfmu-") as folder:
                try:
                    files = extract_members(archive, names, Path(folder), str(path))
                except InputError as error:  # a member that fails its CRC
                    raise PulseFileError(str(error)) from None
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
    (``check_test_archive``), is no zip, or holds no EV5 file is refused."""
    try:
        with zipfile.ZipFile(path) as archive:
            check_test_archive(archive, str(path))
            member = next((n for n in archive.namelist() if n.upper().endswith(".EV5")),
                          None)
            if member is None:
                raise PulseFileError(f"{path}: holds no .EV5 file, so it is no NHTSA test")
            return member, archive.read(member).decode("latin-1")
    except zipfile.BadZipFile as error:
        raise PulseFileError(f"{path}: not a zip archive, or a damaged one ({error})"
                             .replace(" (File is not a zip file)", "")) from None
