"""FMI 2.0 calls on a native FMU's binary through ctypes, status codes and all (a helper of
the conformance tests, not a test module).

fmpy raises on an error status and keeps its own view of the state; the conformance tests
need the raw status of every call, the messages the FMU logged with each, and a choice of
how the library is loaded (``RTLD_GLOBAL``, as many C and C++ hosts load FMUs). Run as a
script it is the pair probe of test_conformance: it loads two FMUs into one process, the
first with ``RTLD_GLOBAL``, and checks that each still computes its own outputs.
"""

from __future__ import annotations

import ctypes
import json
import math
import sys
import zipfile
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

_LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
_ALLOCATE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
_FREE = CFUNCTYPE(None, c_void_p)
_libc = ctypes.CDLL(None)
_libc.calloc.restype = c_void_p
_libc.calloc.argtypes = [c_size_t, c_size_t]
_libc.free.argtypes = [c_void_p]


class _Callbacks(Structure):
    _fields_ = [("logger", _LOGGER), ("allocateMemory", _ALLOCATE), ("freeMemory", _FREE),
                ("stepFinished", c_void_p), ("componentEnvironment", c_void_p)]


class Fmu:
    """An extracted native FMU: its description, value references and library."""

    def __init__(self, folder: Path, mode: int = ctypes.RTLD_LOCAL) -> None:
        self.folder = folder
        self.root = ET.parse(folder / "modelDescription.xml").getroot()
        self.guid = self.root.get("guid", "")
        cosim = self.root.find("CoSimulation")
        assert cosim is not None
        self.identifier = cosim.get("modelIdentifier", "")
        self.variables = {v.get("name", ""): v for v in self.root.iter("ScalarVariable")}
        self.refs = {n: int(v.get("valueReference", "-1")) for n, v in self.variables.items()}
        self.library = ctypes.CDLL(str(folder / "binaries" / "linux64" /
                                       f"{self.identifier}.so"), mode=mode)
        f = self.library
        f.fmi2Instantiate.restype = c_void_p
        f.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p,
                                      POINTER(_Callbacks), c_int, c_int]
        f.fmi2FreeInstance.restype = None
        f.fmi2FreeInstance.argtypes = [c_void_p]
        f.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]
        f.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int,
                                          c_double]

    def instantiate(self, name: str = "probe", logging: bool = True) -> Instance:
        return Instance(self, name, logging)


def extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


class Instance:
    """One instance: ``call(function, *args)`` returns the raw status; ``messages`` holds
    (status, category, text) of everything the FMU logged."""

    def __init__(self, fmu: Fmu, name: str, logging: bool) -> None:
        self.fmu = fmu
        self.messages: list[tuple[int, str, str]] = []

        def log(_env: Any, _name: bytes, status: int, category: bytes, text: bytes) -> None:
            self.messages.append((status, category.decode(), text.decode()))

        self._keep = (_LOGGER(log), _ALLOCATE(_libc.calloc),
                      _FREE(_libc.free))
        self.callbacks = _Callbacks(self._keep[0], self._keep[1], self._keep[2], None, None)
        self.component = fmu.library.fmi2Instantiate(
            name.encode(), 1, fmu.guid.encode(), b"file:///tmp", ctypes.byref(self.callbacks),
            0, int(logging))
        assert self.component, f"{fmu.identifier} refused to instantiate: {self.messages}"

    def call(self, function: str, *args: Any) -> int:
        return int(getattr(self.fmu.library, function)(c_void_p(self.component), *args))

    def refs(self, names: list[str] | tuple[str, ...]) -> Any:
        return (c_uint * len(names))(*(self.fmu.refs[n] for n in names))

    def set_real(self, **values: float) -> int:
        names = list(values)
        return self.call("fmi2SetReal", self.refs(names), c_size_t(len(names)),
                         (c_double * len(names))(*values.values()))

    def get_real(self, *names: str) -> dict[str, float]:
        out = (c_double * len(names))()
        status = self.call("fmi2GetReal", self.refs(names), c_size_t(len(names)), out)
        assert status == OK, (status, self.messages)
        return dict(zip(names, out, strict=True))

    def setup(self, start: float = 0.0) -> int:
        return self.call("fmi2SetupExperiment", 0, 0.0, start, 0, 0.0)

    def initialize(self, **values: float) -> None:
        for status in (self.setup(), self.call("fmi2EnterInitializationMode"),
                       self.set_real(**values), self.call("fmi2ExitInitializationMode")):
            assert status == OK, self.messages

    def step(self, t: float, h: float) -> int:
        return self.call("fmi2DoStep", c_double(t), c_double(h), 1)

    def free(self) -> None:
        self.fmu.library.fmi2FreeInstance(c_void_p(self.component))


