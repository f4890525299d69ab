"""FMI 2.0's C types for ctypes, as fmi2FunctionTypes.h declares them (a helper of the tests
that call a native FMU's library by hand, not a test module; standard library only, so that
a probe run as a script, such as exchange_pair.py, loads nothing else into its process).
"""

from __future__ import annotations

import ctypes
from ctypes import CFUNCTYPE, Structure, c_char_p, c_double, c_int, c_size_t, c_void_p

__all__ = ["ALLOCATE", "FREE", "LIBC", "LOGGER", "Callbacks", "EventInfo"]

#: fmi2CallbackLogger, fmi2CallbackAllocateMemory, fmi2CallbackFreeMemory.
LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
ALLOCATE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FREE = CFUNCTYPE(None, c_void_p)

#: The C library, whose calloc and free the tests hand the FMU as its memory functions.
LIBC = ctypes.CDLL(None)
LIBC.calloc.restype = c_void_p
LIBC.calloc.argtypes = [c_size_t, c_size_t]
LIBC.free.argtypes = [c_void_p]


class Callbacks(Structure):
    """fmi2CallbackFunctions."""

    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", c_void_p), ("componentEnvironment", c_void_p)]


class EventInfo(Structure):
    """fmi2EventInfo, which fmi2NewDiscreteStates fills in (Model Exchange)."""

    _fields_ = [("newDiscreteStatesNeeded", c_int), ("terminateSimulation", c_int),
                ("nominalsOfContinuousStatesChanged", c_int),
                ("valuesOfContinuousStatesChanged", c_int),
                ("nextEventTimeDefined", c_int), ("nextEventTime", c_double)]
