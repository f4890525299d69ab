"""The project's own co-simulation master in Python (on fmpy's ``FMU2Slave``), and libcosim.

Both run a ``SystemDefinition`` at a fixed communication step and return the same record:
``time`` and the columns the system records (``record_columns``), so that one comparison
serves both. The master knows no model: what to record comes from the system, and the order
of evaluation from the connections and the FMUs' declared output dependencies.

The plan of a run (order of stepping, exchanges before and after each step per scheme,
recorded columns) is made once by ``crashfmu.systems.plan.plan_run``; this master interprets
it, and the C master (``crashfmu.systems.fast``) hands the same plan to the run loop.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import warnings
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FmuRefused, InputError, require_extra
from ..fmu.host import refused_call
from .plan import (
    DEFAULT_SCHEME,
    SCHEMES,
    Coupling,
    Exchange,
    coupling,
    plan_run,
    record_columns,
)
from .ssp import SystemDefinition, read_ssp

__all__ = ["DEFAULT_SCHEME", "MAX_STEPS_PER_RUN", "SCHEMES", "Coupling", "SystemInstances",
           "coupling", "record_columns", "run_fmpy", "run_libcosim", "run_python_master",
           "system_fmus"]


#: The most communication steps of one run (of a system, or of a study's case): 5e6 steps
#: of a few recorded columns is already a few hundred MB of history.
MAX_STEPS_PER_RUN = 5_000_000


def _steps(step: float, stop: float) -> int:
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"step = {step!r} s is not allowed: the communication step must be "
                         f"a finite number > 0 s")
    if not (stop > 0 and math.isfinite(stop)):
        raise InputError(f"stop = {stop!r} s is not allowed: it must be a finite number > 0 s")
    n = round(stop / step)
    if n < 1 or n > MAX_STEPS_PER_RUN:
        raise InputError(f"stop / step = {stop / step:.3g} steps: between 1 and "
                         f"{MAX_STEPS_PER_RUN:,}, please")
    return n


@contextmanager
def system_fmus(ssp: str | Path) -> Iterator[tuple[SystemDefinition, dict[str, Path]]]:
    """The system of a .ssp and its FMUs, extracted into a temporary folder.

    Each FMU is read from the component's ``source`` (a name inside the archive, checked by
    ``read_ssp``), checked as an FMU (``crashfmu.archive.fmu_description``: its members,
    sizes and model identifier) and written under the folder where
    ``safe_member_path`` puts it: nothing lands outside. InputError for an archive that is
    not an SSP, a source that is missing or no FMU.
    """
    from ..archive import fmu_description, open_archive, read_member, safe_member_path

    system = read_ssp(ssp)
    if not zipfile.is_zipfile(ssp):
        raise InputError(f"{ssp}: is not an SSP archive; a system runs from a .ssp (a zip "
                         f"of SystemStructure.ssd and the FMUs its components name)")
    folder = Path(tempfile.mkdtemp(prefix="crashfmu_ssp_"))
    try:
        with open_archive(ssp, str(ssp)) as archive:
            paths = {}
            for component, source in system.sources.items():
                target = safe_member_path(folder, source, str(ssp))
                data = read_member(archive, source, str(ssp), f"{component}'s FMU")
                fmu_description(data, f"{ssp}: {component}'s FMU {source}")
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
                paths[component] = target
        yield system, paths
    finally:
        shutil.rmtree(folder, ignore_errors=True)


class SystemInstances:
    """One instance of each component, kept open for many runs (reset between them): a
    study's worker extracts and instantiates each FMU once."""

    def __init__(self, fmus: dict[str, Path]) -> None:
        from ..fmu.host import FmuInstance, direct_dependencies

        self.components: dict[str, FmuInstance] = {}
        try:
            for name, path in fmus.items():
                self.components[name] = FmuInstance(path, name)
        except Exception:
            self.close()
            raise
        self.dependencies = {name: direct_dependencies(path) for name, path in fmus.items()}
        self.used = False

    def run(self, system: SystemDefinition, *, step: float | None = None,
            stop: float | None = None, scheme: str = DEFAULT_SCHEME) -> np.ndarray:
        """``run_python_master`` on these instances (fmi2Reset first, after the first run)."""
        if self.used:
            for comp in self.components.values():
                comp.reset()
        self.used = True
        return _run(system, self, step, stop, scheme)

    def close(self) -> None:
        """Free every instance (once: a second call does nothing)."""
        components, self.components = self.components, {}
        for comp in components.values():
            comp.close()


