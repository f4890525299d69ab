"""The study file's reader: a TOML file that says which model, which parameters vary, which
metrics, checked whole (its size, nesting, keys, names, units) into a ``Study``'s fields.

```toml
model = "CrashPulse"            # or "closed-form", or a system: "BeltedOccupantTwoWay.ssp"
metrics = ["peak_deceleration", "t_max", "delta_v", "olc"]
step = 1e-4                     # communication step of FMU and system models [s]
backend = "native"              # which build runs: "native" (C, stepped by the C run loop;
                                # the default where a C compiler is found) or "python"
stop = 0.15                     # end of each run [s] (default: 1.5 t_end, or the system's)
[fixed]
mass = 1300.0
[vary]                          # a full grid over the listed values ...
speed = ["30km/h", "40km/h", "50km/h"]
e = { from = 0.05, to = 0.5, steps = 10 }
# [design]                      # ... or a Latin-hypercube ("lhs") or "random" design
# kind = "lhs"                  #   over ranges: kind, samples = 500, seed = 1
[derive]                        # parameters that follow from others (optional)
x_max = { stiffness = 8.0e5 }   # x_max = v sqrt(m / k): one stiffness at every speed
e = "paper"                     # the paper's e(v) fit at each case's speed; outside its
                                # 10-50 km/h a case fails ("paper-clamped": the nearest end)
```

A bare number is SI; a string carries its unit ("50km/h", "636mm", "120kN/m"). A system's
parameters are named ``component.param``.

``read_study_file`` (behind ``study.load_study``) checks the whole file before anything
runs: every key, every name against the model's spec, every type and range, and the
conflicts between sections; it raises ``StudyError``, one line naming the file and the
key. A value the closed form refuses (``e = 1.5`` in part of a grid) fails that case
when it runs, stored with the model's message.
"""

from __future__ import annotations

import json
import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from ..errors import BuildError
from ..fmu.choices import BACKENDS  # which build of the FMUs a study runs: the one list
from ..model.spec import Parameter, close_match
from ..systems.master import MAX_STEPS_PER_RUN, not_whole_steps
from ..systems.metrics import metric_named
from . import MAX_CASES
from .errors import StudyError
from .evaluate import CLOSED_FORM, metric_units
from .pulse_axis import PULSE, check_scaled_rules, study_pulses, with_measured_vehicle
from .system_file import (
    check_at_times,
    check_output_metric,
    check_ranges,
    output_metric_name,
    study_system_file,
    system_stop,
)

__all__ = ["BACKENDS", "DEFAULT_MODEL", "MAX_STUDY_BYTES", "StudyFields", "default_backend",
           "parse_study_file", "read_study_data", "read_study_file", "results_bytes",
           "study_models", "too_many_cases"]

_KEYS = ("model", "metrics", "step", "stop", "backend", "fixed", "vary", "design", "derive",
         "roles")
_RANGE_KEYS = ("from", "to", "steps")
_DESIGN_KEYS = ("kind", "samples", "seed")
_DESIGN_KINDS = ("lhs", "random")
_PAPER_RULES = ("paper", "paper-clamped")
#: The largest study file read [bytes]: a study's grid is a few lines of ranges; a list of
#: values this long (about 100,000 numbers) is a mistake, or a file that is no study.
MAX_STUDY_BYTES = 2_000_000
_SHOWN = 60  # characters of a value shown in a message
#: The model of a study file that names none.
DEFAULT_MODEL = "CrashPulse"


def default_backend() -> str:
    """``native`` where a C compiler is found, else ``python``."""
    from ..fmu.native import find_compiler

    try:
        find_compiler()
    except BuildError:
        return "python"
    return "native"


def study_models() -> dict[str, dict[str, Parameter]]:
    """Every model a study can name, with the parameters it can set: CrashPulse and the
    closed form (CrashPulse's parameters), and each of the project's systems (each
    component's parameters, as ``component.param``)."""
    from ..registry import MODELS, system_sources
    from ..systems.run import parameter_tables
    from ..systems.ssp import load_system_source

    crashpulse = MODELS["CrashPulse"].spec.parameters
    models: dict[str, dict[str, Parameter]] = {"CrashPulse": crashpulse,
                                               CLOSED_FORM: crashpulse}
    for source in system_sources():
        system = load_system_source(source)
        models[f"{system.name}.ssp"] = {
            f"{c}.{n}": p for c, table in parameter_tables(system).items()
            for n, p in table.items()}
    return models


