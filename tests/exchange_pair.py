"""The Model Exchange calls of one or two native FMUs' libraries in one process (a helper of
tests/test_exchange_calls.py, not a test module; standard library only).

Run as a script: ``exchange_pair.py VERSION LIBRARY TOKEN KIND VR NX NZ [LIBRARY ...]``
(VERSION 2 or 3; TOKEN the FMI 2.0 guid or FMI 3.0 instantiationToken; KIND ``me`` for a
model with Model Exchange, ``cs`` for one without; VR a Float64 parameter's value
reference; NX and NZ its counts of continuous states and event indicators from its model
description, which FMI 2.0 gives nowhere else: FMI 3.0 asks the instance instead). The
first library is loaded with RTLD_GLOBAL, as many C and C++ hosts load FMUs, the second
after it with RTLD_LOCAL. Each ``me`` library is driven through the Model Exchange
sequence (initialisation, the event update, Continuous-Time Mode, the states, derivatives,
indicators and nominals, one Euler step, an event and back), each ``cs`` library
through Co-Simulation's initialisation and a read of VR. It prints, as JSON, for each
library every status and value in order: a library whose calls resolved into the other's
code gives another list than it gives loaded alone.
"""

from __future__ import annotations

import ctypes
import json
import sys
from ctypes import (
    CFUNCTYPE,
    POINTER,
    byref,
    c_bool,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)
from pathlib import Path
from typing import Any

from fmi2_types import ALLOCATE, FREE, LIBC, LOGGER, Callbacks, EventInfo

#: The Euler step the sequence takes [s].
H = 1e-3


def _resources(lib: ctypes.CDLL) -> Path:
    """The resources folder of the unpacked FMU whose library ``lib`` is
    (binaries/<platform>/<model>.so beside it): MeasuredPulse reads its record there."""
    return Path(lib._name).resolve().parents[2] / "resources"


def _fmi2(lib: ctypes.CDLL, token: str, kind: str, vr: int, counts: tuple[int, int]
          ) -> list[Any]:
    keep = (LOGGER(lambda *_: None), ALLOCATE(LIBC.calloc), FREE(LIBC.free))
    callbacks = Callbacks(keep[0], keep[1], keep[2], None, None)
    lib.fmi2Instantiate.restype = c_void_p
    lib.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, POINTER(Callbacks),
                                    c_int, c_int]
    c = c_void_p(lib.fmi2Instantiate(b"pair", 0 if kind == "me" else 1, token.encode(),
                                     _resources(lib).as_uri().encode(), byref(callbacks),
                                     0, 0))
    out: list[Any] = [c.value is not None]
    out.append(lib.fmi2SetupExperiment(c, 0, c_double(0.0), c_double(0.0), 0, c_double(0.0)))
    out.append(lib.fmi2EnterInitializationMode(c))
    value = (c_double * 1)()
    out += [lib.fmi2GetReal(c, (c_uint * 1)(vr), c_size_t(1), value), value[0]]
    if kind == "cs":
        return out
    out.append(lib.fmi2ExitInitializationMode(c))
    info = EventInfo()
    out += [lib.fmi2NewDiscreteStates(c, byref(info)), lib.fmi2EnterContinuousTimeMode(c)]
    out += _sequence(lambda name, *a: int(getattr(lib, f"fmi2{name}")(c, *a)), counts, info)
    return out


def _fmi3(lib: ctypes.CDLL, token: str, kind: str, vr: int, _counts: tuple[int, int]
          ) -> list[Any]:
    logger = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)(lambda *_: None)
    zero = c_double(0.0)
    if kind == "me":
        lib.fmi3InstantiateModelExchange.restype = c_void_p
        inst = c_void_p(lib.fmi3InstantiateModelExchange(b"pair", token.encode(),
                                                         f"{_resources(lib)}/".encode(), 0, 0,
                                                         None, logger))
    else:
        lib.fmi3InstantiateCoSimulation.restype = c_void_p
        inst = c_void_p(lib.fmi3InstantiateCoSimulation(b"pair", token.encode(),
                                                        f"{_resources(lib)}/".encode(), 0, 0, 0,
                                                        0, None, c_size_t(0), None, logger,
                                                        None))
    out: list[Any] = [inst.value is not None,
                      lib.fmi3EnterInitializationMode(inst, 0, zero, zero, 0, zero)]
    value = (c_double * 1)()
    out += [lib.fmi3GetFloat64(inst, (ctypes.c_uint32 * 1)(vr), c_size_t(1), value,
                               c_size_t(1)), value[0]]
    if kind == "cs":
        return out
    out.append(lib.fmi3ExitInitializationMode(inst))
    flags = [c_bool() for _ in range(5)]
    next_time = c_double()
    out += [lib.fmi3UpdateDiscreteStates(inst, *map(byref, flags), byref(next_time)),
            lib.fmi3EnterContinuousTimeMode(inst)]
    out += _sequence(lambda name, *a: int(getattr(lib, f"fmi3{name}")(inst, *a)), None, None)
    return out


