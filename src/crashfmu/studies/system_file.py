"""A study of a system file of any FMUs: ``model = "path/to/system.ssp"``, relative to
the study file, for a system that is not one of the project's own.

Its parameters are crashfmu's tables for the components whose model is crashfmu's own
and the model description's parameters for every other (``crashfmu.systems.variables``);
its metrics are those of its layout by role, if it has one, and the metrics of any
recorded output (``crashfmu.systems.generic_metrics``: ``max(occ.x)``, ``at(0.05,
occ.x)``). The file's bytes travel to the workers as they are, and their digest is part of
the study's fingerprint: a changed file is another study, not resumed.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..model.spec import Parameter, close_match, out_of_range_message

__all__ = ["MetricUnits", "SystemFile", "check_at_times", "check_output_metric",
           "check_ranges", "is_system_path",
           "metric_units_of", "output_metric_name", "read_system_file",
           "resolve_system_path", "shipped_metric_units", "study_system_file",
           "system_roles", "system_stop"]


@dataclass(frozen=True)
class SystemFile:
    """A system file a study runs: where it is (absolute), the digest of its bytes, its
    parameters, its role metrics' units, what it records (``component.variable`` ->
    unit) and its run's default length [s] (None: the system and its FMUs give none,
    ``stop_why`` says why)."""

    path: Path
    digest: str
    parameters: dict[str, Parameter]
    role_units: dict[str, str]
    outputs: dict[str, str]
    stop: float | None
    stop_why: str = ""

    def metric_unit(self, name: str) -> str | None:
        """The unit of a metric a study of this file may ask for; None for none."""
        from ..systems.generic_metrics import is_generic, metric_unit, parse_metric

        if name in self.role_units:
            return self.role_units[name]
        if not is_generic(name):
            return None
        try:
            metric = parse_metric(name)
        except InputError:  # not one: the caller says what is allowed
            return None
        if f"{metric.component}.{metric.variable}" not in self.outputs:
            return None
        return metric_unit(metric, self.outputs)


def resolve_system_path(study_path: Path, model: str) -> Path:
    """``model``, a path relative to the study file's folder (or absolute), resolved."""
    path = Path(model)
    return (path if path.is_absolute() else study_path.parent / path).resolve()


def is_system_path(model: str) -> bool:
    """Whether a study's model names a system file by its path (an absolute one: a study
    keeps it so once read)."""
    return model.endswith(".ssp") and Path(model).is_absolute()


