"""Evaluating the cases of a study: what runs on the workers.

A batch of cases goes to one worker process. FMU studies extract the FMU once per worker
and reuse one instance across its cases (reset between cases); closed-form studies
evaluate a whole batch at once with the vectorised inversion. A case that fails (a
parameter out of range, a refused step) comes back with its message and does not stop the
batch.
"""

from __future__ import annotations

import math
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..model.parameters import CALCULATED
from ..model.spec import G_STANDARD

__all__ = ["DIRECT_METRICS", "direct_metrics", "evaluate_batch", "metric_units"]

#: Metrics the closed form gives directly, vectorised (name -> unit): the peak deceleration
#: and delta-V, and every calculated parameter of CrashPulse.
DIRECT_METRICS = {"peak_deceleration": "g", "delta_v": "m/s",
                  **{name: c.unit for name, c in CALCULATED.items()}}


def direct_metrics(inv: Any) -> dict[str, Any]:
    """The ``DIRECT_METRICS`` of a closed-form ``Inversion`` (arrays of its cases)."""
    return {"peak_deceleration": inv.peak_deceleration / G_STANDARD, "delta_v": inv.delta_v,
            **{name: getattr(inv, name) for name in CALCULATED}}

_CACHE: dict[str, Any] = {}  # per worker process: extracted FMUs and open instances
_NATIVE: dict[tuple[str, str], Any] = {}  # the same, for the C run loop


def metric_units(model: str) -> dict[str, str]:
    """Every metric a study of this model can ask for, with its unit."""
    if model.endswith(".ssp"):
        from ..systems.metrics import SYSTEM_METRICS

        return {name: unit for name, (unit, _) in SYSTEM_METRICS.items()}
    from ..closed_form import Inversion
    from ..pulse.metrics import pulse_metrics

    inv = Inversion(1500.0, 13.89, 0.636, 0.157)
    t = np.linspace(0.0, 0.12, 1201)
    rows = {name: unit for name, _, unit, _ in pulse_metrics(t, inv.history(t).a, 13.89).rows()}
    return {**rows, **DIRECT_METRICS}


def _pulse_row(time_s: np.ndarray, accel: np.ndarray, speed: float,
               wanted: list[str]) -> dict[str, Any]:
    from ..pulse.metrics import pulse_metrics

    rows = {name: value for name, value, _, _ in pulse_metrics(time_s, accel, speed).rows()}
    return {name: rows[name] for name in wanted if name in rows}


def _closed_form(cases: list[dict[str, Any]], metrics: list[str],
                 stop: float | None) -> list[dict[str, Any]]:
    from ..closed_form import Inversion
    from ..model.parameters import PARAMETERS

    values = {n: np.array([c.get(n, p.default) for c in cases], dtype=float)
              for n, p in PARAMETERS.items() if n != "g"}
    out: list[dict[str, Any]] = [{} for _ in cases]
    try:
        inv = Inversion(values["mass"], values["speed"], values["x_max"], values["e"])
    except ValueError:
        return [_one_closed_form(c, metrics, stop) for c in cases]  # find who is refused
    direct = direct_metrics(inv)
    for name in metrics:
        if name in direct:
            column = np.broadcast_to(direct[name], values["mass"].shape)
            for row, value in zip(out, column, strict=True):
                row[name] = float(value)
    slow = [m for m in metrics if m not in direct]
    if slow:  # history-based metrics: the pulse, sampled, case by case
        for i, case in enumerate(cases):
            out[i].update(_one_closed_form(case, slow, stop))
    return out


def _one_closed_form(case: dict[str, Any], metrics: list[str],
                     stop: float | None) -> dict[str, Any]:
    from ..closed_form import Inversion
    from ..model.parameters import CrashParameters

    params = CrashParameters(**{k: v for k, v in case.items() if not k.startswith("__")})
    inv = Inversion.from_parameters(params)
    end = stop if stop is not None else 1.5 * params.t_end
    t = np.linspace(0.0, end, max(int(end / 1e-5) + 1, 101))
    row = _pulse_row(t, inv.history(t).a, params.speed, metrics)
    calculated = params.calculated()
    row.update({m: calculated[m] for m in metrics if m in calculated})
    if "peak_deceleration" in metrics and "peak_deceleration" not in row:
        row["peak_deceleration"] = params.peak_deceleration / G_STANDARD
    return row


def _instance(fmu: str) -> Any:
    from ..fmu.host import FmuInstance

    if fmu not in _CACHE:  # extracted once per worker process, reused for every case
        _CACHE[fmu] = FmuInstance(fmu, "study")
    else:
        _CACHE[fmu].reset()
    return _CACHE[fmu]


def _crashpulse(fmu: str, case: dict[str, Any], metrics: list[str], step: float,
                stop: float | None) -> dict[str, Any]:
    from ..model.parameters import CALCULATED, CrashParameters

    # Checked here first: a case out of range fails with the parameter table's message.
    params = CrashParameters(**{k: v for k, v in case.items() if not k.startswith("__")})
    inst = _instance(fmu)
    end = stop if stop is not None else 1.5 * params.t_end
    n = round(end / step)
    t = np.arange(n + 1) * step
    accel = np.empty(n + 1)
    heard = len(inst.messages)
    try:
        inst.initialize(**{k: v for k, v in case.items() if not k.startswith("__")})
        accel[0] = inst.get("a")["a"]
        for i in range(1, n + 1):
            inst.step(step)
            accel[i] = inst.get("a")["a"]
    except Exception as error:  # noqa: BLE001 - reported as the case's failure
        # The FMU said why in its log; a fresh instance serves the next case.
        said = [m.text for m in inst.messages[heard:] if m.status in ("ERROR", "FATAL")]
        _CACHE.pop(fmu).close()
        raise RuntimeError(said[-1] if said else str(error)) from None
    row = _pulse_row(t, accel, params.speed, metrics)
    wanted = [m for m in metrics if m in CALCULATED]
    if wanted:
        row.update(inst.get(*wanted))
    return row


