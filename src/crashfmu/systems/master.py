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
from ..model.spec import close_match
from .libcosim import check_bound, libcosim_problem, refusing_component, stdout_to_stderr
from .plan import (
    DEFAULT_SCHEME,
    SCHEMES,
    Coupling,
    Exchange,
    coupling,
    plan_run,
    record_columns,
)
from .ssp import SystemDefinition, not_an_archive, read_ssp
from .values import CALLS, as_recorded, ended_its_simulation, record_dtype

__all__ = [
    "DEFAULT_SCHEME",
    "MAX_STEPS_PER_RUN",
    "SCHEMES",
    "Coupling",
    "SystemInstances",
    "coupling",
    "libcosim_problem",
    "not_whole_steps",
    "record_columns",
    "record_dtype",
    "run_fmpy",
    "run_libcosim",
    "run_python_master",
    "system_fmus",
]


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
    short = not_whole_steps(stop, step)
    if short:
        raise InputError(short)
    return n


def not_whole_steps(stop: float, step: float) -> str:
    """Why a coupled run cannot end at ``stop`` [s] in whole steps of ``step`` [s] ("" when
    it can). Every engine takes whole communication steps: 150 ms at 0.7 ms ended at
    149.8 ms, and 150 ms at 40 ms at 160 ms, without a word. A decimal stop and step are
    each rounded to binary, so their quotient is off a whole number by about 1e-16 of it;
    1e-9 of the stop is far above that, and far below the shortest step a run may take
    (1 / MAX_STEPS_PER_RUN of it)."""
    n = round(stop / step)
    if abs(n * step - stop) <= 1e-9 * stop:
        return ""
    lower, upper = math.floor(stop / step), math.ceil(stop / step)
    near = [f"{k * step * 1e3:.6g} ms" for k in (lower, upper) if k >= 1]
    return (f"stop = {stop * 1e3:.6g} ms is not a whole number of steps of "
            f"{step * 1e3:.6g} ms ({stop / step:.6g} steps), and every engine takes whole "
            f"steps: give a step that divides the stop, or a stop of "
            f"{' or '.join(near)}")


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
        raise not_an_archive(ssp)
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
            stop: float | None = None, scheme: str = DEFAULT_SCHEME,
            notes: list[str] | None = None) -> np.ndarray:
        """``run_python_master`` on these instances (fmi2Reset first, after the first run)."""
        if self.used:
            for comp in self.components.values():
                comp.reset()
        self.used = True
        return _run(system, self, step, stop, scheme, notes)

    def close(self) -> None:
        """Free every instance (once: a second call does nothing)."""
        components, self.components = self.components, {}
        for comp in components.values():
            comp.close()


def run_python_master(system: SystemDefinition, fmus: dict[str, Path], *,
                      step: float | None = None, stop: float | None = None,
                      scheme: str = DEFAULT_SCHEME,
                      notes: list[str] | None = None) -> np.ndarray:
    """Run the system with the project's master, in Python, stepping each FMU through
    fmpy's ``FMU2Slave`` (the ``fmpy`` engine); return its record (``time`` and the
    system's recorded columns, SI units; a String column holds text). Every FMI 2.0 type
    is connected, bound and recorded (a Boolean as 0 or 1). An FMU that ends its
    simulation early (fmi2Discard, then terminated) ends the run: the rows so far are
    returned, and ``notes`` gains a line saying who ended it when.

    ``fmus`` maps each component to its .fmu. Raises InputError for a bad step, stop or
    scheme or an algebraic loop; ``FmuRefused`` (the component, the FMI call, the FMU's
    message) when an FMU refuses a bound value or a call.
    """
    instances = SystemInstances({name: fmus[name] for name in system.components})
    try:
        return instances.run(system, step=step, stop=stop, scheme=scheme, notes=notes)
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
    """Connections grouped by source component and type: (the getter of its slave, the
    references read in one call, and where each value goes: the setter and reference).
    InputError for a connection of two types (FMI 2.0 connects like with like)."""
    grouped: dict[tuple[str, str], tuple[Any, list[int], list[tuple[Any, Any, int]]]] = {}
    for (a, av), (b, bv) in connections:
        kind, into = _type_of(comps[a], av), _type_of(comps[b], bv)
        if CALLS[kind] != CALLS[into]:
            raise InputError(f"the connection {a}.{av} ({kind}) -> {b}.{bv} ({into}) joins "
                             f"two types; a connection joins variables of one type")
        call = CALLS[kind]
        _, refs, targets = grouped.setdefault(
            (a, call), (getattr(comps[a].slave, f"get{call}"), [], []))
        refs.append(comps[a].ref(av))
        targets.append((comps[b].slave, getattr(comps[b].slave, f"set{call}"),
                        comps[b].ref(bv)))
    return list(grouped.values())


