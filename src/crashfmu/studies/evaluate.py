"""Evaluating the cases of a study: what runs on the workers.

A chunk of cases goes to one worker process as columns of parameter values, and comes
back as columns: each metric as a float array, each case's status as a mask, the messages
of the cases that failed by index, and the seconds each case took (``evaluate_chunk``).
Each model has its evaluator, one function over a whole chunk (``EVALUATORS``):

- the closed form, for the metrics it gives directly (``DIRECT_METRICS``): vectorised over
  the chunk, no case ever a Python object;
- the closed form with a metric of the pulse's history (the OLC): the direct metrics
  vectorised, the history case by case;
- a CrashPulse FMU: extracted once per worker process, one instance reused across its
  cases (reset between them); a native build runs each case in the C run loop;
- a system (.ssp): its FMUs extracted and instantiated once per worker process (a native
  build's in the C master).

Two kinds of failure are kept apart. A **case failure** (the model refuses the case's
parameters, the FMU refuses a step) is that case's result: it fails alone, with the
model's message, and is stored. A **run failure** (a file missing on the worker, a worker
out of memory) is not a property of the case: it is raised out of the chunk, so that
nothing of the chunk is stored and a rerun tries again.

The FMU or .ssp comes as a ``Payload`` (its bytes, sent by the client to every worker) or
as an absolute path, checked on the worker; never a path relative to the client.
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

from ..errors import FmuRefused
from ..model.parameters import CALCULATED, PARAMETERS
from ..model.spec import G_STANDARD, allowed, out_of_range_message

__all__ = ["CLOSED_FORM", "DIRECT_METRICS", "EVALUATORS", "RUN_FAILURES", "Payload",
           "direct_metrics", "evaluate_batch", "evaluate_chunk", "evaluate_columns",
           "metric_units", "release_payload"]

#: The closed-form model of studies: CrashPulse's parameters, evaluated by the closed form.
CLOSED_FORM = "closed-form"

#: Metrics the closed form gives directly, vectorised (name -> unit): the peak deceleration
#: and delta-V, and every calculated parameter of CrashPulse.
DIRECT_METRICS = {"peak_deceleration": "g", "delta_v": "m/s",
                  **{name: c.unit for name, c in CALCULATED.items()}}

#: Errors that say the run, not the case, went wrong: raised out of a chunk, never stored.
RUN_FAILURES: tuple[type[BaseException], ...] = (OSError, ImportError, MemoryError)

_CACHE: dict[str, Any] = {}  # per worker process: files, extracted FMUs, open instances
_NATIVE: dict[tuple[str, str], Any] = {}  # the same, for the C run loop
_FOLDERS: dict[str, Path] = {}  # the study's file on this worker -> the folder it is in
_OPENED: dict[str, Any] = {}  # "system PATH" -> its FMUs' extraction (a context manager)
_IN_USE: dict[str, int] = {}  # the study's file -> chunks running on it now
_GUARD = threading.RLock()  # a worker's tasks and release_payload run in other threads


def direct_metrics(inv: Any) -> dict[str, Any]:
    """The ``DIRECT_METRICS`` of a closed-form ``Inversion`` (arrays of its cases)."""
    return {"peak_deceleration": inv.peak_deceleration / G_STANDARD, "delta_v": inv.delta_v,
            **{name: getattr(inv, name) for name in CALCULATED}}


def metric_units(model: str) -> dict[str, str]:
    """Every metric a study of this model can ask for, with its unit."""
    if model.endswith(".ssp"):
        from ..systems.metrics import SYSTEM_METRICS

        return {name: unit for name, (unit, _) in SYSTEM_METRICS.items()}
    return {**_pulse_metric_units(), **DIRECT_METRICS}


def _pulse_metric_units() -> dict[str, str]:
    if "pulse units" not in _CACHE:  # the metrics of a pulse, from one pulse of the table
        from ..paper.closed_form import Inversion
        from ..pulse.metrics import pulse_metrics

        inv = Inversion(1500.0, 13.89, 0.636, 0.157)
        t = np.linspace(0.0, 0.12, 1201)
        _CACHE["pulse units"] = {name: unit for name, _, unit, _
                                 in pulse_metrics(t, inv.history(t).a, 13.89).rows()}
    return dict(_CACHE["pulse units"])


@dataclass(frozen=True)
class Payload:
    """A file the workers need, sent as its bytes: it works on any cluster, whatever the
    workers' machines and working directories. Written once per worker process."""

    name: str
    data: bytes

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


