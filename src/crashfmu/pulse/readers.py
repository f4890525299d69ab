"""Reading measured pulses: CSV files, ISO-MME (ISO/TS 13499) tests and NHTSA tests.

Every problem with a file is a ``PulseFileError`` (a ValueError) that names the file and,
where there is one, the line: nothing is read partially or silently.

Every reader returns the whole record, samples before time zero included: crash records
start before impact (NHTSA's at -50 ms), and those samples are good lead-in for a filter and
show the sensor's offset. Time zero is t = 0 of the record's own time axis.

CSV: a time column and an acceleration column (the first two, or chosen by name or
index), separated by commas, semicolons or tabs; ``#`` starts a comment line. Numbers have
a decimal point; a file with decimal commas is refused with a hint saying so. Units come
from the options, or from the header ("time [ms]", "accel (g)", or a suffix: "t_s",
"t_ms", "accel_g", "accel_mps2"); if neither says, the file is refused rather than
guessed.

ISO-MME: the test's ``<test>.mme`` file and, in its ``Channel`` folder, one file per
channel (``<test>.001``, ...). Every header line of both is ``Name : value``. A channel
file's header gives at least ``Number of samples``, ``Sampling interval`` [s],
``Time of first sample`` [s] and ``Unit``, and its samples follow one per line. Channels
are told apart by their 16-character codes (``channel_codes``); the filter class letter
says whether the data is already filtered. The test file may state the impact speed
(``Velocity test object 1``, m/s) and the mass (``Mass test object 1``, kg).

NHTSA: a test's ``vNNNNN.EV5`` file and one file per channel beside it (``vNNNNN.001``,
..., tab-separated time [s] and value, no header). The EV5 file has sections that start
with a line ``--- NAME ---``, one row per line, fields separated by ``|`` and counted from
1 (``EV5_FIELDS``). Its INSTRUMENTATION section has one row per channel: vehicle number,
curve number, sensor type, location, attachment, axis, x units, y units, and further
fields, the last of them the channel's description. The TEST row gives the closing speed,
the row of the channel's vehicle in VEHICLE its speed, test weight and static crush
profile. NHTSA's vehicle axes are fixed to the vehicle with x forward, as ours, so a
frontal pulse is negative as read. ``channel="93+94"`` reads the mean of two curves.

A ``.zip`` archive of either test, as NHTSA hands them out, is read as it is: it is
unpacked into a temporary folder, read, and the folder removed. ``nhtsa:10146`` names
NHTSA test 10146, downloaded once into a cache (``crashfmu.pulse.fetch``).
"""

from __future__ import annotations

import csv
import io
import re
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..closed_form import G_STANDARD
from ..errors import InputError
from ..units import KMH
from .channel_codes import ChannelCode, ChannelCodeError, parse_channel_code
from .zipped import archive_problems, extract_checked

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

TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "msec": 1e-3}
ACCELERATION_UNITS = {"m/s2": 1.0, "m/s^2": 1.0, "m/s**2": 1.0, "m/s²": 1.0, "mps2": 1.0,
                      "g": G_STANDARD}


class PulseFileError(InputError):
    """A file that cannot be read as a pulse; the message names the file and line."""


@dataclass
class Pulse:
    """A measured acceleration pulse in SI units: time [s], acceleration [m/s^2].

    The ``*_source`` strings say where a number came from, for the user to check.
    """

    time: np.ndarray
    acceleration: np.ndarray
    source: str
    channel: str = ""
    v0: float | None = None        #: impact speed [m/s], when the file states it
    v0_source: str = ""
    mass: float | None = None      #: test mass [kg], when the file states it
    mass_source: str = ""
    static_crush: float | None = None  #: measured after the test [m]: mean of the profile
    static_crush_source: str = ""
    crush_profile: tuple[float, ...] = ()  #: static crush at points across the front
                                           #: [m] (NHTSA's DPD1-DPD6)
    cfc: int | None = None         #: CFC the data already carries, if stated
    filtered: bool | None = None   #: whether the file says it is filtered; None: not said
    filter_note: str = "not stated by the file"
    choice_note: str = ""          #: how the channel was chosen, when it was not named
    info: dict[str, str] = field(default_factory=dict)


def _text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except OSError as error:
        raise PulseFileError(f"{path}: cannot be read ({error.strerror})") from None
    nul = data.find(b"\x00")
    if nul >= 0:
        raise PulseFileError(f"{path} is not a text file (it holds NUL bytes, from byte "
                             f"{nul}): a pulse must be CSV, ISO-MME or NHTSA text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:
            return data.decode("latin-1")
        except UnicodeDecodeError as error:  # pragma: no cover - latin-1 decodes anything
            raise PulseFileError(f"{path} is not a text file ({error})") from None


def _unit(name: str, table: dict[str, float], what: str, where: str) -> float:
    key = name.strip().lower().replace(" ", "")
    if key not in table:
        raise PulseFileError(f"{where}: {what} unit {name!r} is not known; use one of "
                             f"{', '.join(sorted(k for k in table if '*' not in k))}")
    return table[key]


#: A unit in a column's title: in brackets or parentheses ("time [ms]", "a (m/s2)"), or as
#: a suffix after an underscore, as exports write them ("t_s", "accel_g", "accel_mps2").
_HEADER_UNIT = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]\s*$"
                          r"|_((?i:ms|s|g|mps2|m/s2|m/s\^2))$")