def _kinds(parameters: dict[str, Parameter]) -> dict[str, str]:
    """The quantity kind (speed, length, ...) of each parameter: which units its values
    may be written in (``ModelEntry.kinds``, for a system's ``component.param`` too)."""
    from ..units import kind_of_unit

    return {name: kind_of_unit(p.unit) for name, p in parameters.items()}


class StudyFields(TypedDict):
    """What a study file says, checked, every value SI: the fields of a ``Study``."""

    path: Path
    model: str
    metrics: tuple[str, ...]
    step: float
    stop: float | None
    fixed: dict[str, float]
    vary: dict[str, list[float]]
    design: dict[str, Any]
    derive: dict[str, Any]
    text: str
    parameters: dict[str, Parameter]
    backend: str
    pulses: tuple[Any, ...]
    pulse_digests: tuple[str, ...]
    model_digest: str
    roles: dict[str, str]


class _Reader:
    """Reads the values of one study file, each refusal naming the file and the key."""

    def __init__(self, path: Path, kinds: dict[str, str]) -> None:
        self.path, self.kinds = path, kinds
        self.warned: set[str] = set()  # the names whose bare number was warned about

    def fail(self, key: str, message: str) -> StudyError:
        # A key is the file's (a name may be 100,000 characters): cut to a line's worth.
        shown = key if len(key) <= 2 * _SHOWN else key[:2 * _SHOWN] + "..."
        return StudyError(f"{self.path}: {shown}: {message}")

    def number(self, key: str, value: Any, kind: str, name: str = "") -> float:
        """A float from a TOML number, or from a string with its unit ("50km/h");
        ``name`` is the quantity's name in the messages (default: the key)."""
        from ..units import bare_number_warning, parse_quantity

        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise self.fail(key, f"{_toml(value)} is not a number; write a number "
                                 f"(SI) or a string with its unit, e.g. {_example(kind)}")
        if isinstance(value, str):
            try:
                quoted = float(value)
            except ValueError:
                pass
            else:  # "12.5": a number in quotes is most likely a slip, not a unit
                if not math.isfinite(quoted):  # ("inf" unquoted is refused too)
                    raise self.fail(key, f"{_toml(value)} is not allowed: give a finite "
                                         f"number")
                raise self.fail(key, f"{_toml(value)} is a string; write the number "
                                     f"without quotes ({value.strip()}), or with its unit")
            try:
                number = parse_quantity(value, kind, name or key)
            except ValueError as error:
                raise self.fail(key, str(error)) from None
        else:
            number = float(value)
            # A unit left out (5 N meant as 5 kN): once a name, on the crashfmu logger
            warning = bare_number_warning(repr(value), kind, name or key)
            if warning is not None and (name or key) not in self.warned:
                self.warned.add(name or key)
                logging.getLogger(__name__).warning("%s: %s", self.path, warning)
        if not math.isfinite(number):
            raise self.fail(key, f"{_toml(value)} is not allowed: give a finite number")
        return number

    def integer(self, key: str, value: Any, low: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"{_toml(value)} is not allowed: give a whole number "
                                 f"(>= {low}), without quotes")
        if value < low:
            raise self.fail(key, f"{value} is not allowed: give a whole number >= {low}")
        return value

    def table(self, key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"{_toml(value)} is not a table; write [{key}] with one "
                                 f"name = value a line")
        return value

    def keys(self, section: str, found: dict[str, Any], known: tuple[str, ...]) -> None:
        for key in found:
            if key not in known:
                raise self.fail(f"{section}{key}" if section else key,
                                f"no such key{close_match(key, known)}; the keys are "
                                f"{', '.join(known)}")


