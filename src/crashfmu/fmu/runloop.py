"""The C run loop: native FMUs stepped in C, one ctypes call per case.

Three parts, each in a module of its own, meet here:

* the compiler cache (``crashfmu.fmu.compiler_cache``): ``_c/runloop.c`` compiled once per
  version of its source, loaded once per process (``runloop_library``);
* the content cache (``crashfmu.fmu.content_cache``): each FMU read once per content
  (``read_fmu``), a native build unzipped once into the cache, checked against its manifest;
* plans (``crashfmu.fmu.runplan``): what a case does (``RunPlan``), checked and laid out as
  C reads it (``CompiledPlan``).

Each ``NativeUnit`` is one instance of a native FMI 2.0 co-simulation FMU (any FMU, the
project's or another's), loaded from its unzipped folder with ``dlopen(RTLD_LOCAL)``, made
once and reset between cases. ``run_plan`` runs one case of a plan: parameters set, values
exchanged along connections, every unit stepped ``n`` times, the recorded values written
straight into a numpy array; Python sees nothing between the steps.

Without a compiler ``runloop_problem`` says why, and callers keep the Python (fmpy) path.
A refusal of an FMU comes back as ``RunRefusedError`` (an ``FmuRefused``) with the component,
the FMI call and the FMU's own log message, never as a crashed process.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FmuRefused, InputError
from ..model.spec import close_match
from .compiler_cache import runloop_library, runloop_problem
from .content_cache import NativeFmu, Variable, binary_of, is_native, read_fmu
from .runplan import CompiledPlan, Link, RunPlan

__all__ = ["CompiledPlan", "Link", "NativeFmu", "NativeUnit", "RunPlan", "RunRefusedError",
           "binary_of", "is_native", "read_fmu", "run_plan", "runloop_library",
           "runloop_problem"]


class RunRefusedError(FmuRefused):
    """An FMU refused a call of the run loop; the message is its own (``component: ...``).
    ``rows`` is how many rows were recorded before the refusal."""

    def __init__(self, message: str, rows: int = 0, component: str = "",
                 call: str = "") -> None:
        super().__init__(message, component=component, call=call, rows=rows)


def _said(why: bytes, names: list[str]) -> tuple[str, str, str]:
    """(call, component, message) of what the run loop wrote into ``why``: the call, a tab,
    then ``component: message``. The component is the one of ``names`` that starts the
    message (the longest, should one name start another); "" when none does."""
    text = why.decode("utf-8", "replace")
    call, tab, message = text.partition("\t")
    if not tab:
        call, message = "", text
    starting = [n for n in names if message.startswith(f"{n}: ")]
    return call, max(starting, key=len, default=""), message


class NativeUnit:
    """One instance of a native FMU in the run loop.

    Parameters
    ----------
    fmu : path of the .fmu, or the FMU as ``read_fmu`` read it (unzipped once into the
        cache).
    name : the instance's name (the component's), which starts its messages.
    """

    def __init__(self, fmu: str | Path | NativeFmu, name: str) -> None:
        library = runloop_library()
        self.name = name
        self._handle: int | None = None
        try:
            self.fmu = fmu if isinstance(fmu, NativeFmu) else read_fmu(fmu)
            if self.fmu.problem is not None or self.fmu.folder is None:
                raise InputError(f"{name}: the run loop cannot host {self.fmu.name}: "
                                 f"{self.fmu.problem}")
            self.folder = self.fmu.folder
            self.guid = self.fmu.guid
            self.variables = self.fmu.variables
            binary = self.folder / self.fmu.binary
            why = ctypes.create_string_buffer(1024)
            resources = (self.folder / "resources").as_uri()
            handle = library.crashfmu_open(str(binary).encode(), name.encode(),
                                           self.guid.encode(), resources.encode(), why,
                                           len(why))
            if not handle:
                call, _, message = _said(why.value, [name])
                if call == "fmi2Instantiate":  # the FMU itself said no
                    raise RunRefusedError(message, component=name, call=call)
                if message == f"{name}: out of memory":
                    raise MemoryError(message)
                # dlopen or dlsym: the binary is not a loadable FMI 2.0 one
                raise InputError(message)
            self._handle = handle
        except BaseException:
            self.close()
            raise

    @property
    def handle(self) -> int:
        if self._handle is None:
            # As for a closed file (a ValueError): a use of it after close is refused.
            raise InputError(f"{self.name} is closed: it cannot be run any more")
        return self._handle

    def variable(self, name: str) -> Variable:
        """A variable by name (ValueError naming those it has)."""
        try:
            return self.variables[name]
        except KeyError:
            raise InputError(f"{self.name} has no variable {name!r}"
                             f"{close_match(name, self.variables)}; it has: "
                             f"{', '.join(self.variables)}") from None

    def outputs(self) -> list[str]:
        """The names of its outputs, in the model description's order."""
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def close(self) -> None:
        """Free the instance (once). Its unzipped folder stays in the cache."""
        if self._handle is not None:
            runloop_library().crashfmu_close(self._handle)
            self._handle = None

    def __enter__(self) -> NativeUnit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_plan(plan: RunPlan | CompiledPlan, n: int, h: float,
             out: np.ndarray | None = None, notes: list[str] | None = None) -> np.ndarray:
    """Run one case: ``n`` steps of ``h`` seconds. Returns ``out`` (or a new array), of
    ``n + 1`` rows of the time and the recorded columns (float64, C order; a structured
    array of as many float64 fields serves as well).

    Raises RunRefusedError with the FMU's message when one refuses a call; what was recorded
    before the refusal stays in ``out``. An FMU that ends its simulation early (fmi2Discard
    from fmi2DoStep, and fmi2GetBooleanStatus(fmi2Terminated) true) ends the case: the
    rows recorded so far are returned (fewer than ``n + 1``), and ``notes``, when given,
    gains what the run loop said (who ended it, when).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"run_plan: n = {n!r} steps; allowed is an integer >= 0")
    if not (isinstance(h, (int, float, np.floating)) and math.isfinite(h) and h > 0):
        raise InputError(f"run_plan: h = {h!r} s; allowed is a finite number > 0 s")
    compiled = plan if isinstance(plan, CompiledPlan) else CompiledPlan(plan)
    for unit in compiled.units:  # the plan holds their addresses: none may be freed
        _ = unit.handle
    width = 1 + compiled.n_columns
    if out is None:
        out = np.empty((n + 1, width))
    if out.nbytes != (n + 1) * width * 8 or not out.flags.c_contiguous:
        raise InputError(f"out must be C-contiguous float64 of {n + 1} rows of {width}")
    fields: dict[str, Any] = dict(out.dtype.fields or {})
    if any(kind != np.float64 for kind, *_ in fields.values()):
        raise InputError("out must hold float64 fields only")
    why = ctypes.create_string_buffer(1024)
    rows = runloop_library().crashfmu_run(ctypes.byref(compiled.struct), n, h,
                                          out.ctypes.data, why, len(why))
    if rows != n + 1:
        call, component, message = _said(why.value, [u.name for u in compiled.units])
        if call == "ended":
            if notes is not None:
                notes.append(f"{message}: the run stops there, with the {rows} rows "
                             f"recorded so far")
            return out[:rows]
        raise RunRefusedError(message, int(rows), component=component, call=call)
    return out
