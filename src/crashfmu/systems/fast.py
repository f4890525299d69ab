"""The project's master in C: a system's native FMUs stepped by the run loop.

The same plan as the fmpy master (``crashfmu.systems.master``): ``plan_run``'s order of
stepping, exchanges before and after each step for each scheme and recorded columns, laid
out by index as the run loop's ``RunPlan``; the same values passed at the same moments, so
the two agree to the last bit on the same FMUs. What differs is where the loop runs: in C
(``_c/runloop.c``), one call per case, with no Python between the steps.

Used where every component is a native build (``is_native``) and the run loop compiles
(``runloop_problem``); elsewhere the fmpy master runs.
"""

from __future__ import annotations

import hashlib
import io
import zipfile
from pathlib import Path

import numpy as np

from ..archive import open_archive, read_member
from ..errors import InputError
from ..fmu.runloop import (
    CompiledPlan,
    NativeFmu,
    NativeUnit,
    RunPlan,
    is_native,
    read_fmu,
    run_plan,
    runloop_problem,
)
from .master import _steps
from .plan import DEFAULT_SCHEME, SCHEMES, Exchange, SystemPlan, check_scheme, plan_run
from .ssp import SystemDefinition, fmu_member, not_an_archive

__all__ = ["SCHEMES", "FastInstances", "fast_problem", "run_fast", "ssp_fmus"]

Fmus = dict[str, Path] | dict[str, NativeFmu] | dict[str, Path | NativeFmu]


_SSP: dict[tuple[str, tuple[tuple[str, str], ...]], dict[str, NativeFmu]] = {}
_SSP_DIGEST: dict[tuple[str, int, int, int], str] = {}  # (path, size, mtime, inode) -> digest


def ssp_fmus(ssp: str | Path, system: SystemDefinition) -> dict[str, NativeFmu]:
    """The FMUs of a .ssp, each read once from the archive's bytes (``read_fmu``: parsed
    once per content and process, unzipped once into the cache), with nothing extracted
    into a temporary folder. Known by the archive's content (its SHA-256, hashed again
    only when the file's size, modification time or inode changed), a .ssp read before
    in this process is not decompressed again (that was most of a run from scratch).
    ValueError when a member is missing or no FMU."""
    sources = tuple(sorted(system.sources.items()))
    stat = Path(ssp).stat()
    seen = (str(Path(ssp).resolve()), stat.st_size, stat.st_mtime_ns, stat.st_ino)
    # The file as it was when last hashed (same size, time and inode): its digest is
    # known, and hashing the whole .ssp would cost as much as the run.
    digest = _SSP_DIGEST.get(seen)
    known = _SSP.get((digest, sources)) if digest is not None else None
    if known is not None and all(fmu.folder is None or (fmu.folder / ".complete").is_file()
                                 for fmu in known.values()):
        return dict(known)
    data = Path(ssp).read_bytes()
    if not zipfile.is_zipfile(io.BytesIO(data)):
        raise not_an_archive(ssp)
    key = (hashlib.sha256(data).hexdigest(), sources)
    _SSP_DIGEST[seen] = key[0]
    known = _SSP.get(key)
    if known is not None and all(fmu.folder is None or (fmu.folder / ".complete").is_file()
                                 for fmu in known.values()):
        return dict(known)
    found: dict[str, NativeFmu] = {}
    # Member names, sizes and links checked before anything is unpacked; each source is
    # a name inside the archive (``read_ssp``), and ``read_fmu`` checks each FMU in turn.
    with open_archive(data, str(ssp)) as archive:
        for component, source in system.sources.items():
            # As read_ssp read it, where it did (each FMU decompressed once per run).
            member = fmu_member(ssp, source) or read_member(archive, source, str(ssp),
                                                            f"{component}'s FMU")
            try:
                found[component] = read_fmu(member, Path(source).name)
            except InputError as error:
                raise InputError(f"{ssp}: component {component}: {error}") from None
    _SSP[key] = found
    return dict(found)


def fast_problem(fmus: Fmus, system: SystemDefinition | None = None) -> str | None:
    """Why a system of these FMUs cannot run in the C master (None: it can): an FMU that
    is no native build, no compiler, or (given the ``system``) a String bound, connected
    or recorded (the run loop's record is numbers only)."""
    python = sorted(c for c, path in fmus.items() if not is_native(path))
    if python:
        are = "is not a native build" if len(python) == 1 else "are not native builds"
        return f"{', '.join(python)} {are} (crashfmu build --backend native makes them)"
    if system is not None:
        texts = [*system.texts]
        for component, fmu in fmus.items():
            found = fmu if isinstance(fmu, NativeFmu) else read_fmu(fmu)
            strings = [f"{component}.{n}" for n, v in found.variables.items()
                       if v.type in ("String", "")]
            used = {f"{c}.{v}" for link in system.connections for c, v in link}
            if system.record:
                used |= {f"{c}.{v}" for c, v in system.record.values()}
            else:  # every output is recorded
                used |= {f"{component}.{n}" for n, v in found.variables.items()
                         if v.causality == "output"}
            texts += [name for name in strings if name in used]
        if texts:
            return (f"{', '.join(texts)} {'is a String' if len(texts) == 1 else 'are Strings'}"
                    f": the run loop binds, connects and records numbers only (Real, "
                    f"Integer, Enumeration, Boolean); --engine fmpy or libcosim records "
                    f"a String as text")
    return runloop_problem()