def _sequence(call: Any, counts: tuple[int, int] | None, info: EventInfo | None
              ) -> list[Any]:
    """The Model Exchange calls in Continuous-Time Mode, an Euler step and an event (FMI
    3.0 when ``counts`` is None: the instance gives them)."""
    out: list[Any] = []
    version = 3 if counts is None else 2
    if counts is None:
        asked = (c_size_t(), c_size_t())
        out += [call("GetNumberOfContinuousStates", byref(asked[0])),
                call("GetNumberOfEventIndicators", byref(asked[1]))]
        nx, nz = asked[0].value, asked[1].value
        derivatives = "GetContinuousStateDerivatives"
    else:
        nx, nz = counts
        derivatives = "GetDerivatives"
    out += [nx, nz]
    x, dx, z, nominal = (c_double * nx)(), (c_double * nx)(), (c_double * nz)(), \
        (c_double * nx)()
    out += [call("GetContinuousStates", x, c_size_t(nx)), call(derivatives, dx, c_size_t(nx)),
            call("GetEventIndicators", z, c_size_t(nz)),
            call("GetNominalsOfContinuousStates", nominal, c_size_t(nx))]
    out += [list(x), list(dx), list(z), list(nominal)]
    stepped = (c_double * nx)(*(x[i] + H * dx[i] for i in range(nx)))
    out += [call("SetTime", c_double(H)), call("SetContinuousStates", stepped, c_size_t(nx)),
            call(derivatives, dx, c_size_t(nx)), call("GetEventIndicators", z, c_size_t(nz))]
    out += [list(dx), list(z)]
    if version == 3:
        flags = [c_bool() for _ in range(6)]
        out += [call("CompletedIntegratorStep", 1, byref(flags[0]), byref(flags[1])),
                call("EnterEventMode")]
        next_time = c_double()
        out += [call("UpdateDiscreteStates", *map(byref, flags[1:]), byref(next_time))]
        out += [[f.value for f in flags], next_time.value]
    else:
        step_flags = (c_int(), c_int())
        assert info is not None
        out += [call("CompletedIntegratorStep", 1, byref(step_flags[0]), byref(step_flags[1])),
                call("EnterEventMode"), call("NewDiscreteStates", byref(info))]
        # Flags as booleans, not ints: the test reads every int as a status (the Airbag
        # and the Belt define a next time event here, their fire time).
        out += [[f.value for f in step_flags], bool(info.newDiscreteStatesNeeded),
                bool(info.nextEventTimeDefined), info.nextEventTime]
    out += [call("EnterContinuousTimeMode"), call("GetContinuousStates", x, c_size_t(nx)),
            list(x)]
    return out


def probe(version: str, libraries: list[list[str]]) -> list[list[Any]]:
    """Load each (library, token, kind, vr, nx, nz), the first with RTLD_GLOBAL, then run
    each."""
    loaded = [ctypes.CDLL(group[0], mode=ctypes.RTLD_GLOBAL if i == 0 else ctypes.RTLD_LOCAL)
              for i, group in enumerate(libraries)]
    run = _fmi2 if version == "2" else _fmi3
    return [run(lib, token, kind, int(vr), (int(nx), int(nz)))
            for lib, (_, token, kind, vr, nx, nz) in zip(loaded, libraries, strict=True)]


if __name__ == "__main__":
    version, rest = sys.argv[1], sys.argv[2:]
    print(json.dumps(probe(version, [rest[i:i + 6] for i in range(0, len(rest), 6)])))
