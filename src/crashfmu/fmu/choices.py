"""crashfmu's one vocabulary of choices: how an FMU is built (``BACKENDS``) and what runs
it (``ENGINES``), with the old names still accepted, and said to be old, until 0.3.

Backends: ``native`` (compiled from C, for any FMI host) and ``python`` (pythonfmu, for
Python hosts). Engines: ``auto`` means "choose": ``native`` where every FMU is a native
build and the C run loop compiles, else ``fmpy`` for one FMU and ``libcosim`` for a
system (or, where the libcosim extra is not installed, the project's master on fmpy with
libcosim's jacobi coupling, and the run says so). ``native`` is the C run loop
(``crashfmu.fmu.runloop``; for a system, the project's master in C,
``crashfmu.systems.fast``); ``fmpy`` is fmpy for one
FMU and the project's master in Python on fmpy's ``FMU2Slave`` for a system;
``libcosim`` runs systems (.ssp) only. Standard library only: the command line reads
these to build its parser, and ``crashfmu --version`` imports nothing heavy.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

from ..errors import InputError

__all__ = ["BACKENDS", "ENGINES", "OLD_BACKEND_NAMES", "OLD_ENGINE_NAMES", "backend_named",
           "engine_named"]

#: How a model's FMU can be built: native C (any FMI host; stepped by the C run loop) or
#: pythonfmu (Python hosts). ``crashfmu build --backend`` and the studies' ``backend``.
BACKENDS = ("native", "python")
#: Names of a backend that are still accepted, with a note, until 0.3: old name -> name.
OLD_BACKEND_NAMES = {"c": "native"}

#: Every engine name, for one FMU (``simulate_crashpulse``) and for systems (``run_system``,
#: ``crashfmu system --engine``); each says which of them it runs.
ENGINES = ("auto", "native", "fmpy", "libcosim")
#: Names of an engine that are still accepted, with a note, until 0.3: old name -> name.
OLD_ENGINE_NAMES = {"runloop": "native"}


def engine_named(engine: str, allowed: Sequence[str] = ENGINES, *, what: str = "") -> str:
    """``engine`` checked against ``allowed`` (a part of ``ENGINES``): an old name
    (``"runloop"``) gives its new one with a DeprecationWarning (accepted until 0.3); one
    not allowed, an InputError naming those that are (``what`` says for what)."""
    if engine in OLD_ENGINE_NAMES:
        new = OLD_ENGINE_NAMES[engine]
        warnings.warn(f"engine {engine!r} is now {new!r}; {engine!r} is accepted until "
                      f"crashfmu 0.3", DeprecationWarning, stacklevel=3)
        engine = new
    if engine not in allowed:
        why = "is not known" if engine not in ENGINES else f"does not run {what or 'this'}"
        raise InputError(f"engine {engine!r} {why}; use one of {', '.join(allowed)}")
    return engine


def backend_named(backend: str) -> str:
    """``backend`` checked against ``BACKENDS``: an old name (``"c"``) gives its new one
    with a DeprecationWarning (accepted until 0.3), an unknown one an InputError."""
    if backend in OLD_BACKEND_NAMES:
        new = OLD_BACKEND_NAMES[backend]
        warnings.warn(f"backend {backend!r} is now {new!r}; {backend!r} is accepted until "
                      f"crashfmu 0.3", DeprecationWarning, stacklevel=3)
        return new
    if backend not in BACKENDS:
        raise InputError(f"backend {backend!r} is not known; use one of {', '.join(BACKENDS)}")
    return backend