def run_python_master(system: SystemDefinition, fmus: dict[str, Path], *,
                      step: float | None = None, stop: float | None = None,
                      scheme: str = DEFAULT_SCHEME) -> np.ndarray:
    """Run the system with the project's master, in Python, stepping each FMU through
    fmpy's ``FMU2Slave`` (the ``fmpy`` engine); return its record (``time`` and the
    system's recorded columns, SI units).

    ``fmus`` maps each component to its .fmu. Raises InputError for a bad step, stop or
    scheme or an algebraic loop; ``FmuRefused`` (the component, the FMI call, the FMU's
    message) when an FMU refuses a bound value or a call.
    """
    instances = SystemInstances({name: fmus[name] for name in system.components})
    try:
        return instances.run(system, step=step, stop=stop, scheme=scheme)
    finally:
        instances.close()


def run_fmpy(system: SystemDefinition, fmus: dict[str, Path], *, step: float | None = None,
             stop: float | None = None, scheme: str = DEFAULT_SCHEME) -> np.ndarray:
    """``run_python_master``, under its old name (which named our master after fmpy):
    accepted with a DeprecationWarning until 0.3."""
    warnings.warn("crashfmu.systems.master.run_fmpy is now run_python_master (the "
                  "project's own master, on fmpy's FMU2Slave); run_fmpy goes in 0.3",
                  DeprecationWarning, stacklevel=2)
    return run_python_master(system, fmus, step=step, stop=stop, scheme=scheme)


def _links(comps: dict[str, Any], connections: Exchange) -> list[Any]:
    """Connections grouped by source component: (its slave, the references read in one
    call, and where each value goes)."""
    grouped: dict[str, tuple[Any, list[int], list[tuple[Any, int]]]] = {}
    for (a, av), (b, bv) in connections:
        _, refs, targets = grouped.setdefault(a, (comps[a].slave, [], []))
        refs.append(comps[a].ref(av))
        targets.append((comps[b].slave, comps[b].ref(bv)))
    return list(grouped.values())


def _run(system: SystemDefinition, instances: SystemInstances, step: float | None,
         stop: float | None, scheme: str) -> np.ndarray:
    """Interpret the plan of ``system`` (``plan_run``) on fmpy's instances."""
    comps = instances.components
    outputs = {c: [name for name, v in comp.variables.items() if v.causality == "output"]
               for c, comp in comps.items()}
    plan = plan_run(system, instances.dependencies, outputs, scheme)
    h = system.step_size if step is None else step
    n = _steps(h, system.stop_time if stop is None else stop)
    for name, comp in comps.items():
        comp.initialize_checked(system.bound(name))
    initial = [_links(comps, exchange) for exchange in plan.initial]
    before = [_links(comps, exchange) for exchange in plan.before]
    after = [_links(comps, exchange) for exchange in plan.after]
    columns = plan.columns
    # One get call per component and type for what is recorded: each FMI call through
    # fmpy costs some microseconds, whatever it reads. An Integer (a phase) is read as one.
    recorded = []
    for name, comp in comps.items():
        for kind in ("Real", "Integer"):
            mine = [col for col, (c, v) in columns.items() if c == name
                    and (_type_of(comp, v) == "Integer") == (kind == "Integer")]
            if mine:
                read = comp.slave.getReal if kind == "Real" else comp.slave.getInteger
                recorded.append((read, [comp.ref(columns[col][1]) for col in mine], mine))
    out = np.empty(n + 1, dtype=[("time", np.float64)] + [(c, np.float64) for c in columns])

    def exchange(links: list[Any]) -> None:
        # Every value is read before any is set: setting a feedthrough's inputs first would
        # change what it outputs within the same exchange.
        values = [src.getReal(srefs) for src, srefs, _ in links]
        incoming: dict[Any, tuple[list[int], list[float]]] = {}
        for (_, _, targets), read in zip(links, values, strict=True):
            for value, (dst, dref) in zip(read, targets, strict=True):
                refs, vals = incoming.setdefault(dst, ([], []))
                refs.append(dref)
                vals.append(value)
        for dst, (refs, vals) in incoming.items():  # one setReal per destination
            dst.setReal(refs, vals)

    def record(i: int, t: float) -> None:
        out["time"][i] = t
        for read, refs, names in recorded:
            for col, value in zip(names, read(refs), strict=True):
                out[col][i] = value

    heard = {name: len(comp.messages) for name, comp in comps.items()}
    slaves = [comps[c].slave for c in plan.order]
    i = 0
    try:
        for links in initial:
            exchange(links)
        record(0, 0.0)
        t = 0.0
        for i in range(1, n + 1):
            for links in before:
                exchange(links)
            for slave in slaves:
                slave.doStep(t, h)
            for links in after:
                exchange(links)
            t = i * h
            record(i, t)
    except Exception as error:
        call = refused_call(error)
        if call is None:
            raise
        refusing = _refusing(error, comps)
        if refusing is None:
            raise
        # Rows 0 .. i - 1 were recorded before the refusal.
        raise comps[refusing].refused(call, heard[refusing], rows=i) from None
    return out