def _run_plan(plan: SystemPlan, units: list[NativeUnit], index: dict[str, int],
              values: list[tuple[int, str, float]]) -> RunPlan:
    """``plan`` by unit index, as the run loop executes it: each exchange one group; the
    initial exchanges are its ``settle`` groups, exchanged again after every step when the
    plan's ``after`` is the same (the resolved scheme) and never when it is empty (Jacobi).
    """
    groups: list[list[tuple[int, str, int, str]]] = []

    def group(exchange: Exchange) -> int:
        groups.append([(index[a], av, index[b], bv) for (a, av), (b, bv) in exchange])
        return len(groups) - 1

    settle = [group(exchange) for exchange in plan.initial]
    before = [group(exchange) for exchange in plan.before]
    if plan.after not in ((), plan.initial):  # the loop has no third list of exchanges
        raise InputError(f"the run loop exchanges after a step only what it exchanged after "
                         f"initialisation; this plan ({plan.scheme}) differs")
    return RunPlan(units, values=values, groups=groups, settle=settle, before=before,
                   settle_after_step=bool(plan.after), order=[index[c] for c in plan.order],
                   columns=[(index[c], v) for c, v in plan.columns.values()])


class FastInstances:
    """One run-loop instance of each component, kept open for many runs (reset between
    them): what ``master.SystemInstances`` is to the fmpy master."""

    def __init__(self, fmus: Fmus) -> None:
        self.names = list(fmus)
        self.units: list[NativeUnit] = []
        try:
            for name, path in fmus.items():
                self.units.append(NativeUnit(path, name))
        except BaseException:
            self.close()
            raise
        self.dependencies = {u.name: u.fmu.dependencies() for u in self.units}
        self._plans: dict[tuple[object, ...], tuple[CompiledPlan, list[str]]] = {}

    def _plan(self, system: SystemDefinition, scheme: str) -> tuple[CompiledPlan, list[str]]:
        """The compiled plan of a system and scheme with the system's bound values, and its
        columns. The plan (``plan_run``) is made and laid out once per system and scheme; a
        study's case changes only the values."""
        index = {name: i for i, name in enumerate(self.names)}
        values = [(index[c], param, value) for c in system.components
                  for param, value in system.bound(c).items()]
        key = (scheme, tuple(system.components.items()), system.connections,
               tuple(system.record.items()))
        if key not in self._plans:
            outputs = {name: self.units[i].outputs() for name, i in index.items()}
            plan = plan_run(system, self.dependencies, outputs, scheme)
            self._plans[key] = CompiledPlan(_run_plan(plan, self.units, index, values)), \
                list(plan.columns)
            return self._plans[key]
        compiled, names = self._plans[key]
        return compiled.with_values(values), names

    def run(self, system: SystemDefinition, *, step: float | None = None,
            stop: float | None = None, scheme: str = DEFAULT_SCHEME,
            notes: list[str] | None = None) -> np.ndarray:
        """Run the system once; the record of ``run_python_master`` (``time`` and the recorded
        columns). An FMU that refused is an FmuRefused naming the component, the call and
        its words."""
        check_scheme(scheme)
        if system.texts:  # never skipped: the run loop sets numbers only
            raise InputError(f"{', '.join(system.texts)}: a String binding, which the run "
                             f"loop cannot set (it sets Real, Integer, Enumeration and "
                             f"Boolean values); --engine fmpy or libcosim sets it")
        missing = sorted(set(system.components) - set(self.names))
        if missing:
            raise InputError(f"{system.name}: no instance of {', '.join(missing)}")
        h = system.step_size if step is None else step
        n = _steps(h, system.stop_time if stop is None else stop)
        plan, columns = self._plan(system, scheme)
        out = np.empty(n + 1, dtype=[("time", np.float64)] + [(c, np.float64) for c in columns])
        return run_plan(plan, n, h, out, notes)

    def close(self) -> None:
        """Free every instance (once)."""
        units, self.units = self.units, []
        for unit in units:
            unit.close()


def run_fast(system: SystemDefinition, fmus: Fmus, *, step: float | None = None,
             stop: float | None = None, scheme: str = DEFAULT_SCHEME,
             notes: list[str] | None = None) -> np.ndarray:
    """``run_python_master`` in C: the same record, for a system of native FMUs (Real,
    Integer, Enumeration and Boolean connected, bound and recorded; String not: see
    ``fast_problem``)."""
    instances = FastInstances({name: fmus[name] for name in system.components})
    try:
        return instances.run(system, step=step, stop=stop, scheme=scheme, notes=notes)
    finally:
        instances.close()