def _run(system: SystemDefinition, instances: SystemInstances, step: float | None,
         stop: float | None, scheme: str, notes: list[str] | None = None) -> np.ndarray:
    """Interpret the plan of ``system`` (``plan_run``) on fmpy's instances."""
    comps = instances.components
    outputs = {c: [name for name, v in comp.variables.items() if v.causality == "output"]
               for c, comp in comps.items()}
    plan = plan_run(system, instances.dependencies, outputs, scheme)
    h = system.step_size if step is None else step
    n = _steps(h, system.stop_time if stop is None else stop)
    for name, comp in comps.items():
        comp.initialize_checked(system.bound_values(name))
    initial = [_links(comps, exchange) for exchange in plan.initial]
    before = [_links(comps, exchange) for exchange in plan.before]
    after = [_links(comps, exchange) for exchange in plan.after]
    columns = plan.columns
    # One get call per component and type for what is recorded: each FMI call through
    # fmpy costs some microseconds, whatever it reads.
    kinds = {col: _type_of(comps[c], v) for col, (c, v) in columns.items()}
    recorded = []
    for name, comp in comps.items():
        for call in dict.fromkeys(CALLS.values()):
            mine = [col for col, (c, _) in columns.items()
                    if c == name and CALLS[kinds[col]] == call]
            if mine:
                recorded.append((getattr(comp.slave, f"get{call}"), call,
                                 [comp.ref(columns[col][1]) for col in mine], mine))
    out = np.empty(n + 1, dtype=record_dtype(list(columns), kinds))

    def exchange(links: list[Any]) -> None:
        # Every value is read before any is set: setting a feedthrough's inputs first would
        # change what it outputs within the same exchange.
        values = [get(srefs) for get, srefs, _ in links]
        incoming: dict[tuple[int, Any], tuple[Any, list[int], list[Any]]] = {}
        for (_, _, targets), read in zip(links, values, strict=True):
            for value, (dst, setter, dref) in zip(read, targets, strict=True):
                _, refs, vals = incoming.setdefault((id(dst), setter.__name__),
                                                    (setter, [], []))
                refs.append(dref)
                vals.append(value.decode("utf-8") if isinstance(value, bytes) else value)
        for setter, refs, vals in incoming.values():  # one set call per destination, type
            setter(refs, vals)

    def record(i: int, t: float) -> None:
        out["time"][i] = t
        for read, call, refs, names in recorded:
            for col, value in zip(names, as_recorded(call, read(refs)), strict=True):
                out[col][i] = value

    heard = {name: len(comp.messages) for name, comp in comps.items()}
    slaves = [(c, comps[c].slave) for c in plan.order]
    i = 0
    try:
        for links in initial:
            exchange(links)
        record(0, 0.0)
        t = 0.0
        for i in range(1, n + 1):
            for links in before:
                exchange(links)
            for name, slave in slaves:
                try:
                    slave.doStep(t, h)
                except Exception as error:
                    if not ended_its_simulation(error, slave):
                        raise
                    # The FMU ended its simulation (fmi2Discard, and terminated says so):
                    # the run stops with the rows so far, as fmpy's own simulate does.
                    if notes is not None:
                        notes.append(f"{name} ended its simulation at t = {t:g} s (it "
                                     f"discarded the step to {t + h:g} s and says it "
                                     f"terminated): the run stops there, with the "
                                     f"{i} rows recorded so far")
                    return out[:i]
            for links in after:
                exchange(links)
            t = i * h
            record(i, t)
    except Exception as error:
        refused = refused_call(error)
        if refused is None:
            raise
        refusing = _refusing(error, comps)
        if refusing is None:
            raise
        # Rows 0 .. i - 1 were recorded before the refusal.
        raise comps[refusing].refused(refused, heard[refusing], rows=i) from None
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
    return "Real" if found is None else str(found.type or "String")