def _refusing(error: BaseException, comps: dict[str, Any]) -> str | None:
    """The component whose fmpy slave raised ``error``: the ``self`` of the frame in
    which fmpy raised it (fmpy's exception names the call, not the instance)."""
    slaves = {id(comp.slave): name for name, comp in comps.items()}
    tb = error.__traceback__
    found = None
    while tb is not None:
        owner = tb.tb_frame.f_locals.get("self")
        if id(owner) in slaves and owner is comps[slaves[id(owner)]].slave:
            found = slaves[id(owner)]
        tb = tb.tb_next
    return found


def _type_of(comp: Any, variable: str) -> str:
    """A variable's FMI type ("Real" for one the FMU lacks: ``ref`` then says so)."""
    found = comp.variables.get(variable)
    return "Real" if found is None else str(found.type)


def run_libcosim(ssp: str | Path, *, step: float | None = None, stop: float | None = None,
                 overrides: dict[str, float] | None = None) -> np.ndarray:
    """Run a .ssp with libcosim (its bindings applied by libcosim itself); ``overrides``
    ("component.param" -> value) are set as initial values on top. Returns the same record
    as ``run_python_master`` from the first communication point on (libcosim shows nothing before
    its first step).

    libcosim counts time in whole nanoseconds: a step that rounds to 0 ns is refused here
    (libcosim itself accepts it and crashes on the next call). An FMU that refuses its
    bound values aborts the process inside libcosim (a C++ exception through its C API),
    so each component is first initialised with them in an instance of our own
    (``FmuInstance.initialize_checked``): ``FmuRefused``, with the component and the call,
    as on the other engines. A step libcosim could not take is ``FmuRefused`` with the
    component libcosim names, ``fmi2DoStep`` and libcosim's message (the FMU's own words
    within it), and the rows taken before it in ``rows``; a bound value that does not read
    back after the first step (a binding libcosim did not apply) is ``FmuRefused`` with
    the component and ``fmi2SetReal``, the call that sets it.
    """
    require_extra("libcosim", "the libcosim engine (the fmpy and native engines need no extra)")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    system = read_ssp(ssp)
    h = system.step_size if step is None else step
    if h > 0 and round(h * 1e9) < 1:
        raise InputError(f"step = {h!r} s is {h * 1e9:.3g} ns: libcosim steps in whole "
                         f"nanoseconds, so it must be at least 1e-9 s")
    n = _steps(h, system.stop_time if stop is None else stop)
    step_ns = round(h * 1e9)
    _check_initialisation(ssp, system.with_parameters(dict(overrides or {})))
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=step_ns)
    index = {name: execution.slave_index_from_instance_name(name)
             for name in system.components}
    variables = {name: {v.name.decode(): v for v in execution.slave_variables(i)}
                 for name, i in index.items()}
    refs = {name: {n: v.reference for n, v in found.items()}
            for name, found in variables.items()}
    for key, value in (overrides or {}).items():
        component, _, param = key.partition(".")
        execution.real_initial_value(index[component], refs[component][param], float(value))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    outputs = {c: [n for n, v in found.items() if _is_output(v)]
               for c, found in variables.items()}
    columns = record_columns(system, outputs)
    # libcosim initialises its FMUs in the first step and shows nothing before it: the
    # record starts at the first communication point, t = step.
    out = np.empty(n, dtype=[("time", np.float64)] + [(c, np.float64) for c in columns])
    # One observer call per component and type for all that is recorded from it (an
    # Integer output, such as CrashPulse's phase, through the Integer call).
    wanted = [(index[c], reader, [refs[c][v] for cc, v in columns.values()
                                  if cc == c and _is_integer(variables[c][v]) == integer],
               [col for col, (cc, v) in columns.items()
                if cc == c and _is_integer(variables[c][v]) == integer])
              for c in system.components
              for integer, reader in ((False, observer.last_real_values),
                                      (True, observer.last_integer_values))]
    for i in range(n):
        if not execution.step():
            from libcosimpy._internal import get_last_error_message

            said = str(get_last_error_message()).strip()
            component, detail = _refusing_component(said, tuple(system.components))
            where = f"libcosim could not take step {i + 1} (t = {i * h:g} s)"
            raise FmuRefused(f"{component}: {where}: {detail}" if component else
                             f"{where}: {said}", component=component, call="fmi2DoStep",
                             rows=i)
        out["time"][i] = (i + 1) * step_ns * 1e-9
        for slave, reader, vrs, names in wanted:
            if vrs:
                for col, value in zip(names, reader(slave, vrs), strict=True):
                    out[col][i] = value
        if i == 0:  # initialised now: every bound value must read back
            for key, value in {**system.parameters, **(overrides or {})}.items():
                component, _, param = key.partition(".")
                got = observer.last_real_values(index[component], [refs[component][param]])[0]
                if got != float(value):
                    # libcosim sets a bound value before initialisation (fmi2SetReal);
                    # one it did not apply (a binding where it reads none) gives a run of
                    # other parameters than the system's, so none is returned.
                    raise FmuRefused(f"{component}: {param} reads {got!r} in libcosim, not "
                                     f"the bound {value!r}: the binding did not take "
                                     f"(libcosim applies the ParameterBindings of each "
                                     f"component)", component=component, call="fmi2SetReal")
    return out