def digest_of(path: Path) -> str:
    """The SHA-256 of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: The roles a study read in this process gave each system file (``[roles]``): a
#: results file's metric units (``metric_units_of``) follow them.
_ROLES: dict[Path, tuple[tuple[str, str], ...]] = {}


def read_system_file(path: Path, roles: dict[str, str] | None = None) -> SystemFile:
    """The ``SystemFile`` of the system at ``path``, its components laid out by
    ``roles`` (component -> role, a study's ``[roles]``) where given, else by the roles a
    study read here last gave it. InputError naming the file for one that is missing,
    no SSP, or whose FMUs are refused."""
    if roles is not None:
        _ROLES[path] = tuple(sorted(roles.items()))
    return _read(path, path.stat().st_mtime_ns if path.is_file() else 0,
                 _ROLES.get(path, ()))


def system_roles(path: Path, fail: Fail, table: object) -> dict[str, str]:
    """A study's ``[roles]`` for the system at ``path``, checked (component -> role)."""
    from ..systems.declared_roles import check_roles
    from ..systems.ssp import read_ssp

    try:
        return check_roles(table, read_ssp(path))
    except InputError as error:
        key, _, message = str(error).partition(": ")  # "[roles] occupant: ..."
        raise fail(key, message) from None


@lru_cache(maxsize=8)
def _read(path: Path, mtime: int, roles: tuple[tuple[str, str], ...]) -> SystemFile:
    from ..systems.run import metric_table
    from ..systems.ssp import read_ssp
    from ..systems.variables import (
        component_models,
        foreign_parameters,
        own_tables,
        recorded_outputs,
    )

    if not path.is_file():
        raise InputError(f"{path}: no such system file")
    system = read_ssp(path)
    models = component_models(path, system)
    parameters = {f"{c}.{n}": p for c, table in own_tables(system, models).items()
                  for n, p in table.items()}
    parameters.update(foreign_parameters(models))
    if roles:
        from ..systems.declared_roles import declared_specs
        from ..systems.metrics import role_metric_table
        from ..systems.roles import layout_of

        layout = layout_of(system, declared_specs(dict(roles), models))
        table = {} if layout is None else role_metric_table(layout)
    else:
        table = metric_table(system)
    units = {name: unit for name, (unit, _) in table.items()}
    # A String output is recorded as text: no metric (max, min, final, at) reads it.
    outputs = {name: unit for name, unit in recorded_outputs(system, models).items()
               if _variable_type(models, name) != "String"}
    if system.stop_source:
        return SystemFile(path, digest_of(path), parameters, units, outputs,
                          float(system.stop_time))
    from ..systems.experiment import no_stop_said

    return SystemFile(path, digest_of(path), parameters, units, outputs, None,
                      no_stop_said(system.stop_unused))


def _variable_type(models: dict[str, Any], name: str) -> str:
    """The FMI type of ``component.variable`` in the components' models ("" unknown)."""
    component, _, variable = name.partition(".")
    model = models.get(component)
    found = model.variables.get(variable) if model is not None else None
    return "" if found is None else str(found.type)


class MetricUnits(dict[str, str]):
    """The units of the metrics of a study of a system file: its role metrics, listed,
    and (looked up by name, ``max(occ.x)``) those of every recorded output."""

    def __init__(self, found: SystemFile) -> None:
        super().__init__(found.role_units)
        self.found = found

    def __contains__(self, name: object) -> bool:
        return super().__contains__(name) or (
            isinstance(name, str) and self.found.metric_unit(name) is not None)

    def __missing__(self, name: str) -> str:
        unit = self.found.metric_unit(name)
        if unit is None:
            raise KeyError(name)
        return unit


def shipped_metric_units(model: str) -> MetricUnits:
    """The units of the metrics of a study of one of the project's systems, by name
    (``X.ssp``, read from its source): its role metrics, and those of every output it
    records (none for a name that is no shipped system)."""
    from ..registry import MODELS, system_sources
    from ..systems.plan import record_columns
    from ..systems.run import metric_table
    from ..systems.ssp import load_system_source

    source = next((p for p in system_sources() if f"{p.stem}.ssp" == model), None)
    if source is None:
        return MetricUnits(SystemFile(Path(model), "", {}, {}, {}, 0.0))
    system = load_system_source(source)
    specs = {c: MODELS[m].spec for c, m in system.components.items() if m in MODELS}
    columns = record_columns(system, {c: list(specs[c].outputs) if c in specs else []
                                      for c in system.components})
    outputs = {f"{c}.{v}": specs[c].outputs[v].unit for c, v in columns.values()
               if c in specs and v in specs[c].outputs}
    roles = {name: unit for name, (unit, _) in metric_table(system).items()}
    return MetricUnits(SystemFile(Path(model), "", {}, roles, outputs,
                                  float(system.stop_time)))


def metric_units_of(path: Path) -> MetricUnits:
    """The units of the metrics of a study of the system at ``path`` (``MetricUnits``)."""
    return MetricUnits(read_system_file(path))


def _ssp_beside(path: Path, model: str) -> list[str]:
    """The .ssp files beside ``path`` (where ``model`` names no file), each as the study
    would name it: a folder ``model`` gives stays in the name."""
    if not path.parent.is_dir():
        return []
    folder = Path(model).parent
    return sorted((folder / f.name).as_posix() for f in path.parent.glob("*.ssp"))


#: How a study file's reader refuses: (key, message) -> the error to raise.
Fail = Callable[[str, str], Exception]


def check_ranges(fail: Fail, parameters: dict[str, Parameter], fixed: dict[str, float],
                 vary: dict[str, Any]) -> None:
    """Refuse a system study's ``[fixed]`` or ``[vary]`` value outside its parameter's
    range (a component's table, or its model description's min and max), now rather than
    as failed cases, in the words of ``crashfmu system --set``: a list's every value, a
    range's ends (``{ from, to }``)."""
    given = [("fixed", name, [value]) for name, value in fixed.items()]
    given += [("vary", name, [values.low, values.high] if hasattr(values, "low")
               else values) for name, values in vary.items()]
    for section, name, values in given:
        for value in values:
            if not parameters[name].contains(value):
                raise fail(f"[{section}] {name}", out_of_range_message(name, value,
                                                                       parameters))


def study_system_file(study_path: Path, model: str, fail: Fail, roles: object = None,
                      known: Iterable[str] = ()) -> tuple[SystemFile, dict[str, str]]:
    """The ``SystemFile`` a study's ``model`` names by its path (relative to the study
    file), laid out by its ``[roles]`` table (None: it has none), and those roles; each
    refusal naming the key (a file that is not there with its close match among ``known``,
    the models the study could name, and the .ssp files beside it)."""
    path = resolve_system_path(study_path, model)
    if not path.is_file():
        near = close_match(model, [*known, *_ssp_beside(path, model)])
        raise fail("model", f"{json.dumps(model)}: no such system file ({path}); name one "
                            f"of the project's models, or the path of an .ssp relative "
                            f"to the study file{near}")
    try:
        read_system_file(path, {})  # refused as a file before its roles are read
    except InputError as error:
        raise fail("model", str(error)) from None
    declared = {} if roles is None else system_roles(path, fail, roles)
    return read_system_file(path, declared), declared


def output_metric_name(metric: str) -> str:
    """A metric of an output as results name it (``at(0.05,occ.x)``: no spaces)."""
    from ..systems.generic_metrics import is_generic

    return "".join(metric.split()) if is_generic(metric) else metric


def check_output_metric(found: SystemFile, metric: str, fail: Fail) -> None:
    """Refuse a metric a study of ``found`` cannot report, naming what it can."""
    from ..systems.generic_metrics import is_generic, parse_metric

    if is_generic(metric):
        try:
            parse_metric(metric)
        except InputError as error:
            raise fail("metrics", str(error)) from None
    if found.metric_unit(metric) is None:
        roles = ", ".join(found.role_units) or "none by role"
        raise fail("metrics", f"{metric}: no such metric of {found.path.name} (its "
                              f"metrics: {roles}; and max(C.V), min(...), final(...), "
                              f"at(TIME, ...) of what it records: "
                              f"{', '.join(found.outputs) or 'nothing'})")


def check_at_times(metrics: Iterable[str], stop: float, own: bool, fail: Fail) -> None:
    """Refuse an ``at(TIME, ...)`` metric whose time is past the end of the runs, ``stop``
    (the study's own if ``own``, else the system's), rather than fail every case."""
    from ..systems.generic_metrics import is_generic, parse_metric

    for metric in metrics:
        when = parse_metric(metric).time if is_generic(metric) else None
        if when is not None and when > stop:
            said = "stop" if own else "the system's stop"
            raise fail("metrics", f"{metric}: the time {when:g} s is after the end of the "
                                  f"runs ({said}, {stop:g} s); give a time in [0, "
                                  f"{stop:g}] s, or a longer stop")


def system_stop(model: str, fail: Fail) -> float | None:
    """The end of a run of the system a study names and does not set the stop of [s]
    (None: ``model`` is no system); refused with ``fail`` where the system gives none."""
    if not model.endswith(".ssp"):
        return None
    if is_system_path(model):
        known = read_system_file(Path(model))
        if known.stop is None:
            raise fail("stop", f"not given, and {model} gives none ({known.stop_why}); "
                               f"give the runs' length, e.g. stop = \"150ms\"")
        return known.stop
    from .pulse_axis import system_of

    system = system_of(model)
    return None if system is None else float(system.stop_time)
