"""The cases of a CrashPulse FMU or a system (.ssp) in a study, on a worker process.

A CrashPulse FMU is extracted once per worker process, one instance reused across its
cases (reset between them); a native build runs each case in the C run loop. A system's
FMUs are extracted and instantiated once per worker process (a native build's in the C
master). Cases run one at a time, each failure its own.

The FMU or .ssp comes as a ``Payload`` (its bytes, sent by the client to every worker) or
as an absolute path, checked on the worker; never a path relative to the client.
``release_payload`` closes and removes what a worker made of it when the sweep is over.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import math
import os
import shutil
import socket
import tempfile
import threading
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FmuRefused, InputError
from ..model.parameters import CALCULATED
from .chunk import RUN_FAILURES, empty_results, first_line, pulse_row, run_steps

__all__ = ["Payload", "case_by_case", "release_payload"]

_CACHE: dict[str, Any] = {}  # per worker process: files, extracted FMUs, open instances
_NATIVE: dict[tuple[str, str], Any] = {}  # the same, for the C run loop
_FOLDERS: dict[str, Path] = {}  # the study's file on this worker -> the folder it is in
_OPENED: dict[str, Any] = {}  # "system PATH" -> its FMUs' extraction (a context manager)
_IN_USE: dict[str, int] = {}  # the study's file -> chunks running on it now
_ROLES: dict[str, dict[str, str]] = {}  # the study's file -> its declared roles
_GUARD = threading.RLock()  # a worker's tasks and release_payload run in other threads
#: The key of a case's row that carries why a metric of it has no value (not a metric).
UNDEFINED = "__undefined__"
#: What sets a study's case's end, named in the remedy of a reason a longer run would
#: remove ("(run longer: the study's stop)"; crashfmu system's is --stop).
_STUDY_STOP = "the study's stop"


@dataclass(frozen=True)
class Payload:
    """A file the workers need, sent as its bytes: it works on any cluster, whatever the
    workers' machines and working directories. Written once per worker process."""

    name: str
    data: bytes
    #: The roles of its components a study declares (``[roles]``: component, role).
    roles: tuple[tuple[str, str], ...] = ()

    @classmethod
    def of(cls, path: str | Path) -> Payload:
        path = Path(path)
        return cls(path.name, path.read_bytes())

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.data).hexdigest()[:16]


def _scratch(prefix: str) -> Path:
    """A new folder for this process's copies: in a Dask worker, inside the worker's own
    folder (which Dask removes when the worker ends, however it ends); removed at exit
    too, and by ``release_payload`` when the sweep is over."""
    base = None
    try:
        from distributed import get_worker

        base = get_worker().local_directory
    except (ImportError, ValueError):  # not in a Dask worker (a test, a notebook)
        pass
    folder = Path(tempfile.mkdtemp(prefix=prefix, dir=base))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def _local_file(source: Payload | str) -> str:
    """The study's FMU or .ssp as a file on this worker."""
    if isinstance(source, Payload):
        key = f"file {source.digest}"
        with _GUARD:
            if key not in _CACHE:
                folder = _scratch("crashfmu_study_")
                target = folder / Path(source.name).name  # a name, never a path
                target.write_bytes(source.data)
                _CACHE[key] = str(target)
                _FOLDERS[str(target)] = folder
            return str(_CACHE[key])
    if not os.path.isabs(source):
        raise FileNotFoundError(f"{source}: a worker needs an absolute path (or the file's "
                                f"bytes); a relative one means another folder on each host")
    if not os.path.isfile(source):
        raise FileNotFoundError(f"{source}: not found on the worker on "
                                f"{socket.gethostname()} (pid {os.getpid()})")
    return source


def _instance(fmu: str) -> Any:
    from ..fmu.host import FmuInstance

    key = f"instance {fmu}"
    if key not in _CACHE:  # extracted once per worker process, reused for every case
        _CACHE[key] = FmuInstance(fmu, "study")
    else:
        _CACHE[key].reset()
    return _CACHE[key]