# -- the evaluators: (columns, why, metrics, source, step, stop) -> a chunk's results ------

def _empty(size: int, metrics: list[str], why: np.ndarray) -> dict[str, Any]:
    ok = np.asarray(why == "", dtype=bool)
    return {**{m: np.full(size, np.nan) for m in metrics}, "ok": ok,
            "messages": {int(i): str(why[i]) for i in np.flatnonzero(~ok)},
            "seconds": np.full(size, np.nan)}


def _crash_values(columns: dict[str, np.ndarray], size: int) -> dict[str, np.ndarray]:
    return {n: np.broadcast_to(np.asarray(columns.get(n, p.default), dtype=float), (size,))
            for n, p in PARAMETERS.items()}


def _closed_form(columns: dict[str, np.ndarray], why: np.ndarray, metrics: list[str],
                 source: Any, step: float, stop: float | None) -> dict[str, Any]:
    """The closed form: the direct metrics vectorised over the chunk (a value out of range
    fails its case alone, in the parameter table's words); a metric of the pulse's history
    case by case, on the closed form sampled at 1e-5 s."""
    from ..paper.closed_form import Inversion

    started = time.perf_counter()
    size = len(why)
    out = _empty(size, metrics, why)
    ok, messages = out["ok"], out["messages"]
    values = _crash_values(columns, size)
    for name, p in PARAMETERS.items():
        if name == "g":
            continue
        bad = ok & ~allowed(p, values[name])
        for i in np.flatnonzero(bad):
            messages[int(i)] = out_of_range_message(name, float(values[name][i]), PARAMETERS)
        ok &= ~bad
    # Each value may be allowed while together they leave float range (mass = 1e308 at
    # 14 m/s: k overflows): that case fails alone, in the parameter table's words.
    from ..paper.closed_form import unrepresentable

    overflow = ok & unrepresentable(values["mass"], values["speed"], values["x_max"],
                                    values["e"])
    for i in np.flatnonzero(overflow):
        messages[int(i)] = _representable_message(
            *(float(values[n][i]) for n in ("mass", "speed", "x_max", "e")))
    ok &= ~overflow
    safe = values if ok.all() else {n: np.where(ok, v, PARAMETERS[n].default)
                                    for n, v in values.items()}
    direct = direct_metrics(Inversion(safe["mass"], safe["speed"], safe["x_max"], safe["e"]))
    for m in metrics:
        if m in direct:
            column = np.broadcast_to(np.asarray(direct[m], dtype=float), (size,))
            out[m] = column if ok.all() else np.where(ok, column, np.nan)
    history = [m for m in metrics if m not in direct]
    if not history:
        out["seconds"] = np.full(size, (time.perf_counter() - started) / max(size, 1))
        return out
    for i in np.flatnonzero(ok):
        began = time.perf_counter()
        try:
            inv = Inversion(*(float(safe[n][i]) for n in ("mass", "speed", "x_max", "e")))
            end = stop if stop is not None else 1.5 * float(inv.t_end)
            samples = _run_steps(end, _HISTORY_STEP, "1.5 t_end", "the closed form's "
                                 "sampling interval", "a metric of the history needs a "
                                 "shorter crash (t_end)") + 1
            t = np.linspace(0.0, end, max(samples, 101))
            found = _pulse_row(t, inv.history(t).a, float(safe["speed"][i]), history)
        except RUN_FAILURES:
            raise
        except Exception as error:  # noqa: BLE001 - this case's failure, and its alone
            ok[i] = False
            messages[int(i)] = _first_line(error)
            continue
        for m in history:
            out[m][i] = found.get(m, math.nan)
        out["seconds"][i] = time.perf_counter() - began
    return out