def run_libcosim(ssp: str | Path, *, step: float | None = None, stop: float | None = None,
                 overrides: dict[str, float] | None = None,
                 notes: list[str] | None = None) -> np.ndarray:
    """Run a .ssp with libcosim (its bindings applied by libcosim itself); ``overrides``
    ("component.param" -> value) are set as initial values on top, each through its
    variable's type. Returns the same record as ``run_python_master`` (every FMI 2.0 type
    recorded, a String as text) from the first communication point on (libcosim shows
    nothing before its first step).

    libcosim counts time in whole nanoseconds: a step that rounds to 0 ns is refused here
    (libcosim itself accepts it and crashes on the next call). An FMU that refuses its
    bound values aborts the process inside libcosim (a C++ exception through its C API),
    so each component is first initialised with them in an instance of our own
    (``FmuInstance.initialize_checked``): ``FmuRefused``, with the component and the call,
    as on the other engines. A step libcosim could not take is ``FmuRefused`` with the
    component libcosim names, ``fmi2DoStep`` and libcosim's message (the FMU's own words
    within it), and the rows taken before it in ``rows``, unless an FMU ended its
    simulation there (``_ended_in_own_instance``): then the rows so far are returned and
    ``notes`` says so. A bound value that does not read back after the first step (a
    binding libcosim did not apply) is ``FmuRefused`` with the component and the call
    that sets it. What libcosim itself prints on the process's standard output goes to
    standard error (``_stdout_to_stderr``), and so does what its FMUs print, in
    libcosim or in the instances of our own: ``--json`` output stays JSON.
    """
    require_extra("libcosim", "the libcosim engine (the fmpy and native engines need no extra)")
    with stdout_to_stderr():
        try:
            return _run_libcosim(ssp, step, stop, overrides, notes)
        except BaseException as error:
            # libcosim frees its FMUs (and they log) when its execution is freed: the
            # refusal's traceback would keep it alive past this block.
            import traceback

            traceback.clear_frames(error.__traceback__)
            raise


def _run_libcosim(ssp: str | Path, step: float | None, stop: float | None,
                  overrides: dict[str, float] | None, notes: list[str] | None) -> np.ndarray:
    """``run_libcosim``'s run, inside its redirection of standard output."""
    system = read_ssp(ssp)
    problem = libcosim_problem(ssp, system)
    if problem is not None:
        raise InputError(f"engine libcosim: {problem}")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    h = system.step_size if step is None else step
    if h > 0 and round(h * 1e9) < 1:
        raise InputError(f"step = {h!r} s is {h * 1e9:.3g} ns: libcosim steps in whole "
                         f"nanoseconds, so it must be at least 1e-9 s")
    n = _steps(h, system.stop_time if stop is None else stop)
    step_ns = round(h * 1e9)
    checked = system.with_parameters(dict(overrides or {}))
    _check_initialisation(ssp, checked)
    kinds = {c: {name: kind for name, (kind, _, _) in identity.variables.items()}
             for c, identity in system.models.items()}
    log_output_level(CosimLogLevel.ERROR)
    try:
        execution = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=step_ns)
    except AssertionError:  # libcosimpy asserts that libcosim made the execution
        raise InputError(f"engine libcosim: libcosim could not load {Path(ssp).name} "
                         f"({_libcosim_error()}); the fmpy and native engines read it as "
                         f"crashfmu does (--engine fmpy)") from None
    index = {name: execution.slave_index_from_instance_name(name)
             for name in system.components}
    variables = {name: {v.name.decode(): v for v in execution.slave_variables(i)}
                 for name, i in index.items()}
    refs = {name: {n: v.reference for n, v in found.items()}
            for name, found in variables.items()}

    def kind_of(component: str, name: str) -> str:
        if name not in refs[component]:
            raise InputError(f"{component} has no variable {name!r}"
                             f"{close_match(name, refs[component])}; it has: "
                             f"{', '.join(refs[component])}")
        return kinds.get(component, {}).get(name) or "Real"

    setters = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
               "Enumeration": execution.integer_initial_value,
               "Boolean": execution.boolean_initial_value}
    for key, value in (overrides or {}).items():
        component, _, param = key.partition(".")
        kind = kind_of(component, param)
        if kind == "String":
            raise InputError(f"{key} is a String: a text is bound in the .ssp, not set as "
                             f"a number")
        setters[kind](index[component], refs[component][param],
                      float(value) if kind == "Real" else
                      bool(value) if kind == "Boolean" else int(value))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    # The outputs as the FMUs' own descriptions list them (libcosim leaves some out).
    outputs = {c: [n for n, (_, causality, _) in system.models[c].variables.items()
                   if causality == "output"] if c in system.models else
               [n for n, v in found.items() if _is_output(v)]
               for c, found in variables.items()}
    columns = record_columns(system, outputs)
    column_kinds = {col: kind_of(c, v) for col, (c, v) in columns.items()}
    # libcosim initialises its FMUs in the first step and shows nothing before it: the
    # record starts at the first communication point, t = step.
    out = np.empty(n, dtype=record_dtype(list(columns), column_kinds))
    readers = {"Real": observer.last_real_values, "Integer": observer.last_integer_values,
               "Boolean": observer.last_boolean_values,
               "String": observer.last_string_values}
    # One observer call per component and type for all that is recorded from it.
    wanted = []
    for c in system.components:
        for call, reader in readers.items():
            names = [col for col, (cc, _) in columns.items()
                     if cc == c and CALLS[column_kinds[col]] == call]
            if names:
                wanted.append((index[c], reader, call,
                               [refs[c][columns[col][1]] for col in names], names))
    bound = {**system.parameters, **(overrides or {})}
    for i in range(n):
        if not execution.step():
            from libcosimpy._internal import get_last_error_message

            said = str(get_last_error_message()).strip()
            component, detail = refusing_component(said, tuple(system.components))
            ended = _ended_in_own_instance(ssp, checked, component, i + 1, h)
            if ended:
                if notes is not None:
                    notes.append(f"{component} ended its simulation at t = {i * h:g} s "
                                 f"(libcosim: {detail}): the run stops there, with the {i} "
                                 f"rows recorded so far")
                return out[:i]
            where = f"libcosim could not take step {i + 1} (t = {i * h:g} s)"
            raise FmuRefused(f"{component}: {where}: {detail}" if component else
                             f"{where}: {said}", component=component, call="fmi2DoStep",
                             rows=i)
        out["time"][i] = (i + 1) * step_ns * 1e-9
        for slave, reader, call, vrs, names in wanted:
            for col, value in zip(names, as_recorded(call, reader(slave, vrs)),
                                  strict=True):
                out[col][i] = value
        if i == 0:  # initialised now: every bound value must read back
            check_bound(bound, system.texts, index, refs, readers, kind_of)
    return out