def _crashpulse(fmu: str, case: dict[str, float], metrics: list[str], step: float,
                stop: float | None) -> dict[str, float]:
    from ..model.parameters import CrashParameters

    # Checked here first: a case out of range fails with the parameter table's message.
    params = CrashParameters(**case)
    end = stop if stop is not None else 1.5 * params.t_end
    run_steps(end, step, "stop" if stop is not None else "1.5 t_end")
    n = round(end / step)
    inst = _instance(fmu)
    t = np.arange(n + 1) * step
    accel = np.empty(n + 1)
    heard = len(inst.messages)
    try:
        inst.initialize(**case)
        accel[0] = inst.get("a")["a"]
        for i in range(1, n + 1):
            inst.step(step)
            accel[i] = inst.get("a")["a"]
    except RUN_FAILURES:
        raise
    except Exception as error:  # reported as the case's failure
        # The FMU said why in its log; a fresh instance serves the next case.
        from ..fmu.host import refused_call

        said, call = inst.errors_since(heard), refused_call(error)
        _CACHE.pop(f"instance {fmu}").close()
        if not said and call is None:
            raise  # no refusal of the FMU's: the case's failure as it is
        # In the FMU's words alone: the study's row says which case it was.
        raise FmuRefused(said[-1] if said else str(error), component=inst.name,
                         call=call or "") from None
    row = pulse_row(t, accel, params.speed, [m for m in metrics if m not in CALCULATED])
    wanted = [m for m in metrics if m in CALCULATED]
    if wanted:
        row.update(inst.get(*wanted))
    return row


def _system(ssp: str, case: dict[str, float], metrics: list[str], step: float,
            stop: float | None) -> dict[str, Any]:
    import atexit

    from ..systems.master import SystemInstances, system_fmus
    from ..systems.plan import DEFAULT_SCHEME
    from ..systems.run import with_overrides
    from ..systems.variables import check_values, component_models

    key = f"system {ssp}"
    if key not in _CACHE:  # extracted and instantiated once per worker process
        opened = system_fmus(ssp)
        bound, fmus = opened.__enter__()
        atexit.register(opened.__exit__, None, None, None)  # the copy goes with the worker
        # No case changes the layout, nor the components' models.
        models = component_models(ssp, bound)
        _CACHE[key] = [bound, fmus, None, _layout(bound, models, ssp), models]
        _OPENED[key] = opened  # closed by release_payload when the sweep is over
    bound, fmus, instances, layout, models = _CACHE[key]
    if instances is None:
        instances = _CACHE[key][2] = SystemInstances(fmus)
        atexit.register(instances.close)  # runs before the copy is removed (last in, first)
    check_values(bound, models, case)
    system, _, _ = with_overrides(bound, case)
    notes: list[str] = []
    try:
        record = instances.run(system, step=step, stop=stop, scheme=DEFAULT_SCHEME,
                               notes=notes)
    except Exception:
        # A refused case may leave an instance in error: the next case gets new ones.
        instances.close()
        _CACHE[key][2] = None
        raise
    _whole_run(notes)
    return _system_metrics(system, record, metrics, layout)


def _whole_run(notes: list[str]) -> None:
    """A case whose run an FMU ended early has no metrics: a study compares whole runs,
    and the metrics of a shorter one (a peak not reached, a final value that is not) would
    stand in its rows as if they were. The case fails with the note that says who ended
    it when (``crashfmu system`` runs it alone, to its end)."""
    if notes:
        raise InputError(f"{notes[0]}; a study's case must run to the study's stop, so it "
                         f"has no metrics")


def _layout(bound: Any, models: Any, ssp: str) -> Any:
    """The layout by role of a study's system: its components' own roles, and those the
    study declares (``[roles]``, sent with the file)."""
    from ..systems.declared_roles import declared_specs
    from ..systems.roles import layout_of

    roles = _ROLES.get(ssp, {})
    return layout_of(bound, declared_specs(roles, models) if roles else None)


def _system_metrics(system: Any, record: np.ndarray, metrics: list[str],
                    layout: Any) -> dict[str, Any]:
    """A system case's metrics: those by role (``metrics_of``) and those of its recorded
    outputs (``max(occ.x)``, ``crashfmu.systems.generic_metrics``)."""
    from ..systems.generic_metrics import generic_values, is_generic, parse_metric
    from ..systems.metrics import reason_notes
    from ..systems.run import metrics_of

    by_role = [m for m in metrics if not is_generic(m)]
    why: dict[str, str] = {}
    # (A study's run is as long as its stop key says: a reason a longer run would remove
    # names the study's stop, not crashfmu system's --stop.)
    found = metrics_of(system, record, wanted=by_role, layout=layout, reasons=why,
                       stop=_STUDY_STOP)
    row: dict[str, Any] = {m: found[m] for m in by_role if m in found}
    row.update(generic_values([parse_metric(m) for m in metrics if is_generic(m)], system,
                              record))
    # Why a metric the study asks for has no value (NaN in its row), worded as crashfmu
    # system's note ("occupant_excursion: none, the occupant still moves forward ..."),
    # from metrics_of's reasons by metric: the case's message.
    undefined = reason_notes({m: r for m, r in why.items() if m in by_role and row.get(m) is None})
    if undefined:
        row[UNDEFINED] = "; ".join(undefined)
    return row