def _representable_message(mass: float, speed: float, x_max: float, e: float) -> str:
    from ..model.parameters import check_representable

    try:
        check_representable(mass, speed, x_max, e)
    except ValueError as error:
        return str(error)
    return (f"mass = {mass!r} kg, speed = {speed!r} m/s, x_max = {x_max!r} m and e = "
            f"{e!r} together leave floating-point range")


_HISTORY_STEP = 1e-5  # the closed form's histories are sampled at 10 us [s]


def _run_steps(end: float, step: float, end_name: str, step_name: str = "step",
               hint: str = "give the study a larger step, or a stop") -> int:
    """The steps of one run to ``end`` [s] at ``step`` [s], refused as the case's failure
    when more than a run may take (``MAX_STEPS_PER_RUN``, as ``crashfmu system``)."""
    from ..errors import InputError
    from ..systems.master import MAX_STEPS_PER_RUN

    steps = end / step
    if not steps <= MAX_STEPS_PER_RUN:
        raise InputError(f"{end_name} = {end:g} s at {step_name} {step:g} s is {steps:,.0f} "
                         f"steps, more than the {MAX_STEPS_PER_RUN:,} a run may take; "
                         f"{hint}")
    return int(end / step)


def _pulse_row(time_s: np.ndarray, accel: np.ndarray, speed: float,
               wanted: list[str]) -> dict[str, float]:
    from ..pulse.metrics import pulse_metrics

    rows = {name: value for name, value, _, _ in pulse_metrics(time_s, accel, speed).rows()}
    return {name: math.nan if rows.get(name) is None else float(rows[name])  # type: ignore[arg-type]
            for name in wanted}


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
    _run_steps(end, step, "stop" if stop is not None else "1.5 t_end")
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
    row = _pulse_row(t, accel, params.speed, [m for m in metrics if m not in CALCULATED])
    wanted = [m for m in metrics if m in CALCULATED]
    if wanted:
        row.update(inst.get(*wanted))
    return row


def _system(ssp: str, case: dict[str, float], metrics: list[str], step: float,
            stop: float | None) -> dict[str, Any]:
    import atexit

    from ..systems.master import SystemInstances, system_fmus
    from ..systems.plan import DEFAULT_SCHEME
    from ..systems.run import check_overrides, metrics_of, with_overrides

    key = f"system {ssp}"
    if key not in _CACHE:  # extracted and instantiated once per worker process
        opened = system_fmus(ssp)
        bound, fmus = opened.__enter__()
        atexit.register(opened.__exit__, None, None, None)  # the copy goes with the worker
        _CACHE[key] = [bound, fmus, None]
        _OPENED[key] = opened  # closed by release_payload when the sweep is over
    bound, fmus, instances = _CACHE[key]
    if instances is None:
        instances = _CACHE[key][2] = SystemInstances(fmus)
        atexit.register(instances.close)  # runs before the copy is removed (last in, first)
    check_overrides(bound, case)
    system, _, _ = with_overrides(bound, case)
    try:
        record = instances.run(system, step=step, stop=stop, scheme=DEFAULT_SCHEME)
    except Exception:
        # A refused case may leave an instance in error: the next case gets new ones.
        instances.close()
        _CACHE[key][2] = None
        raise
    found = metrics_of(system, record)
    return {m: found[m] for m in metrics if m in found}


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
    _run_steps(end, step, "stop" if stop is not None else "1.5 t_end")
    n = round(end / step)
    unit = _native_unit(fmu)
    wanted = [m for m in metrics if m in CALCULATED]
    plan = RunPlan([unit], values=[(0, k, float(v)) for k, v in values.items()],
                   columns=[(0, "a"), *((0, m) for m in wanted)])
    rows = run_plan(plan, n, step)  # RunRefusedError: the FMU's words, the unit made anew
    t = np.arange(n + 1) * step  # the times of _crashpulse, to the bit
    needs_pulse = [m for m in metrics if m not in CALCULATED]
    row = _pulse_row(t, rows[:, 1], params.speed, needs_pulse) if needs_pulse else {}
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
    from ..systems.run import check_overrides, metrics_of, with_overrides
    from ..systems.ssp import read_ssp

    key = ("system", ssp)
    if key not in _NATIVE:  # instantiated once per worker process; reset between cases
        bound = read_ssp(ssp)
        instances = FastInstances({c: _member(ssp, m) for c, m in bound.sources.items()})
        atexit.register(instances.close)
        _NATIVE[key] = (bound, instances)
    bound, instances = _NATIVE[key]
    values = {k: v for k, v in case.items() if not k.startswith("__")}
    check_overrides(bound, values)
    system, _, _ = with_overrides(bound, values)
    # A refused case comes back as RunRefusedError; the run loop makes the refusing
    # instance anew before the next case.
    record = instances.run(system, step=step, stop=stop, scheme=DEFAULT_SCHEME)
    found = metrics_of(system, record)
    return {m: found[m] for m in metrics if m in found}