def _ended_in_own_instance(ssp: str | Path, system: SystemDefinition, component: str,
                           steps: int, h: float) -> bool:
    """Whether ``component`` ends its simulation by itself at step ``steps``: libcosim
    reports a discarded step as a failed one and cannot be asked for fmi2Terminated, so
    the component is run alone in an instance of our own, with its bound values, to that
    step (its inputs at their start values: an FMU that ends by its own clock, as the
    Reference-FMUs' Stair does, ends the same)."""
    if not component:
        return False
    from fmpy.fmi1 import FMICallException

    from ..fmu.host import FmuInstance

    with system_fmus(ssp) as (_, fmus), FmuInstance(fmus[component], component) as instance:
        instance.initialize_checked(system.bound_values(component))
        try:
            for _ in range(steps):
                instance.step(h)
        except FMICallException as error:
            return ended_its_simulation(error, instance.slave)
    return False


def _check_initialisation(ssp: str | Path, system: SystemDefinition) -> None:
    """Initialise each component of the .ssp once with its bound values, in an instance of
    our own, and free it: ``FmuRefused`` for the first that refuses them."""
    from ..fmu.host import FmuInstance

    with system_fmus(ssp) as (_, fmus):
        for name in system.components:
            with FmuInstance(fmus[name], name) as instance:
                instance.initialize_checked(system.bound_values(name))


def _is_output(variable: Any) -> bool:
    from libcosimpy.CosimEnums import CosimVariableCausality

    # libcosimpy gives the causality as a plain int: compared with the enum member itself
    # it is never equal, and a system with no [record] recorded nothing on libcosim.
    return bool(int(variable.causality) == CosimVariableCausality.OUTPUT.value)


def _libcosim_error() -> str:
    """libcosim's own last error message, in one line (what it could not take)."""
    try:
        from libcosimpy._internal import get_last_error_message

        said = " ".join(get_last_error_message().split())
    except (ImportError, AttributeError, OSError, UnicodeDecodeError):  # say what is known
        said = ""
    return said[:300] or "it gave no reason"
