"""Reading a pulse from an NHTSA test.

A test's ``vNNNNN.EV5`` file and one file per channel beside it (``vNNNNN.001``, ...,
tab-separated time [s] and value, no header). The EV5 file has sections that start with a
line ``--- NAME ---``, one row per line, fields separated by ``|`` and counted from 1
(``EV5_FIELDS``). Its INSTRUMENTATION section has one row per channel: vehicle number,
curve number, sensor type, location, attachment, axis, x units, y units, and further
fields, the last of them the channel's description. The TEST row gives the closing speed,
the row of the channel's vehicle in VEHICLE its speed, test weight and static crush
profile. NHTSA's vehicle axes are fixed to the vehicle with x forward, as ours, so a
frontal pulse is negative as read. ``channel="93+94"`` reads the mean of two curves.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..paper.closed_form import G_STANDARD
from ..units import KMH
from .record import (
    ACCELERATION_LIMIT,
    Pulse,
    PulseFileError,
    check_in_si,
    finite_number,
    one_test_file,
    outside_test,
    read_text,
)

__all__ = ["EV5_FIELDS", "Ev5Field", "describe_ev5", "read_nhtsa_pulse"]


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
    listed: dict[int, _NhtsaChannel] = {}  # each curve's row, by its number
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
        twice = listed.get(curve)
        if twice is not None and twice.fields != tuple(fields):
            # (The first row was taken without a word, its units over the other's.)
            raise PulseFileError(f"{path} line {number}: curve {curve} is listed again, "
                                 f"unlike line {twice.line}; an INSTRUMENTATION row "
                                 f"describes its curve's file ({path.stem}.{curve:03d}), "
                                 f"so each curve is listed once")
        if twice is not None:
            continue
        description = next((f for f in reversed(fields[8:]) if f), "")
        channels.append(_NhtsaChannel(fields[0], curve, fields[2].upper(),
                                      fields[3].upper(), fields[5].upper(),
                                      fields[7].upper(), description, number,
                                      tuple(fields)))
        listed[curve] = channels[-1]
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


def _read_nhtsa_channel(path: Path
                        ) -> tuple[np.ndarray, np.ndarray, list[tuple[int, str]]]:
    """A channel file's times [s] and values (in the curve's unit), and each sample's line
    (from 1) and value as written, for messages."""
    times, values, written = [], [], []
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.split()
        try:
            sample = [finite_number(f) for f in fields]
        except ValueError:
            sample = []
        if len(sample) != 2:
            raise PulseFileError(f"{path} line {number}: {line.strip()[:60]!r} is not a "
                                 f"time [s] and a value, separated by a tab")
        times.append(sample[0])
        values.append(sample[1])
        written.append((number, fields[1]))
    if len(times) < 3:
        raise PulseFileError(f"{path}: {len(times)} sample(s); a pulse needs at least 3")
    t = np.asarray(times)
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise PulseFileError(f"{path}: time {times[bad]!r} s (sample {bad + 1}) does not "
                             f"increase on the sample before it")
    return t, np.asarray(values), written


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
        return finite_number(text), text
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
    ours = [r for r in vehicles if r[1][0].lstrip("0") == vehicle.lstrip("0")]
    # (the first row was read without a word: its speed and weight over the other's)
    for section, found in (("TEST", tests), (f"VEHICLE (vehicle {vehicle})", ours)):
        other = next((r for r in found[1:] if r[1] != found[0][1]), None)
        if other is not None:
            raise PulseFileError(f"{path} line {other[0]}: a second {section} row, unlike "
                                 f"line {found[0][0]}; the test's speed, weight and crush are "
                                 f"read from one row")
    mine = ours[0] if ours else None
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


def describe_ev5(name: str, text: str, where: Path) -> str:
    """One line on an NHTSA test from the ``text`` of its EV5 file: the title, the number
    of channels, and vehicle 1's speed, weight and static crush as stated.

    ``name`` is the EV5 file's own name (the sources name it), ``where`` what a refusal
    names: the file, or the archive and its member.
    """
    sections = _nhtsa_sections(where, text.splitlines())
    channels = _nhtsa_channels(where, sections["INSTRUMENTATION"])
    meta = _nhtsa_metadata(Path(name), sections, "1")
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
        found = one_test_file(path, (".ev5",))
        if found is None:
            raise PulseFileError(f"{path}: no .EV5 file in this folder")
        path = found
    # The EV5 file and the channel files read as the ISO-MME reader reads a test's files
    # (record.outside_test): each that links out of the test's folder is said in the
    # pulse's note, a loop of links refused.
    root = path.parent.resolve()
    linked = [outside_test(path, root, path.parent)]
    sections = _nhtsa_sections(path, read_text(path).splitlines())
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
    files = [path.with_suffix(f".{c.curve:03d}") for c in picked]
    linked += [outside_test(file, root, path.parent) for file in files]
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
    note = "; ".join(n for n in (note, *linked) if n)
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
    t, values, written = _read_nhtsa_channel(data)
    _check_against_row(path, chosen, data, t)
    with np.errstate(over="ignore"):  # refused below, naming the line
        values = values * _NHTSA_ACCELERATION_UNITS[units]
    check_in_si(values, "acceleration", chosen.units, lambda i: f"{data} line {written[i][0]}",
                lambda i: written[i][1], ACCELERATION_LIMIT)
    return t, values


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
        dt = finite_number(fields[step.number - 1]) * 1e-6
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