def _case_by_case(model: str) -> Callable[..., dict[str, Any]]:
    """An evaluator that runs a chunk's cases one at a time, each failure its own, with
    the build's case runner (``_case_runner``: native or fmpy)."""
    def evaluate(columns: dict[str, np.ndarray], why: np.ndarray, metrics: list[str],
                 source: Any, step: float, stop: float | None) -> dict[str, Any]:
        size = len(why)
        out = _empty(size, metrics, why)
        with _GUARD:  # not released while this chunk runs on it
            path = _local_file(source)
            _IN_USE[path] = _IN_USE.get(path, 0) + 1
        try:
            return _run_cases(model, path, columns, out, metrics, step, stop)
        finally:
            with _GUARD:
                _IN_USE[path] -= 1
    return evaluate


def _run_cases(model: str, path: str, columns: dict[str, np.ndarray], out: dict[str, Any],
               metrics: list[str], step: float, stop: float | None) -> dict[str, Any]:
    """The cases of a chunk still ``ok`` in ``out``, one at a time, into ``out``."""
    run_case = _case_runner(model, path)
    names = list(columns)
    for i in np.flatnonzero(out["ok"]):
        began = time.perf_counter()
        case = {n: float(columns[n][i]) for n in names}
        try:
            found = run_case(path, case, metrics, step, stop)
        except RUN_FAILURES:
            raise
        except Exception as error:  # noqa: BLE001 - this case's failure, and its alone
            out["ok"][i] = False
            out["messages"][int(i)] = _first_line(error)
        else:
            for m in metrics:  # None: the metric is undefined for the case (NaN)
                value = found.get(m)
                out[m][i] = math.nan if value is None else value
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
        folders = [_NATIVE.pop(("folder", path), None), _FOLDERS.pop(path, None)]
        for close in closers:  # a refused instance may refuse to close: freed anyway
            with contextlib.suppress(Exception):
                close()
        for folder in folders:
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
        return True