def _unit_from_header(column: str) -> str | None:
    match = _HEADER_UNIT.search(column.strip())
    if match is None:
        return None
    return match.group(1) or match.group(2)


def _number(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise ValueError(text)
    return value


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


def _check_duration(path: Path, t: np.ndarray, unit_from: str) -> None:
    """Refuse a time axis no crash record has, with the unit it was likely written in."""
    if t.size < 2:
        return
    duration = float(t[-1] - t[0])
    shortest, longest = RECORD_DURATION
    if shortest <= duration <= longest:
        return
    likely, factor = ("ms", 1e-3) if duration > longest else ("s", 1e3)
    fix = (f"--time-unit {likely}" if unit_from == "--time-unit" else
           f"a header such as 'time [{likely}]'")
    raise PulseFileError(
        f"{path}: the record lasts {duration:.4g} s (from {t[0]:.4g} s to {t[-1]:.4g} s), "
        f"and a crash record lasts between {shortest * 1e3:g} ms and {longest:g} s: the time "
        f"is likely in {likely} ({duration * factor:.4g} s long then); say so with {fix}")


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


def read_csv_pulse(path: str | Path, *, time_unit: str | None = None,
                   accel_unit: str | None = None, time_column: str | int = 0,
                   accel_column: str | int | None = None) -> Pulse:
    """Read a CSV pulse; see the module's notes for the format. ``accel_column`` None: the
    column the header names as the acceleration (``ACCELERATION_NAMES``), else the second."""
    path = Path(path)
    text = _text(path)
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise PulseFileError(f"{path}: no data (the file is empty or only comments)")
    first = lines[0][1]
    delimiter = max((",", ";", "\t"), key=first.count)
    rows = [(n, next(csv.reader(io.StringIO(line), delimiter=delimiter))) for n, line in lines]
    header: list[str] | None = None
    try:
        [_number(c) for c in rows[0][1][:2]]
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
            times.append(_number(row[ti]))
            accels.append(_number(row[ai]))
        except ValueError:
            raise PulseFileError(f"{path} line {n}: {row[ti]!r}, {row[ai]!r} are not two "
                                 f"finite numbers (time, acceleration){hint}") from None
    units = {}
    for what, given, column, table in (("time", time_unit, ti, TIME_UNITS),
                                       ("acceleration", accel_unit, ai, ACCELERATION_UNITS)):
        title = header[column] if header else ""
        stated = _unit_from_header(title) if header else None
        if given and stated and _unit(given, table, what, str(path)) != _unit(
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
        units[what] = _unit(name, table, what, str(path))
    t = np.asarray(times) * units["time"]
    _check_duration(path, t, "--time-unit" if time_unit else "the header")
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise PulseFileError(f"{path} line {rows[bad][0]}: time {times[bad]!r} does not "
                             f"increase on the row before it{hint}")
    return Pulse(t, np.asarray(accels) * units["acceleration"], str(path),
                 channel=header[ai] if header else f"column {ai}", choice_note=choice_note,
                 info={"columns": ", ".join(header)} if header and len(header) > 2 else {})


def _header(path: Path, lines: list[str], stop_at_data: bool) -> tuple[dict[str, str], int]:
    """``Name : value`` lines into a dict; with ``stop_at_data``, up to the first number."""
    info: dict[str, str] = {}
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        if stop_at_data:
            try:
                _number(line.strip())
                return info, i
            except ValueError:
                pass
        if ":" not in line:
            raise PulseFileError(f"{path} line {i + 1}: {line.strip()[:60]!r} is neither a "
                                 f"'Name : value' header line nor a sample value")
        name, value = line.split(":", 1)
        info[name.strip()] = value.strip()
    return info, len(lines)


def _channel_code(info: dict[str, str]) -> str:
    for key in ("Channel code", "Name of the channel"):
        if info.get(key) and info[key].upper() != "NOVALUE":
            return info[key].split("/")[0].strip()
    return ""


def _parsed(code: str) -> ChannelCode | None:
    try:
        return parse_channel_code(code)
    except ChannelCodeError:
        return None


def _read_channel(path: Path) -> tuple[dict[str, str], np.ndarray, np.ndarray]:
    lines = _text(path).splitlines()
    info, start = _header(path, lines, stop_at_data=True)
    missing = [k for k in ("Number of samples", "Sampling interval", "Time of first sample",
                           "Unit") if k not in info]
    if missing:
        raise PulseFileError(f"{path}: the channel header lacks {', '.join(missing)} "
                             f"(ISO-MME channel files state them before the samples)")
    try:
        count = int(info["Number of samples"])
        dt = _number(info["Sampling interval"])
        t0 = _number(info["Time of first sample"])
    except ValueError:
        raise PulseFileError(f"{path}: Number of samples, Sampling interval and Time of "
                             f"first sample must be numbers") from None
    values = []
    for i in range(start, len(lines)):
        text = lines[i].strip()
        if not text:
            continue
        try:
            values.append(_number(text))
        except ValueError:
            raise PulseFileError(f"{path} line {i + 1}: {text[:40]!r} is not a finite "
                                 f"sample value") from None
    if len(values) != count:
        raise PulseFileError(f"{path}: the header announces {count} samples but the file "
                             f"holds {len(values)} (line {len(lines)} is the last): "
                             f"truncated or padded")
    if not dt > 0:
        raise PulseFileError(f"{path}: Sampling interval {dt!r} s must be > 0")
    return info, t0 + dt * np.arange(count), np.asarray(values)


def _choose_vehicle_channel(codes: dict[Path, str]) -> tuple[Path | None, str]:
    """The vehicle's longitudinal acceleration among ISO-MME channels, and how it was
    chosen: at the CG (fine location CG) first, then any other vehicle location."""
    parsed = {f: _parsed(c) for f, c in codes.items()}
    candidates = [(f, p) for f, p in parsed.items()
                  if p is not None and p.is_vehicle_longitudinal_acceleration()]
    if not candidates:
        return None, ""
    at_cg = [(f, p) for f, p in candidates if p.fine_location_1 == "CG"]
    chosen, code = (at_cg or candidates)[0]
    where = "at the CG" if at_cg else "not at the CG (no CG channel in the test)"
    others = len(candidates) - 1
    note = (f"chose {code.code} ({chosen.name}), the vehicle's longitudinal acceleration "
            f"{where}" + (f"; {others} other candidate(s), name one with --channel"
                          if others else ""))
    return chosen, note


def _listing(codes: dict[Path, str], most: int = 12, *, all_of_them: bool = False) -> str:
    """The channels to choose from, for a message: the vehicle accelerations when there
    are any (a test can have hundreds of channels), else the first ``most``; with
    ``all_of_them``, the first ``most`` of ``codes`` whatever they are."""
    def vehicle_acceleration(code: str) -> bool:
        parsed = _parsed(code)
        return parsed is not None and parsed.position == "0" and parsed.dimension == "AC"

    shown = {} if all_of_them else {f: c for f, c in codes.items() if vehicle_acceleration(c)}
    what = "they are" if all_of_them else \
        "its vehicle accelerations are" if shown else "the test has"
    shown = shown or codes
    items = [f"{f.name}: {c or '(no code)'}" for f, c in list(shown.items())[:most]]
    more = len(shown) - len(items)
    return f"{what} " + ", ".join(items) + (f" and {more} more" if more > 0 else "") + \
        " (choose one with --channel)"


def _stated(info: dict[str, str], key: str, unit: str, path: Path) -> tuple[float | None, str]:
    text = info.get(key, "").strip()
    if not text or text.upper() == "NOVALUE":
        return None, ""
    try:
        return _number(text), f"{key} ({text} {unit}) in {path.name}"
    except ValueError:
        raise PulseFileError(f"{path}: {key} {text!r} is not a number [{unit}]") from None


def read_mme_pulse(path: str | Path, *, channel: str | None = None) -> Pulse:
    """Read the vehicle acceleration (or ``channel``) of an ISO-MME test.

    ``path`` is the test's ``.mme`` file or the folder holding it.
    """
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob("*.mme")) + sorted(path.glob("*.MME"))
        if not found:
            raise PulseFileError(f"{path}: no .mme file (ISO-MME) or .EV5 file (NHTSA) in "
                                 f"this folder")
        path = found[0]
    info, _ = _header(path, _text(path).splitlines(), stop_at_data=False)
    folder = next((p for p in path.parent.iterdir() if p.is_dir()
                   and p.name.lower() == "channel"), None)
    if folder is None:
        raise PulseFileError(f"{path}: no Channel folder beside it (ISO-MME keeps the "
                             f"channel files in <test>/Channel/)")
    files = sorted(p for p in folder.iterdir()
                   if p.suffix[1:].isdigit() and p.stem.lower() == path.stem.lower())
    if not files:
        raise PulseFileError(f"{folder}: no channel files {path.stem}.001, .002, ...")
    codes = {}
    for file in files:
        head, _ = _header(file, _text(file).splitlines()[:60], stop_at_data=True)
        codes[file] = _channel_code(head)
    note = ""
    if channel is not None:
        named = [f for f, c in codes.items() if channel.upper() in c.upper()]
        exact = [f for f in named if codes[f].upper() == channel.upper()]
        if len(named) > 1 and not exact:  # never one of several picked silently
            raise PulseFileError(
                f"{path}: channel {channel!r} is in {len(named)} channel codes: "
                f"{_listing({f: codes[f] for f in named}, all_of_them=True)}; give more of "
                f"the code to name one")
        chosen: Path | None = (exact or named)[0] if named else None
    else:
        chosen, note = _choose_vehicle_channel(codes)
    if chosen is None:
        wanted = f"channel {channel!r}" if channel else \
            "a vehicle longitudinal acceleration channel (code ..VEHC......AC X or 1 .)"
        raise PulseFileError(f"{path}: {wanted} not found; {_listing(codes)}")
    head, t, values = _read_channel(chosen)
    factor = _unit(head["Unit"], ACCELERATION_UNITS, "acceleration", str(chosen))
    v0, v0_source = _stated(info, "Velocity test object 1", "m/s", path)
    mass, mass_source = _stated(info, "Mass test object 1", "kg", path)
    code = _parsed(codes[chosen])
    if code is None:
        filtered, cfc = None, None
        filter_note = (f"not stated: its code {codes[chosen]!r} is not a 16-character "
                       f"ISO/TS 13499 code, so its filter class cannot be read")
    else:
        filtered, cfc = code.filtered, code.cfc
        filter_note = f"{code.filter_description} (filter class {code.filter_class!r} " \
                      f"of {code.code})"
        if not code.j211_sign:
            note = (note + "; " if note else "") + (
                f"its direction {code.direction!r} means {code.axis} with a sign "
                f"convention other than SAE J211's: check the sign (--flip-sign)")
    return Pulse(t, values * factor, str(chosen), channel=codes[chosen], v0=v0,
                 v0_source=v0_source, mass=mass, mass_source=mass_source, cfc=cfc,
                 filtered=filtered, filter_note=filter_note, choice_note=note,
                 info={**info, **{f"channel: {k}": v for k, v in head.items()}})


#: NHTSA y units for acceleration, as written in EV5 files, to m/s^2.
_NHTSA_ACCELERATION_UNITS = {"G": G_STANDARD, "G'S": G_STANDARD, "GS": G_STANDARD,
                             "M/S2": 1.0, "M/S**2": 1.0, "M/SEC2": 1.0, "M/SEC**2": 1.0}


@dataclass(frozen=True)
class _NhtsaChannel:
    vehicle: str
    curve: int
    sensor: str
    location: str
    axis: str
    units: str
    description: str
    line: int
    fields: tuple[str, ...] = ()  #: the whole INSTRUMENTATION row, fields from 1

    def label(self) -> str:
        return (f"curve {self.curve}: {self.description or '(no description)'} "
                f"[{self.sensor} {self.location} {self.axis}, {self.units}]")


def _nhtsa_sections(path: Path, lines: list[str]) -> dict[str, list[tuple[int, str]]]:
    sections: dict[str, list[tuple[int, str]]] = {}
    current: str | None = None
    for number, line in enumerate(lines, start=1):
        match = re.fullmatch(r"\s*-{2,}\s*([A-Z ]+?)\s*-{2,}\s*", line)
        if match:
            current = match.group(1)
            sections.setdefault(current, [])
        elif current is not None and line.strip():
            sections[current].append((number, line))
    if "INSTRUMENTATION" not in sections:
        raise PulseFileError(f"{path}: no '--- INSTRUMENTATION ---' section; an NHTSA "
                             f"EV5 file lists its channels there")
    if "END" not in sections:
        raise PulseFileError(f"{path}: the file ends at line {len(lines)} without its "
                             f"'----- END -----' line, which closes every NHTSA EV5 file "
                             f"after its last section: it is cut short (inside a row, it "
                             f"may be); download or copy it again")
    return sections


def _nhtsa_channels(path: Path, rows: list[tuple[int, str]]) -> list[_NhtsaChannel]:
    channels = []
    for number, line in rows:
        fields = [f.strip() for f in line.split("|")]
        if len(fields) < 8:
            raise PulseFileError(f"{path} line {number}: {len(fields)} field(s) where an "
                                 f"INSTRUMENTATION row has at least 8 (vehicle, curve, "
                                 f"sensor, location, attachment, axis, x units, y units)")
        try:
            curve = int(fields[1])
        except ValueError:
            raise PulseFileError(f"{path} line {number}: curve number {fields[1]!r} is "
                                 f"not a whole number") from None
        description = next((f for f in reversed(fields[8:]) if f), "")
        channels.append(_NhtsaChannel(fields[0], curve, fields[2].upper(),
                                      fields[3].upper(), fields[5].upper(),
                                      fields[7].upper(), description, number,
                                      tuple(fields)))
    return channels


def _choose_nhtsa_channel(channels: list[_NhtsaChannel]) -> tuple[_NhtsaChannel | None, str]:
    """Vehicle 1's longitudinal acceleration: at the CG first, then a rear seat
    crossmember (where NCAP tests carry their vehicle accelerometers)."""
    def is_x_acceleration(c: _NhtsaChannel) -> bool:
        # An occupant's sensors carry its seat position (01, 02, ...) as their location,
        # a vehicle's do not (NA): a dummy's head X is no vehicle pulse.
        return (c.vehicle in ("1", "01") and c.sensor.startswith("AC")
                and c.axis.startswith("X") and not c.location.isdigit())

    accelerometers = [c for c in channels if is_x_acceleration(c)]
    at_cg = [c for c in accelerometers if c.location.startswith("CG") or re.search(
        r"\bCG\b|CENTER OF GRAVITY", c.description.upper())]
    crossmember = [c for c in accelerometers
                   if "REAR SEAT CROSSMEMBER" in c.description.upper()]
    for found, where in ((at_cg, "at the CG"),
                         (crossmember, "at a rear seat crossmember (no CG channel)")):
        if found:
            others = len(accelerometers) - 1
            return found[0], (f"chose {found[0].label()}, the vehicle's X acceleration "
                              f"{where}" + (f"; {others} other X accelerometer(s), name "
                                            f"one with --channel CURVE" if others else ""))
    return None, ""


def _nhtsa_listing(channels: list[_NhtsaChannel], most: int = 12) -> str:
    """The curves to choose from, for a message: the vehicles' accelerometers when there
    are any (a real test has hundreds of curves), else the first ``most``."""
    vehicle = [c for c in channels
               if c.sensor.startswith("AC") and not c.location.isdigit() and c.vehicle != "0"]
    shown = vehicle or channels
    items = "; ".join(c.label() for c in shown[:most])
    more = len(shown) - min(len(shown), most)
    what = "its vehicle accelerometers are" if vehicle else "the test has"
    return f"{what} {items}" + (f"; and {more} more" if more else "") + \
        f" ({len(channels)} curve{'s' if len(channels) != 1 else ''} in all)"


def _read_nhtsa_channel(path: Path) -> tuple[np.ndarray, np.ndarray]:
    times, values = [], []
    for number, line in enumerate(_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.split()
        try:
            if len(fields) != 2:
                raise ValueError
            times.append(_number(fields[0]))
            values.append(_number(fields[1]))
        except ValueError:
            raise PulseFileError(f"{path} line {number}: {line.strip()[:60]!r} is not a "
                                 f"time [s] and a value, separated by a tab") from None
    if len(times) < 3:
        raise PulseFileError(f"{path}: {len(times)} sample(s); a pulse needs at least 3")
    t = np.asarray(times)
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise PulseFileError(f"{path}: time {times[bad]!r} s (sample {bad + 1}) does not "
                             f"increase on the sample before it")
    return t, np.asarray(values)


@dataclass(frozen=True)
class Ev5Field:
    """A field of an EV5 row: its section, its number counted from 1, NHTSA's name for it
    (Test Reference Guide, Volume I, Version 5) and its unit."""

    section: str
    number: int
    name: str
    unit: str
    meaning: str

    def where(self) -> str:
        return f"{self.section} field {self.number}"


#: The fields crashfmu reads from an EV5 file's TEST row and its vehicle's VEHICLE row,
#: checked on NHTSA test 10146 (whose closing speed, weight and crush profile its data
#: folder's README states).
EV5_FIELDS = {
    "title": Ev5Field("TEST", 2, "TITLE", "", "the test's title"),
    "closing_speed": Ev5Field("TEST", 15, "CLSSPD", "km/h", "closing speed"),
    "test_weight": Ev5Field("VEHICLE", 11, "VEHTWT", "kg", "test weight of the vehicle"),
    "vehicle_speed": Ev5Field("VEHICLE", 42, "VEHSPD", "km/h", "speed of the vehicle"),
    **{f"dpd{i}": Ev5Field("VEHICLE", 47 + i, f"DPD{i}", "mm",
                           f"static crush at point {i} of 6 across the front")
       for i in range(1, 7)},
    # A channel's time axis, which its samples are checked against. On 10146: -500, 2999
    # and 100, for 3500 samples from -50 ms to 299.9 ms at 0.1 ms: the interval is in us.
    "first_point": Ev5Field("INSTRUMENTATION", 15, "NFP", "",
                            "number of the first sample (at NFP x DELT)"),
    "last_point": Ev5Field("INSTRUMENTATION", 16, "NLP", "",
                           "number of the last sample (at NLP x DELT)"),
    "interval": Ev5Field("INSTRUMENTATION", 17, "DELT", "us", "sampling interval"),
}


@dataclass
class _Ev5Metadata:
    title: str = ""
    v0: float | None = None
    v0_source: str = ""
    mass: float | None = None
    mass_source: str = ""
    static_crush: float | None = None
    static_crush_source: str = ""
    profile: tuple[float, ...] = ()
    notes: dict[str, str] = field(default_factory=dict)


def _ev5_value(path: Path, row: tuple[int, list[str]], key: str) -> tuple[float | None, str]:
    """A number of an EV5 row, and its text; None when the field is empty or the row
    ends before it. A field that holds something else than a number is refused."""
    spec = EV5_FIELDS[key]
    number, fields = row
    if len(fields) < spec.number or not fields[spec.number - 1]:
        return None, ""
    text = fields[spec.number - 1]
    try:
        return _number(text), text
    except ValueError:
        raise PulseFileError(f"{path} line {number}: {spec.name} ({spec.where()}, "
                             f"{spec.meaning}) is {text!r}, not a number "
                             f"[{spec.unit}]") from None


def _nhtsa_metadata(path: Path, sections: dict[str, list[tuple[int, str]]],
                    vehicle: str) -> _Ev5Metadata:
    """Title, impact speed, test weight and static crush of ``vehicle``, with where each
    came from. The vehicle's own speed is v0; the closing speed stands in for it only in a
    test of one vehicle (against a barrier) whose row leaves the speed out."""
    meta = _Ev5Metadata()

    def rows(section: str) -> list[tuple[int, list[str]]]:
        return [(n, [f.strip() for f in line.split("|")]) for n, line in
                sections.get(section, [])]

    def source(key: str, text: str) -> str:
        spec = EV5_FIELDS[key]
        return f"{spec.name} ({spec.where()}: {text} {spec.unit}) in {path.name}"

    tests = rows("TEST")
    closing: float | None = None
    closing_text = ""
    if tests:
        fields = tests[0][1]
        if len(fields) >= EV5_FIELDS["title"].number:
            meta.title = fields[EV5_FIELDS["title"].number - 1]
        closing, closing_text = _ev5_value(path, tests[0], "closing_speed")
    vehicles = rows("VEHICLE")
    mine = next((r for r in vehicles if r[1][0].lstrip("0") == vehicle.lstrip("0")), None)
    if mine is None:
        meta.notes["EV5 vehicle"] = (f"no VEHICLE row for vehicle {vehicle!r} in "
                                     f"{path.name}: its speed, weight and crush not read")
        return meta
    speed, speed_text = _ev5_value(path, mine, "vehicle_speed")
    if speed is not None and speed > 0:
        meta.v0, meta.v0_source = speed * KMH, source("vehicle_speed", speed_text)
        if closing is not None and closing > 0 and abs(closing - speed) > 0.005 * speed:
            meta.v0_source += (f"; the closing speed (CLSSPD) is {closing_text} km/h, "
                               f"another object moved too")
    elif closing is not None and closing > 0 and len(vehicles) == 1:
        meta.v0 = closing * KMH
        meta.v0_source = (source("closing_speed", closing_text) + "; the vehicle's own "
                          "speed (VEHSPD) is not stated")
    weight, weight_text = _ev5_value(path, mine, "test_weight")
    if weight is not None and weight > 0:
        meta.mass, meta.mass_source = weight, source("test_weight", weight_text)
    profile = [_ev5_value(path, mine, f"dpd{i}") for i in range(1, 7)]
    values = [v for v, _ in profile]
    if all(v is not None for v in values) and any(v for v in values):
        meta.profile = tuple(float(v) * 1e-3 for v in values if v is not None)
        meta.static_crush = float(np.mean(meta.profile))
        first, last = EV5_FIELDS["dpd1"], EV5_FIELDS["dpd6"]
        meta.static_crush_source = (
            f"mean of DPD1-DPD6 ({first.section} fields {first.number}-{last.number}: "
            f"{', '.join(t for _, t in profile)} mm) in {path.name}")
    else:
        meta.notes["EV5 static crush"] = "DPD1-DPD6 not all stated (or all zero)"
    return meta


def describe_nhtsa_test(path: str | Path) -> str:
    """One line on an NHTSA test (its .EV5 file, or the .zip holding it): the title, the
    number of channels, and vehicle 1's speed, weight and static crush as stated."""
    path = Path(path)
    if path.suffix.lower() == ".zip":
        with zipfile.ZipFile(path) as archive:
            problems = archive_problems(archive)
            if problems:
                raise PulseFileError(f"{path}: not read: {problems[0]}")
            member = next(n for n in archive.namelist() if n.upper().endswith(".EV5"))
            ev5 = Path(member)
            text = archive.read(member).decode("latin-1")
        where = Path(f"{path}:{member}")
    else:
        ev5, text, where = path, _text(path), path
    sections = _nhtsa_sections(where, text.splitlines())
    channels = _nhtsa_channels(where, sections["INSTRUMENTATION"])
    meta = _nhtsa_metadata(Path(ev5.name), sections, "1")
    stated = [f"{meta.v0 / KMH:.2f} km/h" if meta.v0 else "speed not stated",
              f"{meta.mass:g} kg" if meta.mass else "weight not stated",
              f"static crush {meta.static_crush * 1e3:.1f} mm (mean of DPD1-DPD6)"
              if meta.static_crush else "static crush not stated"]
    return (f"{meta.title or '(no title)'}; {len(channels)} channels; vehicle 1: "
            + ", ".join(stated))


def _nhtsa_curves(path: Path, channel: str | int | None) -> list[int] | None:
    """The curve numbers ``--channel`` names: one (``93``), or two or more to average
    (``93+94``); None when it names none."""
    if channel is None:
        return None
    parts = str(channel).split("+")
    try:
        return [int(part) for part in parts]
    except ValueError:
        raise PulseFileError(f"{path}: --channel {channel!r}: an NHTSA channel is named by "
                             f"its curve number, e.g. --channel 93, or curves to average, "
                             f"e.g. --channel 93+94") from None


def read_nhtsa_pulse(path: str | Path, *, channel: str | int | None = None) -> Pulse:
    """Read the vehicle acceleration (or curve ``channel``) of an NHTSA test.

    ``path`` is the test's ``.EV5`` file or the folder holding it. ``channel`` is a curve
    number, or curves joined by ``+`` (``"93+94"``) for their mean, sample by sample; they
    must share their time axis. The impact speed, the test mass and the static crush come
    from the EV5's TEST and VEHICLE rows (``EV5_FIELDS``), when it states them.
    """
    path = Path(path)
    if path.is_dir():
        found = sorted(p for p in path.iterdir() if p.suffix.upper() == ".EV5")
        if not found:
            raise PulseFileError(f"{path}: no .EV5 file in this folder")
        path = found[0]
    sections = _nhtsa_sections(path, _text(path).splitlines())
    channels = _nhtsa_channels(path, sections["INSTRUMENTATION"])
    note = ""
    curves = _nhtsa_curves(path, channel)
    if curves is not None:
        chosen = [next((c for c in channels if c.curve == curve), None) for curve in curves]
        if len(set(curves)) != len(curves):
            raise PulseFileError(f"{path}: --channel {channel!r} names a curve twice")
    else:
        first, note = _choose_nhtsa_channel(channels)
        chosen = [first]
    if any(c is None for c in chosen):
        listing = _nhtsa_listing(channels)
        wanted = ("a vehicle X acceleration (at the CG or a rear seat crossmember)"
                  if curves is None else
                  f"curve {next(n for n, c in zip(curves, chosen, strict=True) if c is None)}")
        raise PulseFileError(f"{path}: {wanted} not found; {listing}")
    picked = [c for c in chosen if c is not None]
    vehicles = {c.vehicle for c in picked}
    if len(vehicles) > 1:
        raise PulseFileError(f"{path}: curves {channel} belong to different vehicles "
                             f"({', '.join(sorted(vehicles))}); average one vehicle's")
    records = [_nhtsa_samples(path, c) for c in picked]
    t, values = records[0]
    for other, (t_other, values_other) in zip(picked[1:], records[1:], strict=True):
        if not np.array_equal(t, t_other):
            raise PulseFileError(
                f"{path}: curves {picked[0].curve} and {other.curve} are sampled at "
                f"different times ({t.size} samples from {t[0]:g} s, {t_other.size} from "
                f"{t_other[0]:g} s); only curves on one time axis can be averaged")
        values = values + values_other
    values = values / len(records)
    meta = _nhtsa_metadata(path, sections, picked[0].vehicle)
    files = [path.with_suffix(f".{c.curve:03d}") for c in picked]
    label = (f"curve {picked[0].curve}: {picked[0].description}" if len(picked) == 1 else
             "mean of " + " and ".join(f"curve {c.curve} ({c.description})" for c in picked))
    return Pulse(t, values, " + ".join(str(f) for f in files), channel=label,
                 v0=meta.v0, v0_source=meta.v0_source, mass=meta.mass,
                 mass_source=meta.mass_source, static_crush=meta.static_crush,
                 static_crush_source=meta.static_crush_source, crush_profile=meta.profile,
                 filter_note="not stated by the EV5 file", choice_note=note,
                 info={"EV5": str(path), "Title": meta.title,
                       "sensor": picked[0].sensor, "location": picked[0].location,
                       "axis": picked[0].axis, **meta.notes})


def _nhtsa_samples(path: Path, chosen: _NhtsaChannel) -> tuple[np.ndarray, np.ndarray]:
    """The samples of one curve [s, m/s^2], its unit checked and converted."""
    units = chosen.units.replace(" ", "")
    if units not in _NHTSA_ACCELERATION_UNITS:
        raise PulseFileError(f"{path} line {chosen.line}: curve {chosen.curve} is in "
                             f"{chosen.units!r}, not an acceleration unit (G, G'S, M/S2)")
    data = path.with_suffix(f".{chosen.curve:03d}")
    if not data.exists():
        raise PulseFileError(f"{data}: no such file; {path.name} lists curve "
                             f"{chosen.curve}, whose samples NHTSA ships in {data.name}")
    t, values = _read_nhtsa_channel(data)
    _check_against_row(path, chosen, data, t)
    return t, values * _NHTSA_ACCELERATION_UNITS[units]


def _check_against_row(path: Path, chosen: _NhtsaChannel, data: Path, t: np.ndarray) -> None:
    """Refuse a channel file whose samples are not those its INSTRUMENTATION row states:
    NLP - NFP + 1 of them, from NFP x DELT to NLP x DELT (a cut or padded file, a file of
    another test), as the ISO-MME reader holds a channel to its header."""
    first, last, step = (EV5_FIELDS[k] for k in ("first_point", "last_point", "interval"))
    fields = chosen.fields
    where = f"{path} line {chosen.line}"
    if len(fields) < step.number:
        raise PulseFileError(
            f"{where}: curve {chosen.curve}'s INSTRUMENTATION row ends at field "
            f"{len(fields)}, before {first.name}, {last.name} and {step.name} (fields "
            f"{first.number}-{step.number}), against which its samples are checked: the "
            f"row is damaged")
    try:
        n_first, n_last = (int(fields[f.number - 1]) for f in (first, last))
        dt = _number(fields[step.number - 1]) * 1e-6
    except ValueError:
        raise PulseFileError(
            f"{where}: curve {chosen.curve}'s {first.name}, {last.name} and {step.name} "
            f"(fields {first.number}-{step.number}) are "
            f"{', '.join(repr(fields[f.number - 1]) for f in (first, last, step))}, not "
            f"whole numbers and an interval [{step.unit}]") from None
    count = n_last - n_first + 1
    stated = (f"{first.name} {n_first}, {last.name} {n_last}, {step.name} "
              f"{fields[step.number - 1]} {step.unit}: {count} samples from "
              f"{n_first * dt * 1e3:g} ms to {n_last * dt * 1e3:g} ms")
    if not dt > 0 or count < 1:
        raise PulseFileError(f"{where}: curve {chosen.curve}'s row states {stated}, which "
                             f"is no time axis")
    if t.size != count:
        raise PulseFileError(f"{data}: {t.size} samples, from {t[0] * 1e3:g} ms to "
                             f"{t[-1] * 1e3:g} ms, where {path.name} states {stated} "
                             f"(line {chosen.line}): the file is cut short or padded")
    # Half an interval: the times are written to a few decimals (NHTSA's six, 1 us).
    steps = np.diff(t)
    if (abs(t[0] - n_first * dt) > 0.5 * dt or abs(t[-1] - n_last * dt) > 0.5 * dt
            or np.any(np.abs(steps - dt) > 0.5 * dt)):
        bad = int(np.argmax(np.abs(steps - dt)))
        raise PulseFileError(f"{data}: samples from {t[0] * 1e3:g} ms to {t[-1] * 1e3:g} "
                             f"ms (one step of {steps[bad] * 1e3:g} ms after sample "
                             f"{bad + 1}), where {path.name} states {stated} (line "
                             f"{chosen.line})")


def read_pulse(path: str | Path, *, time_unit: str | None = None,
               accel_unit: str | None = None, channel: str | None = None,
               time_column: str | int = 0, accel_column: str | int | None = None) -> Pulse:
    """Read a pulse file: NHTSA for an .EV5 file or a folder holding one, ISO-MME for a
    .mme file or a folder holding one, CSV otherwise; a .zip of either test; and
    ``nhtsa:NUMBER``, NHTSA's test of that number, downloaded once into the cache.

    ``time_column`` and ``accel_column`` pick CSV columns by header name or 0-based index
    (``accel_column`` None: see ``read_csv_pulse``).
    """
    if str(path).lower().startswith(NHTSA_SCHEME):
        from .fetch import fetch_nhtsa_test, nhtsa_test_number

        path = fetch_nhtsa_test(nhtsa_test_number(str(path)[len(NHTSA_SCHEME):])).path
    path = Path(path)
    if not path.exists():
        raise PulseFileError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".zip":
        return _read_archive(path, channel)
    if path.is_dir():
        if any(p.suffix.upper() == ".EV5" for p in path.iterdir()):
            return read_nhtsa_pulse(path, channel=channel)
        return read_mme_pulse(path, channel=channel)
    if path.suffix.upper() == ".EV5":
        return read_nhtsa_pulse(path, channel=channel)
    if path.suffix.lower() == ".mme":
        return read_mme_pulse(path, channel=channel)
    return read_csv_pulse(path, time_unit=time_unit, accel_unit=accel_unit,
                          time_column=time_column, accel_column=accel_column)


#: ``nhtsa:10146`` names NHTSA's test 10146 wherever a pulse file is asked for.
NHTSA_SCHEME = "nhtsa:"

def _read_archive(path: Path, channel: str | None) -> Pulse:
    """An ISO-MME or NHTSA test in a zip archive (the form NHTSA hands them out in).

    The archive is checked whole first (``zipped.archive_problems``: member names, kinds
    and sizes); then its files are unpacked into a temporary folder, and only the paths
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
                    pulse = read_pulse(inner, channel=channel)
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