def _case_runner(model: str, source: str) -> Callable[..., dict[str, Any]]:
    """The function that runs one case of ``source`` (a file on this worker): in the C run
    loop for native builds (``_crashpulse_native``, ``_system_native``), else on fmpy."""
    key = ("native", source)
    if key not in _NATIVE:
        from ..fmu.runloop import is_native, runloop_problem

        if model.endswith(".ssp"):
            from ..systems.fast import fast_problem
            from ..systems.ssp import read_ssp

            with zipfile.ZipFile(source) as archive:  # are its FMUs native builds?
                members = set(archive.namelist())
            system = read_ssp(source)
            native = all(m in members for m in system.sources.values()) and fast_problem(
                {c: _member(source, m) for c, m in system.sources.items()}) is None
        else:
            native = is_native(source) and runloop_problem() is None
        _NATIVE[key] = native
    if model.endswith(".ssp"):
        return _system_native if _NATIVE[key] else _system
    return _crashpulse_native if _NATIVE[key] else _crashpulse


def _member(archive: str, name: str) -> Path:
    """A member of an archive, extracted once per worker into a folder of its own."""
    if ("folder", archive) not in _NATIVE:
        _NATIVE[("folder", archive)] = _scratch("crashfmu_members_")
    target = _NATIVE[("folder", archive)] / name
    if not target.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(archive) as opened:
            target.write_bytes(opened.read(name))
    return target


def _crashpulse_native(fmu: str, case: dict[str, Any], metrics: list[str], step: float,
                       stop: float | None) -> dict[str, Any]:
    """``_crashpulse`` in the C run loop: the whole run in one call; the same checks first,
    the same metrics of the same history, the FMU's own message when it refuses."""
    from ..fmu.runloop import RunPlan, run_plan
    from ..model.parameters import CALCULATED, CrashParameters

    values = {k: v for k, v in case.items() if not k.startswith("__")}
    params = CrashParameters(**values)  # a case out of range fails in the table's words
    end = stop if stop is not None else 1.5 * params.t_end
    run_steps(end, step, "stop" if stop is not None else "1.5 t_end")
    n = round(end / step)
    unit = _native_unit(fmu)
    wanted = [m for m in metrics if m in CALCULATED]
    plan = RunPlan([unit], values=[(0, k, float(v)) for k, v in values.items()],
                   columns=[(0, "a"), *((0, m) for m in wanted)])
    rows = run_plan(plan, n, step)  # RunRefusedError: the FMU's words, the unit made anew
    t = np.arange(n + 1) * step  # the times of _crashpulse, to the bit
    needs_pulse = [m for m in metrics if m not in CALCULATED]
    row = pulse_row(t, rows[:, 1], params.speed, needs_pulse) if needs_pulse else {}
    row.update({m: float(rows[-1, 2 + j]) for j, m in enumerate(wanted)})
    return row


def _native_unit(fmu: str) -> Any:
    import atexit

    from ..fmu.runloop import NativeUnit

    key = ("unit", fmu)
    if key not in _NATIVE:  # extracted and instantiated once per worker process
        _NATIVE[key] = NativeUnit(fmu, "study")
        atexit.register(_NATIVE[key].close)
    return _NATIVE[key]


def _system_native(ssp: str, case: dict[str, Any], metrics: list[str], step: float,
                   stop: float | None) -> dict[str, Any]:
    """``_system`` in the C master: the same checks, scheme and metrics."""
    import atexit

    from ..systems.fast import FastInstances
    from ..systems.plan import DEFAULT_SCHEME
    from ..systems.run import with_overrides
    from ..systems.ssp import read_ssp
    from ..systems.variables import check_values, component_models

    key = ("system", ssp)
    if key not in _NATIVE:  # instantiated once per worker process; reset between cases
        bound = read_ssp(ssp)
        instances = FastInstances({c: _member(ssp, m) for c, m in bound.sources.items()})
        atexit.register(instances.close)
        # The layout follows the components and connections, which no case changes.
        models = component_models(ssp, bound)
        _NATIVE[key] = (bound, instances, _layout(bound, models, ssp), models)
    bound, instances, layout, models = _NATIVE[key]
    values = {k: v for k, v in case.items() if not k.startswith("__")}
    check_values(bound, models, values)
    system, _, _ = with_overrides(bound, values)
    # A refused case comes back as RunRefusedError; the run loop makes the refusing
    # instance anew before the next case.
    notes: list[str] = []
    record = instances.run(system, step=step, stop=stop, scheme=DEFAULT_SCHEME, notes=notes)
    _whole_run(notes)
    return _system_metrics(system, record, metrics, layout)


