"""Reading a pulse from a CSV file.

A time column and an acceleration column (the first two, or chosen by name or index),
separated by commas, semicolons or tabs; ``#`` starts a comment line. Numbers have a
decimal point; a file with decimal commas is refused with a hint saying so. Units come
from the options, or from the header ("time [ms]", "accel (g)", or a suffix: "t_s",
"t_ms", "accel_g", "accel_mps2"); if neither says, the file is refused rather than
guessed.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from .record import (
    ACCELERATION_LIMIT,
    ACCELERATION_UNITS,
    TIME_UNITS,
    Pulse,
    PulseFileError,
    check_in_si,
    finite_number,
    read_text,
    unit_factor,
)

__all__ = ["ACCELERATION_NAMES", "RECORD_DURATION", "read_csv_pulse"]

#: A unit in a column's title: in brackets or parentheses ("time [ms]", "a (m/s2)"), or as
#: a suffix after an underscore, as exports write them ("t_s", "accel_g", "accel_mps2").
_HEADER_UNIT = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]\s*$"
                          r"|_((?i:ms|s|g|mps2|m/s2|m/s\^2))$")


def _unit_from_header(column: str) -> str | None:
    match = _HEADER_UNIT.search(column.strip())
    if match is None:
        return None
    return match.group(1) or match.group(2)


#: Header names (without their unit) that say a column is the acceleration, as written by
#: people and by fmpy (whose CSV of CrashPulse has time, x, v, a, ...).
ACCELERATION_NAMES = ("a", "acc", "accel", "acceleration", "ax", "a_x", "accel_x",
                      "acceleration_x", "a_vehicle", "deceleration")


def _acceleration_column(header: list[str]) -> int | None:
    """The one column whose name, less its unit, is an acceleration's; None if no column's
    or several columns' are."""
    found = [i for i, title in enumerate(header)
             if _HEADER_UNIT.sub("", title).strip().strip('"').lower() in ACCELERATION_NAMES]
    return found[0] if len(found) == 1 else None


#: What a crash record's time axis can be [s]: a frontal pulse is over in some 100 ms and
#: records run from tens of ms before impact to a few hundred after (NHTSA's, -50 to 250
#: ms or so); none lasts 10 s, and none is over in 5 ms.
RECORD_DURATION = (5e-3, 10.0)


def _check_duration(path: Path, t: np.ndarray, unit_from: str, stated: float) -> None:
    """Refuse a time axis no crash record has, with the unit it was likely written in
    (``stated``: the factor to seconds of the unit the time was read in)."""
    if t.size < 2:
        return
    duration = float(t[-1] - t[0])
    shortest, longest = RECORD_DURATION
    if shortest <= duration <= longest:
        return
    likely, factor = ("ms", 1e-3) if duration > longest else ("s", 1e3)
    said = (f"{path}: the record lasts {duration:.4g} s (from {t[0]:.4g} s to {t[-1]:.4g} "
            f"s), and a crash record lasts between {shortest * 1e3:g} ms and {longest:g} s")
    if {"ms": 1e-3, "s": 1.0}[likely] == stated or not (
            shortest <= duration * factor <= longest):
        # Read in the unit the hint would name, or no crash record in that one either:
        # the record itself is too short or too long (a hint to state 's' for a file
        # whose header says 's' misled).
        stated_by = "the unit it states" if unit_from == "the header" else f"{unit_from}'s unit"
        raise PulseFileError(f"{said}; read in {stated_by} "
                             f"({'s' if stated == 1.0 else 'ms'}), it is no whole crash "
                             f"record: give the record from before the impact to after "
                             f"the pulse")
    fix = (f"--time-unit {likely}" if unit_from == "--time-unit" else
           f"a header such as 'time [{likely}]'")
    raise PulseFileError(f"{said}: the time is likely in {likely} ({duration * factor:.4g} s "
                         f"long then); say so with {fix}")


_DECIMAL_COMMA = re.compile(r"\s*[+-]?\d+,\d+(?:[eE][+-]?\d+)?\s*")


def _decimal_comma_hint(header: list[str] | None, rows: list[tuple[int, list[str]]],
                        delimiter: str) -> str:
    """A hint for a file written with decimal commas (``0,5`` for 0.5, as spreadsheets in
    many locales export), to add to a refusal; empty when nothing suggests that.

    With ``;`` or tabs between the fields, a field such as ``-2,5`` says so. With commas
    between them, the decimal commas split every number in two: the rows then have more
    fields than the header names.
    """
    fields = [f for _, row in rows[:20] for f in row]
    if header is not None:
        fields += header
    if delimiter != "," and any(_DECIMAL_COMMA.fullmatch(f) for f in fields):
        found = next(f for f in fields if _DECIMAL_COMMA.fullmatch(f)).strip()
    elif delimiter == "," and header is not None and any(
            len(row) > len(header) for _, row in rows[:20]):
        found = ""
    else:
        return ""
    shown = f" ({found!r})" if found else (
        f" (the header names {len(header or [])} columns, the rows have "
        f"{max(len(row) for _, row in rows[:20])} fields)")
    return (f"; the file seems to use decimal commas{shown}: write numbers with a decimal "
            f"point (0.5, not 0,5), e.g. export the CSV in an English locale")