def _toml(value: Any) -> str:
    """A value as the study file wrote it, cut to a line's worth (a value may be a list of
    a million numbers, or nested as deep as the reader allows)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    try:
        text = json.dumps(value) if isinstance(value, str) else repr(value)
    except RecursionError:
        text = "[[[..."
    return text if len(text) <= _SHOWN else text[:_SHOWN] + "..."


def _example(kind: str) -> str:
    return {"speed": '13.89 or "50km/h"', "length": '0.636 or "636mm"',
            "mass": '1500 or "1.5t"', "time": '1e-4 or "0.1ms"',
            "stiffness": '8e5 or "800kN/m"', "dimensionless": "0.157"}.get(kind, "1.0")


def _study_text(path: Path) -> str:
    """The text of a study file, read no further than ``MAX_STUDY_BYTES`` (a file of any
    size, or one that never ends such as a FIFO or /dev/zero, costs no more than that)."""
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_STUDY_BYTES + 1)
    except FileNotFoundError:
        raise StudyError(f"{path}: no such study file") from None
    except IsADirectoryError:
        raise StudyError(f"{path}: is a folder; give a study file (.toml)") from None
    except OSError as error:
        raise StudyError(f"{path}: cannot be read ({error.strerror or error})") from None
    if len(raw) > MAX_STUDY_BYTES:
        raise StudyError(f"{path}: is larger than a study file may be ({MAX_STUDY_BYTES:,} "
                         f"bytes); give a grid as {{ from = ..., to = ..., steps = ... }}, "
                         f"not as a list of values")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        # Most often an .ssp or .fmu given where the study goes: say what goes there.
        kind = "a zip archive (an .ssp or .fmu?)" if raw[:4] == b"PK\x03\x04" else \
            "not UTF-8 text"
        raise StudyError(
            f"{path}: is {kind}, not a study file; a study is a TOML text file (see "
            f"docs/studies.md), and it names the system it runs in its model key, e.g. "
            f"model = \"BeltedOccupantTwoWay.ssp\"") from None


def read_study_file(path: str | Path, max_cases: int = MAX_CASES) -> StudyFields:
    """Read and check a whole study file: the fields of its ``Study``, every value SI.

    ``max_cases`` is the most cases the study may have: a grid is counted from its lists'
    lengths and its ranges' ``steps`` before any value is laid out (``--max-cases``).

    Raises
    ------
    StudyError
        one line naming the file, the key and what is allowed.
    """
    path = Path(path)
    text, data = parse_study_file(path)
    return read_study_data(path, text, data, max_cases)


def parse_study_file(path: Path) -> tuple[str, dict[str, Any]]:
    """The text of a study file and its TOML, read no further than ``MAX_STUDY_BYTES``.

    Raises
    ------
    StudyError
        the file cannot be read, is too large, or is no TOML text.
    """
    text = _study_text(path)
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise StudyError(f"{path}: not a valid TOML study file ({error})") from None
    except RecursionError:  # tomllib descends once per nested array or inline table
        raise StudyError(f"{path}: not a study file: its arrays or tables are nested "
                         f"too deeply to read (a study nests two levels at most)") from None


def read_study_data(path: Path, text: str, data: dict[str, Any],
                    max_cases: int = MAX_CASES, *, ranges_for: str = "") -> StudyFields:
    """Check a study file's TOML ``data`` (read from ``path``, whose ``text`` it is) into
    the fields of its ``Study``, every value SI.

    ``ranges_for`` names a command whose ``[vary]`` is ranges only (``{ from, to }``, kept
    as ``[low, high]``), as a ``[design]`` has them: ``"crashfmu optimize"`` searches
    them, ``"crashfmu sensitivity"`` samples them. Its own sections are the caller's to
    check and remove first.

    Raises
    ------
    StudyError
        one line naming the file, the key and what is allowed.
    """
    read = _Reader(path, {})
    read.keys("", data, _KEYS)

    models = study_models()
    model = data.get("model", DEFAULT_MODEL)
    system_file = None
    roles: dict[str, str] = {}
    if isinstance(model, str) and model not in models and model.endswith(".ssp"):
        # Not one of the project's systems: a system file, by its path.
        system_file, roles = study_system_file(read.path, model, read.fail,
                                               data.get("roles"), known=models)
        model = str(system_file.path)
        models = {**models, model: system_file.parameters}
    if not isinstance(model, str) or model not in models:
        raise read.fail("model", f"{_toml(model)} is not known{close_match(str(model), models)}"
                                 f"; the models are {', '.join(models)}")
    parameters = models[model]
    if "roles" in data and system_file is None:
        raise read.fail("[roles]", f"applies to a system file named by its path; "
                                   f"{model}'s components have their roles already")
    pulses: tuple[Any, ...] = ()
    digests: tuple[str, ...] = ()
    vary_section = data.get("vary")
    if isinstance(vary_section, dict) and PULSE in vary_section and system_file:
        raise read.fail(f"[vary] {PULSE}", "drives a vehicle of the project's own one-way "
                                           "systems by a measured pulse; a system file "
                                           "runs its own components (vary their "
                                           "parameters instead)")
    if isinstance(vary_section, dict) and PULSE in vary_section:
        # The measured pulses take the vehicle's place: its parameters are theirs.
        pulses, digests = study_pulses(read, model, vary_section[PULSE],
                                       bool(data.get("design")))
        parameters = with_measured_vehicle(parameters, len(pulses))
    read.kinds = _kinds(parameters)

    def parameter(section: str, name: str) -> str:
        if name not in parameters:
            raise read.fail(f"[{section}] {name}", f"no such parameter of {model}"
                            f"{close_match(name[:2 * _SHOWN], parameters)}; its "
                            f"parameters are "
                            f"{', '.join(parameters)}")
        return name

    units = metric_units(model)
    metrics = data.get("metrics")
    if not (isinstance(metrics, list) and metrics and all(isinstance(m, str) for m in metrics)):
        raise read.fail("metrics", f"{_toml(metrics) if metrics is not None else 'missing'}:"
                                   f" give a list of metric names, e.g. "
                                   f"[\"peak_deceleration\", \"olc\"]")
    # An old metric name of the lumped occupant's systems (max_excursion) is read as its
    # new one, with a DeprecationWarning, until 0.3: the results carry the new name.
    metrics = [metric_named(m, units) for m in metrics]
    if model.endswith(".ssp"):  # a metric of an output is named without spaces
        metrics = [output_metric_name(m) for m in metrics]
    for m in metrics:
        if system_file is not None:
            check_output_metric(system_file, m, read.fail)
        elif m not in units:
            raise read.fail("metrics", f"{m}: no such metric of {model}"
                                       f"{close_match(m, units)}; its metrics are "
                                       f"{', '.join(units)}")
        if metrics.count(m) > 1:
            raise read.fail("metrics", f"{m} is listed twice")

    fmu = model != CLOSED_FORM
    for key in ("step", "stop"):
        if key in data and not fmu:
            raise read.fail(key, "has no meaning for the closed form (its histories are "
                                 "sampled at 1e-5 s, to 1.5 t_end); remove it, or use "
                                 "model = \"CrashPulse\"")
    step = read.number("step", data.get("step", 1e-4), "time")
    stop_raw = data.get("stop")
    stop = None if stop_raw is None else read.number("stop", stop_raw, "time")
    for key, value in (("step", step), ("stop", stop)):
        if value is not None and not value > 0:
            raise read.fail(key, f"{value:g} s is not allowed: give a time > 0 s")
    if stop is not None and step > stop:
        raise read.fail("step", f"{step:g} s is longer than stop = {stop:g} s")
    run_stop = stop if stop is not None else system_stop(model, read.fail)
    if run_stop is not None:
        check_at_times(metrics, run_stop, stop is not None, read.fail)
    if fmu and run_stop is not None and run_stop / step > MAX_STEPS_PER_RUN:
        said = "stop" if stop is not None else f"stop (the system's {run_stop:g} s)"
        raise read.fail("step", f"{said} / step = {run_stop:g} s / {step:g} s is "
                                f"{run_stop / step:,.0f} steps a run, more than the "
                                f"{MAX_STEPS_PER_RUN:,} a run may take; give a larger "
                                f"step or a shorter stop")
    # A system takes whole steps (a single FMU's run on fmpy ends with a shorter one):
    # refused here, before any case, rather than as every case's failure.
    short = (not_whole_steps(run_stop, step)
             if model.endswith(".ssp") and run_stop is not None else "")
    if short:
        raise read.fail("step" if stop is None else "stop", short)

    if "backend" in data and not fmu:
        raise read.fail("backend", f"{_toml(data['backend'])} does not apply: the closed "
                                   f"form runs no FMU (leave it out, or name an FMU model)")
    if "backend" in data and system_file is not None:
        raise read.fail("backend", f"{_toml(data['backend'])} does not apply: a system file "
                                   f"runs the FMUs it holds (in C where all are native "
                                   f"builds, else on fmpy); leave it out")
    backend = data.get("backend", default_backend() if fmu and system_file is None
                       else "python")
    if backend not in BACKENDS:
        raise read.fail("backend", f"{_toml(backend)} is not known"
                                   f"{close_match(str(backend), BACKENDS)}; use "
                                   f"{' or '.join(map(_toml, BACKENDS))}")

    fixed: dict[str, float] = {}
    for name, value in read.table("fixed", data.get("fixed", {})).items():
        parameter("fixed", name)
        fixed[name] = read.number(f"[fixed] {name}", value, read.kinds[name], name)

    design_raw = read.table("design", data.get("design", {}))
    read.keys("[design] ", design_raw, _DESIGN_KEYS)
    design: dict[str, Any] = {}
    if design_raw:
        kind = design_raw.get("kind", "lhs")
        if kind not in _DESIGN_KINDS:
            raise read.fail("[design] kind", f"{_toml(kind)} is not known; use "
                                             f"{' or '.join(map(_toml, _DESIGN_KINDS))}")
        if "samples" not in design_raw:
            raise read.fail("[design] samples", "missing: say how many cases to draw")
        design = {"kind": kind,
                  "samples": read.integer("[design] samples", design_raw["samples"], 1),
                  "seed": read.integer("[design] seed", design_raw.get("seed", 0), 0)}

    vary_raw = read.table("vary", data.get("vary", {}))
    if not vary_raw:
        raise read.fail("[vary]", "names no parameter to vary")
    vary_read: dict[str, list[float] | _Range] = {}
    for name, spec in vary_raw.items():
        key = f"[vary] {parameter('vary', name)}"
        if name in fixed:
            raise read.fail(key, "is also in [fixed]; a parameter is either fixed or varied")
        vary_read[name] = ([float(i) for i in range(len(pulses))] if name == PULSE else
                           _vary_values(read, key, name, spec,
                                        ranges_for or ("a [design]" if design else "")))

    if model.endswith(".ssp"):  # in range now, as crashfmu system --set checks them
        check_ranges(read.fail, parameters, fixed, vary_read)
    if pulses and "vehicle.scale" in vary_read:
        check_scaled_rules(read, model, {*fixed, *vary_read})
    derive: dict[str, Any] = {}
    for name, rule in read.table("derive", data.get("derive", {})).items():
        key = f"[derive] {parameter('derive', name)}"
        for section, names in (("fixed", fixed), ("vary", vary_read)):
            if name in names:
                raise read.fail(key, f"is also in [{section}]; a derived parameter takes "
                                     f"its values from its rule alone")
        param = name.rpartition(".")[2]
        prefix = name[:len(name) - len(param)]
        if param == "x_max" and isinstance(rule, dict):
            read.keys(f"{key}.", rule, ("stiffness",))
            if "stiffness" not in rule:
                raise read.fail(key, "give { stiffness = K } (N/m): x_max = v sqrt(m / K)")
            stiffness = read.number(f"{key}.stiffness", rule["stiffness"], "stiffness",
                                    "stiffness")
            if not stiffness > 0:
                raise read.fail(f"{key}.stiffness", f"{stiffness:g} N/m is not allowed: "
                                                    f"give a stiffness > 0 N/m")
            derive[name] = {"stiffness": stiffness}
        elif param == "e" and rule in _PAPER_RULES:
            derive[name] = rule
        else:
            rules = {"x_max": "{ stiffness = K }",
                     "e": " or ".join(map(_toml, _PAPER_RULES))}
            allowed = "; ".join(f"{prefix}{p} = {r}" for p, r in rules.items())
            raise read.fail(key, f"{_toml(rule)} is not a derive rule crashfmu knows; the "
                                 f"rules are {allowed}")
        needs = ("speed", "mass") if param == "x_max" else ("speed",)
        for used in needs:
            if prefix + used not in parameters:
                raise read.fail(key, f"needs {prefix}{used}, which {model} does not have")
            if prefix + used in derive:
                raise read.fail(key, f"needs {prefix}{used}, which is itself derived")
    if design or not ranges_for:  # an optimisation's ranges are no grid to count
        _check_count(read, design, vary_read, len({*fixed, *vary_read, *derive}),
                     len(metrics), max_cases)
    vary = {name: values.laid_out(read) if isinstance(values, _Range) else values
            for name, values in vary_read.items()}
    return StudyFields(path=path, model=model, metrics=tuple(metrics), step=step, stop=stop,
                       fixed=fixed, vary=vary, design=design, derive=derive, text=text,
                       parameters=parameters, backend=backend, pulses=pulses,
                       pulse_digests=digests,
                       model_digest="" if system_file is None else system_file.digest,
                       roles=roles)


@dataclass(frozen=True)
class _Range:
    """A grid's ``{ from, to, steps }``, counted before it is laid out."""

    key: str
    low: float
    high: float
    steps: int

    def laid_out(self, read: _Reader) -> list[float]:
        try:
            return [float(v) for v in np.linspace(self.low, self.high, self.steps)]
        except (ValueError, OverflowError, MemoryError):  # numpy: "Maximum allowed size"
            raise read.fail(self.key, f"{self.steps:,} values do not fit in this "
                                      f"machine's memory; give fewer steps") from None