# ----------------------------------------------------------------- the pair probe
#: What each model is set to and what its outputs must then be, from first principles
#: (the closed form for CrashPulse, a parabola for the occupant, the belt's law), after
#: STEPS steps of H.
H, STEPS = 1e-4, 300


def _expected(model: str, t: float) -> dict[str, float]:
    if model == "CrashPulse":  # free impact, loading phase: x = (v / w) sin(w t)
        w = 15.0 / 0.55
        return {"x": 15.0 / w * math.sin(w * t), "v": 15.0 * math.cos(w * t),
                "mass": 1300.0}
    if model == "Occupant":  # m x'' = -F_belt: x = v t - F t^2 / (2 m)
        return {"x": 12.5 * t - 2000.0 / 80.0 * t * t / 2.0, "v": 12.5 - 2000.0 / 80.0 * t,
                "mass": 80.0}
    if model == "TorsoPelvisOccupant":  # 50 m/s2 on both bodies: the spine stays relaxed
        x = 12.5 * t - 50.0 * t * t / 2.0
        return {"x_torso": x, "x_pelvis": x, "v_pelvis": 12.5 - 50.0 * t, "torso_mass": 40.0}
    if model == "Contact":  # 0.05 m past its gap, below its force limit
        return {"F": 1e5 * (0.1 - 0.05), "penetration": 0.05, "gap": 0.05}
    if model == "Airbag":  # full by 10 ms, 0.05 m past its gap, below its vent force
        return {"F": 1e5 * (0.1 - 0.05), "penetration": 0.05, "fill": 1.0, "gap": 0.05}
    # Belt held at 0.1 m of excursion: k (d - slack + pretension) once fired at 0
    return {"F": 1e5 * (0.1 - 0.03 + 0.02), "excursion": 0.1, "slack": 0.03}


_SETTINGS = {
    "CrashPulse": {"mass": 1300.0, "speed": 15.0, "x_max": 0.55, "e": 0.2},
    "Occupant": {"mass": 80.0, "speed": 12.5, "F_belt": 2000.0},
    "Belt": {"x_occupant": 0.1, "slack": 0.03, "stiffness": 1e5, "pretension": 0.02,
             "fire_time": 0.0},
    "Airbag": {"x_occupant": 0.1, "fire_time": 0.0, "fill_time": 0.01, "gap": 0.05,
               "stiffness": 1e5, "damping": 0.0, "vent_force": 1e6},
    "TorsoPelvisOccupant": {"torso_mass": 40.0, "pelvis_mass": 40.0, "speed": 12.5,
                            "F_shoulder": 2000.0, "F_lap": 2000.0},
    "Contact": {"x_body": 0.1, "gap": 0.05, "stiffness": 1e5, "damping": 0.0,
                "force_limit": 1e6},
}


def probe_pair(first: Path, second: Path) -> list[str]:
    """Load ``first`` with RTLD_GLOBAL, then ``second`` (RTLD_LOCAL), run both side by side
    and return what is wrong (nothing when each computes its own outputs)."""
    fmus = [Fmu(first, ctypes.RTLD_GLOBAL), Fmu(second, ctypes.RTLD_LOCAL)]
    instances = [f.instantiate(f.identifier) for f in fmus]
    for inst in instances:
        inst.initialize(**_SETTINGS[inst.fmu.identifier])
    for i in range(STEPS):
        for inst in instances:
            assert inst.step(i * H, H) == OK, inst.messages
    wrong = []
    for inst in instances:
        want = _expected(inst.fmu.identifier, STEPS * H)
        got = inst.get_real(*want)
        for name, value in want.items():
            # The exact steppers agree with these forms to rounding: 1e-9 of the scale
            # (a metre, 10 m/s, 10 kN) is far below any mix-up and far above rounding.
            scale = max(abs(value), 1.0)
            if not abs(got[name] - value) <= 1e-9 * scale:
                wrong.append(f"{inst.fmu.identifier}.{name} = {got[name]!r}, "
                             f"expected {value!r}")
    for inst in instances:
        inst.free()
    return wrong


if __name__ == "__main__":
    problems = probe_pair(Path(sys.argv[1]), Path(sys.argv[2]))
    print(json.dumps(problems))
    sys.exit(1 if problems else 0)
