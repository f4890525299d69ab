"""Reading measured pulses: ``read_pulse`` picks the reader for a path, and this is where
the readers' public names are imported from.

One module per format, sharing ``record`` (the ``Pulse`` record, ``PulseFileError``, text
and units); see each for its format:

- ``csv_pulse``: a time and an acceleration column of a CSV file;
- ``iso_mme``: an ISO-MME (ISO/TS 13499) test, its ``.mme`` file and ``Channel`` folder;
- ``nhtsa``: an NHTSA test, its ``.EV5`` file and one file per channel;
- ``zipped``: either test in a ``.zip`` archive, as NHTSA hands them out, checked before
  it is unpacked into a temporary folder.

``nhtsa:10146`` names NHTSA test 10146, downloaded once into a cache
(``crashfmu.pulse.fetch``).

Every problem with a file is a ``PulseFileError`` (an ``InputError``, so also a
ValueError) that names the file and, where there is one, the line: nothing is read
partially or silently. Every reader returns the whole record, samples before time zero
included.
"""

from __future__ import annotations

from pathlib import Path

from .csv_pulse import ACCELERATION_NAMES, read_csv_pulse
from .iso_mme import read_mme_pulse
from .nhtsa import EV5_FIELDS, Ev5Field, describe_ev5, read_nhtsa_pulse
from .record import (
    ACCELERATION_UNITS,
    TIME_UNITS,
    Pulse,
    PulseFileError,
    one_test_file,
    read_text,
)
from .zipped import ev5_in_archive, read_zipped_test

__all__ = [
    "ACCELERATION_NAMES",
    "ACCELERATION_UNITS",
    "EV5_FIELDS",
    "NHTSA_SCHEME",
    "TIME_UNITS",
    "Ev5Field",
    "Pulse",
    "PulseFileError",
    "describe_nhtsa_test",
    "read_csv_pulse",
    "read_mme_pulse",
    "read_nhtsa_pulse",
    "read_pulse",
]

#: ``nhtsa:10146`` names NHTSA's test 10146 wherever a pulse file is asked for.
NHTSA_SCHEME = "nhtsa:"


def read_pulse(path: str | Path, *, time_unit: str | None = None,
               accel_unit: str | None = None, channel: str | None = None,
               time_column: str | int = 0, accel_column: str | int | None = None) -> Pulse:
    """Read a pulse file: NHTSA for an .EV5 file or a folder holding one, ISO-MME for a
    .mme file or a folder holding one, CSV otherwise; a .zip of either test; and
    ``nhtsa:NUMBER``, NHTSA's test of that number, downloaded once into the cache.

    ``time_column`` and ``accel_column`` pick CSV columns by header name or 0-based index
    (``accel_column`` None: see ``read_csv_pulse``); ``channel`` is for an ISO-MME or
    NHTSA test, and refused for a CSV file.
    """
    if str(path).lower().startswith(NHTSA_SCHEME):
        from .fetch import fetch_nhtsa_test, nhtsa_test_number

        path = fetch_nhtsa_test(nhtsa_test_number(str(path)[len(NHTSA_SCHEME):])).path
    path = Path(path)
    # (a test's .mme or .EV5 file that is a link to nowhere, a loop, is its reader's to
    # refuse, in the words it has for a test's files: record.outside_test)
    if not path.exists() and not (path.is_symlink()
                                  and path.suffix.lower() in (".mme", ".ev5")):
        raise PulseFileError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".zip":
        return read_zipped_test(path, channel)
    if path.is_dir():
        found = one_test_file(path)  # (a folder of two tests is refused, naming them)
        if found is not None and found.suffix.upper() == ".EV5":
            return read_nhtsa_pulse(path, channel=channel)
        return read_mme_pulse(path, channel=channel)
    if path.suffix.upper() == ".EV5":
        return read_nhtsa_pulse(path, channel=channel)
    if path.suffix.lower() == ".mme":
        return read_mme_pulse(path, channel=channel)
    if channel is not None:  # never dropped silently: a run would name a channel not read
        raise PulseFileError(
            f"{path}: channel {channel!r} is asked of a CSV file, which has columns, not "
            f"channels (a channel is an ISO-MME channel code or an NHTSA curve number); "
            f"leave the channel out: a CSV's acceleration is the column its header names "
            f"{', '.join(ACCELERATION_NAMES[:4])}, ..., else the second (crashfmu metrics "
            f"--accel-column chooses another)")
    return read_csv_pulse(path, time_unit=time_unit, accel_unit=accel_unit,
                          time_column=time_column, accel_column=accel_column)


def describe_nhtsa_test(path: str | Path) -> str:
    """One line on an NHTSA test (its .EV5 file, or the .zip holding it): the title, the
    number of channels, and vehicle 1's speed, weight and static crush as stated."""
    path = Path(path)
    if path.suffix.lower() == ".zip":
        member, text = ev5_in_archive(path)
        return describe_ev5(Path(member).name, text, Path(f"{path}:{member}"))
    return describe_ev5(path.name, read_text(path), path)