def _check_count(read: _Reader, design: dict[str, Any],
                 vary: dict[str, list[float] | _Range], columns: int, metrics: int,
                 max_cases: int) -> None:
    """Refuse a study of more than ``max_cases`` cases, from its counts alone, naming the
    key that gives the most values (a design's samples, else a list or a range's steps)."""
    if design:
        count, key = int(design["samples"]), "[design] samples"
    else:
        def values_of(values: list[float] | _Range) -> int:  # Python ints: no overflow
            return values.steps if isinstance(values, _Range) else len(values)

        count = math.prod(values_of(v) for v in vary.values())
        name, values = max(vary.items(), key=lambda item: values_of(item[1]))
        key = values.key if isinstance(values, _Range) else f"[vary] {name}"
    if count > max_cases:
        raise read.fail(key, too_many_cases(count, results_bytes(count, columns, metrics),
                                            max_cases))


def results_bytes(cases: int, columns: int, metrics: int) -> int:
    """The size of a study's results before compression [bytes]: 8 bytes a number (the
    id, each of ``columns`` parameters and ``metrics`` metrics, the seconds), and the
    status and message as dictionary codes."""
    return cases * (8 * (2 + columns + metrics) + 8)


def too_many_cases(cases: int, size: int, max_cases: int) -> str:
    """Why a study of ``cases`` cases (``size`` bytes of results) is refused."""
    return (f"{cases:,} cases (about {_human(size)} of results) is more than the limit of "
            f"{max_cases:,}; give --max-cases {cases} to run it anyway, or a coarser grid")