def case_by_case(model: str) -> Callable[..., dict[str, Any]]:
    """An evaluator that runs a chunk's cases one at a time, each failure its own, with
    the build's case runner (``_case_runner``: native or fmpy)."""
    def evaluate(columns: dict[str, np.ndarray], why: np.ndarray, metrics: list[str],
                 source: Any, step: float, stop: float | None) -> dict[str, Any]:
        size = len(why)
        out = empty_results(size, metrics, why)
        if isinstance(source, (tuple, list)):  # one .ssp per measured pulse
            return _by_pulse(model, source, columns, out, metrics, step, stop)
        with _GUARD:  # not released while this chunk runs on it
            path = _local_file(source)
            _IN_USE[path] = _IN_USE.get(path, 0) + 1
            if isinstance(source, Payload) and source.roles:
                _ROLES[path] = dict(source.roles)
        try:
            return _run_cases(model, path, columns, out, metrics, step, stop)
        finally:
            with _GUARD:
                _IN_USE[path] -= 1
    return evaluate


#: The column of a study over measured pulses that says which one a case runs.
PULSE_COLUMN = "pulse"


def _by_pulse(model: str, sources: Any, columns: dict[str, np.ndarray],
              out: dict[str, Any], metrics: list[str], step: float,
              stop: float | None) -> dict[str, Any]:
    """A chunk of a study over measured pulses: the cases of each pulse run on its own
    .ssp (``sources[pulse]``), the ``pulse`` column taken off their values."""
    which = np.asarray(columns[PULSE_COLUMN]).astype(int)
    rest = {n: v for n, v in columns.items() if n != PULSE_COLUMN}
    for pulse in np.unique(which):
        source = sources[int(pulse)]
        with _GUARD:
            path = _local_file(source)
            _IN_USE[path] = _IN_USE.get(path, 0) + 1
        try:
            _run_cases(model, path, rest, out, metrics, step, stop, only=which == pulse)
        finally:
            with _GUARD:
                _IN_USE[path] -= 1
    return out


def _run_cases(model: str, path: str, columns: dict[str, np.ndarray], out: dict[str, Any],
               metrics: list[str], step: float, stop: float | None,
               only: np.ndarray | None = None) -> dict[str, Any]:
    """The cases of a chunk still ``ok`` in ``out`` (and in ``only``, where given), one at
    a time, into ``out``."""
    run_case = _case_runner(model, path)
    names = list(columns)
    for i in np.flatnonzero(out["ok"] if only is None else out["ok"] & only):
        began = time.perf_counter()
        case = {n: float(columns[n][i]) for n in names}
        try:
            found = run_case(path, case, metrics, step, stop)
        except RUN_FAILURES:
            raise
        except Exception as error:  # noqa: BLE001 - this case's failure, and its alone
            out["ok"][i] = False
            out["messages"][int(i)] = first_line(error)
        else:
            for m in metrics:  # None: the metric is undefined for the case (NaN)
                value = found.get(m)
                out[m][i] = math.nan if value is None else value
            if found.get(UNDEFINED):  # an ok case's message: why a metric has no value
                out["messages"][int(i)] = str(found[UNDEFINED])
        out["seconds"][i] = time.perf_counter() - began
    return out


def release_payload(digest: str) -> bool:
    """Close and remove everything this process made from a study's file (``Payload``
    of that digest): its copy, the FMUs extracted from it and the instances on them.
    Run on every worker when a sweep is over (a long-lived cluster keeps its workers);
    False, and nothing released, when the file is unknown here or a chunk still runs on
    it (another sweep of the same file)."""
    with _GUARD:
        path = _CACHE.get(f"file {digest}")
        if path is None or _IN_USE.get(path):
            return False
        del _CACHE[f"file {digest}"]
        closers: list[Callable[[], Any]] = []
        instance = _CACHE.pop(f"instance {path}", None)
        if instance is not None:
            closers.append(instance.close)
        system = _CACHE.pop(f"system {path}", None)
        if system is not None and system[2] is not None:
            closers.append(system[2].close)  # the instances, before the FMUs they run
        opened = _OPENED.pop(f"system {path}", None)
        if opened is not None:
            closers.append(lambda: opened.__exit__(None, None, None))
        unit = _NATIVE.pop(("unit", path), None)
        if unit is not None:
            closers.append(unit.close)
        native = _NATIVE.pop(("system", path), None)
        if native is not None:
            closers.append(native[1].close)
        _NATIVE.pop(("native", path), None)
        _ROLES.pop(path, None)
        folders = [_NATIVE.pop(("folder", path), None), _FOLDERS.pop(path, None)]
        for close in closers:  # a refused instance may refuse to close: freed anyway
            with contextlib.suppress(Exception):
                close()
        for folder in folders:
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
        return True