def _first_line(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return text.splitlines()[0][:500]


#: The evaluator of each kind of model: "closed-form", "CrashPulse", "system" (any .ssp).
#: Each takes a chunk as columns and gives its results as columns (``evaluate_chunk``).
EVALUATORS: dict[str, Callable[..., dict[str, Any]]] = {
    CLOSED_FORM: _closed_form,
    "CrashPulse": _case_by_case("CrashPulse"),
    "system": _case_by_case("system.ssp"),
}


def evaluate_chunk(model: str, source: Payload | str, columns: dict[str, np.ndarray],
                   why: np.ndarray, metrics: list[str], step: float,
                   stop: float | None) -> dict[str, Any]:
    """A chunk of a study's cases, evaluated by its model's evaluator.

    Parameters
    ----------
    model : the study's model (``CrashPulse``, ``closed-form``, ``NAME.ssp``).
    source : the FMU or .ssp (a ``Payload`` or an absolute path); unused by the closed form.
    columns : parameter values, one array per parameter, one entry per case [SI].
    why : per case, the reason it cannot run ("" when it can), from the study's layout.
    metrics : the metrics to compute; step, stop : the FMU step and end of run [s].

    Returns
    -------
    dict with each metric (float array, NaN where failed), ``ok`` (bool array),
    ``messages`` ({index: message} of the failed cases) and ``seconds`` (per case).

    Raises
    ------
    OSError, ImportError, MemoryError
        a run failure (``RUN_FAILURES``): nothing of the chunk is a result.
    """
    _hold_for_tests()
    kind = "system" if model.endswith(".ssp") else model
    return EVALUATORS[kind](columns, why, metrics, source, step, stop)


#: For the tests of interruption only: a folder that holds each chunk, before it is
#: evaluated, until the chunk takes a ticket there (removes a file ``ticket-*``) or the
#: folder holds ``open``; a process holding a chunk says so with a file ``held-PID``. A
#: test so lets exactly the chunks it wants finish, and then interrupts the run (or kills
#: a process it knows is mid-chunk) while every other chunk is still at work, whatever
#: the machine's speed. Unset (always, outside those tests), nothing is held.
HOLD_ENV = "CRASHFMU_TEST_HOLD_CHUNKS"
#: The longest a chunk is held [s]; then the hold opens for every chunk: a test that never
#: lets its chunks go fails in this time, it does not hang the suite.
HOLD_TIMEOUT = 60.0


def _hold_for_tests() -> None:
    folder = os.environ.get(HOLD_ENV)
    if not folder:
        return
    gate = Path(folder)
    deadline = time.monotonic() + HOLD_TIMEOUT
    said = False
    while time.monotonic() < deadline:
        if (gate / "open").exists():
            return
        for ticket in sorted(gate.glob("ticket-*")):
            with contextlib.suppress(FileNotFoundError):  # another worker took it first
                ticket.unlink()
                return
        if not said:
            (gate / f"held-{os.getpid()}").touch()
            said = True
        time.sleep(0.01)  # a look at the folder every 10 ms, until let go
    (gate / "open").touch()


def evaluate_columns(columns: dict[str, np.ndarray], why: np.ndarray,
                     metrics: list[str]) -> dict[str, Any]:
    """A closed-form chunk of ``DIRECT_METRICS`` (``evaluate_chunk`` of the closed form)."""
    return _closed_form(columns, why, metrics, None, 0.0, None)


def evaluate_batch(model: str, source: Payload | str,
                   batch: list[tuple[Any, dict[str, float]]], metrics: list[str],
                   step: float, stop: float | None) -> list[dict[str, Any]]:
    """A few cases as rows, for a test or a notebook: (case id, parameters) pairs in, a
    dict per case out (``case_id``, the parameters, the metrics, ``status``, ``message``,
    ``seconds``). Studies use ``evaluate_chunk``, whose columns never become rows."""
    rows = []
    for cid, case in batch:  # each a chunk of its own: cases may set different parameters
        columns = {n: np.array([float(v)]) for n, v in case.items()}
        found = evaluate_chunk(model, source, columns, np.array([""], dtype=object),
                               metrics, step, stop)
        ok = bool(found["ok"][0])
        rows.append({"case_id": cid, **{n: float(v) for n, v in case.items()},
                     **{m: float(found[m][0]) for m in metrics},
                     "status": "ok" if ok else "failed",
                     "message": "" if ok else found["messages"][0],
                     "seconds": float(found["seconds"][0])})
    return rows