def _human(size: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if size < 1000 or unit == "TB":
            return f"{size:.3g} {unit}"
        size /= 1000
    return f"{size:.3g} TB"


def _vary_values(read: _Reader, key: str, name: str, spec: Any,
                 ranges_for: str) -> list[float] | _Range:
    """A varied parameter's values: the grid's values (a range counted, not laid out),
    or, for ``ranges_for`` (a design, an optimisation, a sensitivity study), its
    [low, high]."""
    design = bool(ranges_for)
    drawn = ("a [design] draws from" if ranges_for == "a [design]"
             else f"{ranges_for} takes")
    kind = read.kinds[name]
    if isinstance(spec, list):
        if not spec:
            raise read.fail(key, "[] gives no value; list at least one")
        values = [read.number(f"{key}[{i}]", v, kind, name) for i, v in enumerate(spec)]
        if design:
            raise read.fail(key, f"{drawn} ranges: write "
                                 "{ from = ..., to = ... } (a list is for a grid)")
        seen: set[float] = set()
        for v in values:
            if v in seen:
                raise read.fail(key, f"{v:g} is listed twice (the same cases twice)")
            seen.add(v)
        return values
    if isinstance(spec, dict):
        read.keys(f"{key}.", spec, _RANGE_KEYS)
        for needed in ("from", "to"):
            if needed not in spec:
                raise read.fail(key, f"{needed} is missing; write "
                                     f"{{ from = ..., to = ..., steps = ... }}")
        low = read.number(f"{key}.from", spec["from"], kind, name)
        high = read.number(f"{key}.to", spec["to"], kind, name)
        if design:
            if "steps" in spec:
                raise read.fail(f"{key}.steps", "has no meaning in a [design], which "
                                                "draws [design] samples cases"
                                if ranges_for == "a [design]" else
                                f"has no meaning for {ranges_for}, which chooses its "
                                f"own points between from and to")
            if not high >= low:
                raise read.fail(key, f"from = {low:g} is above to = {high:g}")
            return [low, high]
        if "steps" not in spec:
            raise read.fail(f"{key}.steps", "missing: say how many values from from to to")
        steps = read.integer(f"{key}.steps", spec["steps"], 1)
        if steps == 1 and low != high:
            raise read.fail(f"{key}.steps", "1 gives from alone; give 2 or more, or list "
                                            "the one value")
        if steps > 1 and low == high:
            raise read.fail(key, f"from = to = {low:g} gives the same case {steps} times")
        return _Range(f"{key}.steps", low, high, steps)
    raise read.fail(key, f"{_toml(spec)}: give a list of values, or "
                         f"{{ from = ..., to = ..., steps = ... }}")