def _refusing_component(said: str, components: tuple[str, ...]) -> tuple[str, str]:
    """The component that libcosim's error message ``said`` blames (libcosim writes
    ``Simulation error: <instance>: <what it said>``) and the rest of the message; ("",
    ``said``) when it names none of ``components`` (the message is libcosim's, so its
    name is taken only when it is one of the system's own)."""
    rest = said.removeprefix("Simulation error: ")
    for name in sorted(components, key=len, reverse=True):  # "belt2" before "belt"
        if rest.startswith(f"{name}: "):
            return name, rest[len(name) + 2:]
    return "", said


def _check_initialisation(ssp: str | Path, system: SystemDefinition) -> None:
    """Initialise each component of the .ssp once with its bound values, in an instance of
    our own, and free it: ``FmuRefused`` for the first that refuses them."""
    from ..fmu.host import FmuInstance

    with system_fmus(ssp) as (_, fmus):
        for name in system.components:
            with FmuInstance(fmus[name], name) as instance:
                instance.initialize_checked(system.bound(name))


def _is_integer(variable: Any) -> bool:
    from libcosimpy.CosimEnums import CosimVariableType

    return bool(int(variable.type) == CosimVariableType.INTEGER.value)


def _is_output(variable: Any) -> bool:
    from libcosimpy.CosimEnums import CosimVariableCausality

    # libcosimpy gives the causality as a plain int: compared with the enum member itself
    # it is never equal, and a system with no [record] recorded nothing on libcosim.
    return bool(int(variable.causality) == CosimVariableCausality.OUTPUT.value)