def _system(ssp: str, case: dict[str, Any], metrics: list[str], step: float,
            stop: float | None) -> dict[str, Any]:
    import atexit

    from ..systems.master import SystemInstances, system_fmus
    from ..systems.run import check_overrides, metrics_of, with_overrides

    if ssp not in _CACHE:  # extracted and instantiated once per worker process
        opened = system_fmus(ssp)
        bound, fmus = opened.__enter__()
        atexit.register(opened.__exit__, None, None, None)  # the copy goes with the worker
        _CACHE[ssp] = [bound, fmus, None]
    bound, fmus, instances = _CACHE[ssp]
    if instances is None:
        instances = _CACHE[ssp][2] = SystemInstances(fmus)
        atexit.register(instances.close)  # runs before the copy is removed (last in, first)
    values = {k: v for k, v in case.items() if not k.startswith("__")}
    check_overrides(bound, values)
    system, _, _ = with_overrides(bound, values)
    try:
        record = instances.run(system, step=step, stop=stop, scheme="resolved")
    except Exception:
        # A refused case may leave an instance in error: the next case gets new ones.
        instances.close()
        _CACHE[ssp][2] = None
        raise
    found = metrics_of(system, record)
    return {m: found[m] for m in metrics if m in found}


def _evaluator(model: str, source: str) -> Any:
    """The function that runs one case of ``source``: in the C run loop for native builds
    (``_crashpulse_native``, ``_system_native``), else on fmpy."""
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
    import atexit
    import shutil
    import tempfile

    if ("folder", archive) not in _NATIVE:
        folder = Path(tempfile.mkdtemp(prefix="crashfmu_members_"))
        atexit.register(shutil.rmtree, folder, True)
        _NATIVE[("folder", archive)] = folder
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
    unit = _native_unit(fmu)
    end = stop if stop is not None else 1.5 * params.t_end
    n = round(end / step)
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
    record = instances.run(system, step=step, stop=stop, scheme="resolved")
    found = metrics_of(system, record)
    return {m: found[m] for m in metrics if m in found}


def evaluate_batch(model: str, source: str, batch: list[tuple[str, dict[str, Any]]],
                   metrics: list[str], step: float, stop: float | None
                   ) -> list[dict[str, Any]]:
    """Rows (case id, parameters, metrics, status, message, seconds) for a batch of
    (case id, case) pairs; ``source`` is the FMU or .ssp the study runs."""
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    if model == "closed-form":
        cases = [case for _, case in batch]
        good = [i for i, c in enumerate(cases) if "__error__" not in c]
        results: dict[int, Any] = {}
        try:
            for i, found in zip(good, _closed_form([cases[i] for i in good], metrics, stop),
                                strict=True):
                results[i] = found
        except (ValueError, RuntimeError) as error:
            results = dict.fromkeys(good, error)
        for i, (cid, case) in enumerate(batch):
            rows.append(_row(cid, case, results.get(i, ValueError(case.get("__error__")))))
    else:
        for cid, case in batch:
            if "__error__" in case:
                rows.append(_row(cid, case, ValueError(case["__error__"])))
                continue
            try:
                found = _evaluator(model, source)(source, case, metrics, step, stop)
            except Exception as error:  # noqa: BLE001 - a failed case is a result too
                rows.append(_row(cid, case, error))
            else:
                rows.append(_row(cid, case, found))
    seconds = (time.perf_counter() - started) / max(len(batch), 1)
    for row in rows:
        row["seconds"] = seconds
    return rows


def _row(cid: str, case: dict[str, Any], found: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"case_id": cid}
    row.update({k: v for k, v in case.items() if not k.startswith("__")})
    if isinstance(found, BaseException):
        text = str(found) or type(found).__name__
        row.update(status="failed", message=text.splitlines()[0][:500])
    else:
        row.update({k: (math.nan if v is None else float(v)) for k, v in found.items()})
        row.update(status="ok", message="")
    return row


def evaluate_columns(columns: dict[str, np.ndarray], why: np.ndarray,
                     metrics: list[str]) -> dict[str, Any]:
    """A chunk of a closed-form study, vectorised: the metrics the closed form gives
    directly (``DIRECT_METRICS``) for every case at once, and for each case its status and
    message (a parameter out of range fails that case alone, in the table's words)."""
    from ..closed_form import Inversion
    from ..model.parameters import PARAMETERS
    from ..model.spec import allowed, out_of_range_message

    size = len(why)
    values = {n: np.broadcast_to(np.asarray(columns.get(n, p.default), dtype=float), (size,))
              for n, p in PARAMETERS.items() if n != "g"}
    message = np.array(why, dtype=object)
    ok = message == ""
    for name, p in PARAMETERS.items():
        if name == "g":
            continue
        v = values[name]
        bad = ok & ~allowed(p, v)
        for i in np.flatnonzero(bad):
            message[i] = out_of_range_message(name, float(v[i]), PARAMETERS)
        ok &= ~bad
    safe = {n: np.where(ok, v, PARAMETERS[n].default) for n, v in values.items()}
    inv = Inversion(safe["mass"], safe["speed"], safe["x_max"], safe["e"])
    direct = direct_metrics(inv)
    out: dict[str, Any] = {m: np.where(ok, np.broadcast_to(direct[m], (size,)), np.nan)
                           for m in metrics}
    out["ok"] = ok  # the status, as a mask; the messages of the failed cases by index
    out["messages"] = {int(i): str(message[i]) for i in np.flatnonzero(~ok)}
    return out