def _fields(path: Path, number: int, line: str, delimiter: str) -> list[str]:
    """The fields of line ``number``; a line the csv module refuses (a field over its
    limit of ``csv.field_size_limit()`` characters) is refused naming the file and line."""
    try:
        return next(csv.reader(io.StringIO(line), delimiter=delimiter))
    except csv.Error as error:
        what = (f"a field is longer than {csv.field_size_limit()} characters, the most the "
                f"CSV reader takes; a pulse's fields are numbers and column titles"
                if "field limit" in str(error) else f"not CSV ({error})")
        raise PulseFileError(f"{path} line {number}: {what}") from None


def read_csv_pulse(path: str | Path, *, time_unit: str | None = None,
                   accel_unit: str | None = None, time_column: str | int = 0,
                   accel_column: str | int | None = None) -> Pulse:
    """Read a CSV pulse; see the module's notes for the format. ``accel_column`` None: the
    column the header names as the acceleration (``ACCELERATION_NAMES``), else the second."""
    path = Path(path)
    text = read_text(path)
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise PulseFileError(f"{path}: no data (the file is empty or only comments)")
    first = lines[0][1]
    delimiter = max((",", ";", "\t"), key=first.count)
    rows = [(n, _fields(path, n, line, delimiter)) for n, line in lines]
    header: list[str] | None = None
    try:
        [finite_number(c) for c in rows[0][1][:2]]
    except ValueError:
        header = [c.strip() for c in rows[0][1]]
        rows = rows[1:]
    if not rows:
        raise PulseFileError(f"{path}: a header but no data rows")

    def index(column: str | int, what: str) -> int:
        if isinstance(column, int):
            return column
        if header is None or column not in header:
            raise PulseFileError(f"{path}: no {what} column named {column!r}"
                                 + (f"; the header has {header}" if header else
                                    " (the file has no header)"))
        return header.index(column)

    choice_note = ""
    if accel_column is None:
        by_name = _acceleration_column(header) if header else None
        accel_column = 1 if by_name is None else by_name
        if header and by_name is not None and by_name != 1:
            choice_note = (f"{path.name}: took column {by_name} ({header[by_name]!r}) as the "
                           f"acceleration, by its name; --accel-column chooses another")
    ti, ai = index(time_column, "time"), index(accel_column, "acceleration")
    need = max(ti, ai) + 1
    hint = _decimal_comma_hint(header, rows, delimiter)
    times, accels = [], []
    for n, row in rows:
        if len(row) < need:
            raise PulseFileError(f"{path} line {n}: {len(row)} field(s), expected at "
                                 f"least {need} (a truncated or malformed row?){hint}")
        try:
            times.append(finite_number(row[ti]))
            accels.append(finite_number(row[ai]))
        except ValueError:
            raise PulseFileError(f"{path} line {n}: {row[ti]!r}, {row[ai]!r} are not two "
                                 f"finite numbers (time, acceleration){hint}") from None
    units, names = {}, {}
    for what, given, column, table in (("time", time_unit, ti, TIME_UNITS),
                                       ("acceleration", accel_unit, ai, ACCELERATION_UNITS)):
        title = header[column] if header else ""
        stated = _unit_from_header(title) if header else None
        if given and stated and unit_factor(given, table, what, str(path)) != unit_factor(
                stated, table, what, str(path)):
            raise PulseFileError(
                f"{path}: the header states the {what} in {stated!r} ({title!r}), "
                f"but the option says {given!r}; the option is for files whose header "
                f"does not say: leave it out, or correct the header")
        name = given or stated
        if name is None:
            raise PulseFileError(
                f"{path}: the {what} unit is not stated. Give it as an option "
                f"(--time-unit s|ms, --accel-unit g|m/s2) or in the header, e.g. "
                f"'time [ms]' and 'acceleration [g]'")
        units[what], names[what] = unit_factor(name, table, what, str(path)), name
    with np.errstate(over="ignore"):  # an overflow is refused below, naming the line
        t = np.asarray(times) * units["time"]
        a = np.asarray(accels) * units["acceleration"]
    def line(i: int) -> str:
        return f"{path} line {rows[i][0]}"

    check_in_si(t, "time", names["time"], line, lambda i: rows[i][1][ti].strip())
    check_in_si(a, "acceleration", names["acceleration"], line,
                lambda i: rows[i][1][ai].strip(), ACCELERATION_LIMIT)
    _check_duration(path, t, "--time-unit" if time_unit else "the header", units["time"])
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise PulseFileError(f"{path} line {rows[bad][0]}: time {times[bad]!r} does not "
                             f"increase on the row before it{hint}")
    return Pulse(t, a, str(path),
                 channel=header[ai] if header else f"column {ai}", choice_note=choice_note,
                 info={"columns": ", ".join(header)} if header and len(header) > 2 else {})
