"""What every crashfmu pythonfmu slave shares: its variables registered from the model's
spec, refusals that never raise into pythonfmu, fast getters, and an FMU state that is
checked before anything is restored.

pythonfmu 0.7.0 turns a Python exception in a slave method into fmi2Fatal and releases the
instance twice (a later segfault of the host), so nothing here raises: problems are logged
at ERROR and answered with a refused step (fmi2Discard). Calls out of FMI 2.0's calling
sequence (a step before initialisation ends or off the FMU's clock, a value read before
initialisation, an output set, anything but a read after fmi2Terminate) are logged at ERROR
in the native build's words and do nothing (docs/fmu.md says what a host sees of each,
since pythonfmu answers most with fmi2OK whatever the slave does). Bundled into each FMU under this
name of its own (crashfmu_<model>_kit); it imports only the standard library and pythonfmu.

The FMU state is a dict of every variable and the kit's own keys (the state format's
version, the model's name, the clock, where the calling sequence was); serialised, it is
that dict as canonical JSON, a newline and the SHA-256 of the JSON. fmi2SetFMUstate
restores nothing from a state that fails any check (damaged bytes, an unknown version,
another model's, a variable missing or of the wrong type): it logs what is wrong and what
was expected, and the instance is as it was (docs/fmu.md, "State, reset, several
instances").

A slave is then a few lines: its spec, how to build its physics from parameter values, and
its step (see ``SpecSlave``).

pythonfmu 0.7.0's binary also corrupts the heap of a Python host at exit; each instance asks
for the fix of ``release_interpreter_state_at_exit``.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import json
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pythonfmu import (
    Boolean,
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)
from pythonfmu.enums import Fmi2Initial, Fmi2Status

#: The FMU state's own keys beside the variables: its format's version, the model's name,
#: the instance's time and where its calling sequence was.
_FORMAT_KEY = "__crashfmu_state_format__"
_MODEL_KEY = "__crashfmu_model__"
_CLOCK_KEY = "__crashfmu_clock__"
_SEQUENCE_KEY = "__crashfmu_sequence__"
#: The version of the state's format this kit writes and reads: a state of any other is
#: refused, not misread. Version 1: the serialised state is the state as canonical JSON
#: (keys sorted, no spaces, ASCII), a newline, and the SHA-256 of that JSON in 64
#: lowercase hex digits. (Before it, states were pythonfmu's plain JSON, unchecked.)
STATE_FORMAT = 1
#: What ``_fmu_state_from_bytes`` gives for bytes it refuses: why, for fmi2SetFMUstate to
#: log (pythonfmu deserialises on the class, with no instance to log through).
_REFUSED_KEY = "__crashfmu_refused_state__"
_HEX_DIGITS = frozenset(b"0123456789abcdef")

#: The instance's state in FMI 2.0's co-simulation calling sequence, as the native
#: build's adapter names it in its messages (pythonfmu keeps none the slave can read).
_INSTANTIATED = "instantiated"
_INITIALIZATION_MODE = "in initialisation mode"
_STEP_COMPLETE = "running (step complete)"
_TERMINATED = "terminated"
_SEQUENCE = (_INSTANTIATED, _INITIALIZATION_MODE, _STEP_COMPLETE, _TERMINATED)


#: The pythonfmu binaries whose interpreter state is released at exit, by their dlopen handle.
_RELEASED_AT_EXIT: set[int] = set()


def release_interpreter_state_at_exit(resources: str | None, model_identifier: str) -> None:
    """Have this FMU's pythonfmu binary drop its interpreter state before the C exit handlers.

    pythonfmu 0.7.0's binary (``PySlaveInstance.cpp``) holds its interpreter state in a
    namespace-scope ``std::shared_ptr<PyState> pyState`` and empties it in
    ``finalizePythonInterpreter``, which its ``__attribute__((destructor))``
    ``onLibraryUnload`` calls. Its C++ symbols bound as unique make the library one that
    dlclose (fmpy's ``freeLibrary``) never unloads, so it is still loaded when the process
    exits; then the C runtime runs the static destructor of ``pyState`` first (an exit
    handler: the 128-byte block of the state and its counts is freed) and the destructor
    function after it (``_dl_fini``), whose ``pyState = nullptr`` releases that freed
    block a second time: a read and an atomic decrement of its use count in freed heap
    memory. Where the allocator has put the block decides what that breaks; sometimes it
    is a free list, and the host aborts after its work is done ("corrupted double-linked
    list", SIGABRT). Calling the binary's exported ``finalizePythonInterpreter`` from a
    Python exit handler, which runs before any of those, empties ``pyState`` while its
    block is alive; both later calls then find an empty pointer. In a Python host the
    state's own thread has nothing to finalise (the host started the interpreter), so the
    release only frees the block.

    Only a binary already loaded into this process is touched (``RTLD_NOLOAD``), once; a
    slave made outside an FMU (by pythonfmu's builder, or in a test) has no binary, and
    anything that goes wrong is left as it was: this must never raise into pythonfmu.
    """
    if resources is None or not sys.platform.startswith("linux"):
        return  # the defect is in the ELF destructor path; other platforms unload otherwise
    binary = Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"
    try:
        library = ctypes.CDLL(str(binary), mode=os.RTLD_NOLOAD)
        release = library.finalizePythonInterpreter
    except (OSError, AttributeError):  # not loaded here, or a pythonfmu without the defect
        return
    handle = int(library._handle)
    if handle not in _RELEASED_AT_EXIT:
        release.argtypes, release.restype = [], None
        _RELEASED_AT_EXIT.add(handle)
        atexit.register(release)


def described(table: dict[str, Any], name: str) -> str:
    """A variable's description with its unit, from its model's table: "... [m/s]"."""
    entry = table[name]
    return f"{entry.description} [{entry.unit}]" if entry.unit else entry.description


def ends_past_stop(stop: float | None, end: float, step_size: float) -> bool:
    """Whether a step of ``step_size`` that ends at ``end`` ends past the stop time
    ``stop`` (None: the host set none) by more than 1e-9 max(|stop|, step_size): the
    native core's ends_by_stop. That is fmpy's rule (math.isclose, rel_tol 1e-9: a last
    point within 1e-9 of the stop time is not shortened to it), with no cap at 1e-3 of the
    step as the clock's check has: an end past the stop by rounding is harmless, and with
    steps below 1e-6 of the stop time the cap refused fmpy's last step. A step size that
    is no finite number > 0 is not refused here (NaN and infinities compare False, a step
    back ends before the stop) but by the model, as it was before this check."""
    return stop is not None and end - stop > 1e-9 * max(abs(stop), step_size)


class SpecSlave(Fmi2Slave):  # type: ignore[misc]  # pythonfmu carries no annotations
    """A slave whose variables all come from its model's spec (``crashfmu.model.spec``).

    Subclasses set ``spec`` (a ``ModelSpec``; the class must bear its name), implement
    ``build(values)`` (the physics object from parameter values; may raise ValueError for
    values it refuses) and ``step(t, h)`` (may raise ValueError or RuntimeError for a step
    the model refuses: the refusal is logged and the step Discarded), and may give
    ``getters`` for outputs that are computed rather than read off the physics object.

    Inputs are attributes of the slave; outputs and local state are the physics object's
    attributes (``Signal.attribute`` where the name differs) and are restored from saved
    states; calculated parameters are the attributes of the physics object's ``params``.
    """

    spec: Any = None
    author = "crashfmu"
    #: Attributes of the slave itself (not of the physics object, not variables) that a
    #: step changes and an FMU state must carry, so that a host that rolls back gets what
    #: the model did then (MeasuredPulse: whether the record's end has been noted). Each
    #: is saved under ``__crashfmu_slave_<name>__`` and must keep its type.
    state_attributes: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.spec is not None:
            # pythonfmu reads these from the class when it writes the model description.
            cls.description = cls.spec.description
            cls.default_experiment = DefaultExperiment(
                start_time=0.0, stop_time=cls.spec.stop_time, step_size=cls.spec.step_size)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        release_interpreter_state_at_exit(self.resources, type(self).__name__)
        spec = self.spec
        self.model_label = spec.name
        self._table = spec.parameters
        self.refusal: str | None = None  # why this instance refuses to step, if it does
        self.terminated = False  # no step after fmi2Terminate (until a reset)
        self.refusal_reason = ""  # the same, as a refused step tells it
        self.initialized = False  # fixed parameters are frozen once initialised
        self.fmi_state = _INSTANTIATED  # where the calling sequence is (as the native's)
        self.clock: float | None = 0.0  # the instance's time (None: not known)
        self.stop: float | None = None  # the stop time the host set, if it did
        for name, p in spec.parameters.items():
            setattr(self, name, p.default)
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=described(spec.parameters, name),
                setter=self._parameter_setter(name)))
        # The model exists from the start (with the defaults), so every getter works before
        # initialisation; valid parameters set later rebuild it.
        self.model = self.build(self._values())
        for name in spec.inputs:
            setattr(self, name, 0.0)
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                description=described(spec.inputs, name)))
        computed = self.getters()
        for causality, table in ((Fmi2Causality.output, spec.outputs),
                                 (Fmi2Causality.local, spec.locals)):
            for name, signal in table.items():
                attribute = signal.attribute or name
                getter = computed.get(name) or self._reader(attribute)
                setter = None if name in computed else self._writer(
                    attribute, int if signal.integer else float)
                kind = Integer if signal.integer else Real
                # Calculated, as the spec's descriptions say: each follows from the
                # parameters and inputs at initialisation (v = speed, a = g).
                self.register_variable(kind(
                    name, causality=causality,
                    variability=(Fmi2Variability.discrete if signal.integer
                                 else Fmi2Variability.continuous),
                    initial=Fmi2Initial.calculated, description=described(table, name),
                    getter=getter, setter=setter))
        for name in spec.calculated:
            self.register_variable(Real(
                name, causality=Fmi2Causality.calculatedParameter,
                variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                description=described(spec.calculated, name),
                getter=self._calculated_reader(name)))
        # Getters by value reference, for the hot get_real / get_integer below.
        self._getters = {kind: [v.getter if isinstance(v, kind) else None
                                for v in self.vars.values()] for kind in (Real, Integer)}
        #: Every key a state of this instance holds, in the order they are checked.
        self._slave_keys = {f"__crashfmu_slave_{name}__": name
                            for name in self.state_attributes}
        self._state_keys = (*(v.name for v in self.vars.values()), _FORMAT_KEY, _MODEL_KEY,
                            _CLOCK_KEY, _SEQUENCE_KEY, *self._slave_keys)

    def build(self, values: dict[str, float]) -> Any:
        raise NotImplementedError

    def getters(self) -> dict[str, Callable[[], Any]]:
        """Outputs computed from the present inputs, by name (none by default)."""
        return {}

    def _values(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in self._table}

    def _parameter_setter(self, name: str) -> Callable[[float], None]:
        def set_parameter(value: float) -> None:
            if self.initialized:
                self.log(f"{name} is a fixed parameter and cannot change after "
                         f"initialisation; {name} = {value!r} was ignored", Fmi2Status.error)
                return
            setattr(self, name, value)
            try:  # a valid set rebuilds the model; an invalid one is refused at init
                self.model = self.build(self._values())
            except Exception:  # noqa: BLE001 - refused at initialisation, never raised
                return
        return set_parameter

    def _reader(self, name: str) -> Callable[[], Any]:
        """A getter of the model's attribute ``name`` (whatever model is current)."""
        return lambda: getattr(self.model, name)

    def _writer(self, name: str, kind: Callable[[Any], Any]) -> Callable[[Any], None]:
        """A setter of the model's attribute ``name``, for restoring a saved state."""
        return lambda value: setattr(self.model, name, kind(value))

    def _calculated_reader(self, name: str) -> Callable[[], Any]:
        return lambda: getattr(self.model.params, name)

    # --------------------------------------------------------------------- FMI calls
    def _out_of_turn(self, call: str, allowed: tuple[str, ...]) -> bool:
        """Whether ``call`` is out of FMI 2.0's calling sequence now; if so, logged at
        ERROR in the native build's words (which answers it fmi2Error; pythonfmu cannot)."""
        if self.fmi_state in allowed:
            return False
        self.log(f"{self.model_label}: {call} is not allowed while the instance is "
                 f"{self.fmi_state}", Fmi2Status.error)
        return True

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None) -> None:
        if self._out_of_turn("fmi2SetupExperiment", (_INSTANTIATED,)):
            return
        # The native core's core_experiment, in its words: pythonfmu answers fmi2OK
        # whatever is logged (the native build says fmi2Error, and fmi2Warning for the
        # warning).
        if not math.isfinite(start_time):
            self.log(f"{self.model_label}: fmi2SetupExperiment refused: startTime = "
                     f"{start_time!r} s is not allowed: the start time must be a finite "
                     f"number", Fmi2Status.error)
            return
        if stop_time is not None and not (math.isfinite(stop_time)
                                          and stop_time >= start_time):
            self.log(f"{self.model_label}: fmi2SetupExperiment refused: stopTime = "
                     f"{stop_time!r} s is not allowed: a stop time must be a finite number "
                     f"no earlier than the start time, {start_time!r} s", Fmi2Status.error)
            return
        self.clock = float(start_time)
        self.stop = None if stop_time is None else float(stop_time)
        if start_time != 0.0:
            self.log(f"{self.model_label} counts time from first contact; the start time "
                     f"{start_time:g} s is taken as that moment", Fmi2Status.warning)

    def enter_initialization_mode(self) -> None:
        if not self._out_of_turn("fmi2EnterInitializationMode", (_INSTANTIATED,)):
            self.fmi_state = _INITIALIZATION_MODE

    def exit_initialization_mode(self) -> None:
        if self._out_of_turn("fmi2ExitInitializationMode", (_INITIALIZATION_MODE,)):
            return
        self.fmi_state = _STEP_COMPLETE
        try:
            model = self.build(self._values())
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            self.refusal = f"{self.model_label} refused its parameters: {error}"
            self.refusal_reason = f"its parameters were refused ({error})"
            self.log(f"{self.refusal}; every step will be refused", Fmi2Status.error)
        else:
            self.refusal = None
            self.model = model
        self.initialized = True

    def terminate(self) -> None:
        if self._out_of_turn("fmi2Terminate", (_STEP_COMPLETE,)):
            return
        self.terminated = True
        self.fmi_state = _TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.fmi_state in (_INSTANTIATED, _INITIALIZATION_MODE):
            self._out_of_turn("fmi2DoStep", (_STEP_COMPLETE,))
            return False
        if self.terminated:
            self.log(f"{self.model_label} refused the step at t = {current_time!r} s: the "
                     f"instance was terminated (fmi2Reset it to run again)", Fmi2Status.error)
            return False
        if self.refusal is not None:
            # Each refused step says why (a host that reads only the failed call's message
            # learns it), as a refused step: not a copy of initialisation's message.
            self.log(f"{self.model_label} refused the step at t = {current_time!r} s, as "
                     f"it refuses every step: {self.refusal_reason}", Fmi2Status.error)
            return False
        clock = self.clock
        if clock is not None and math.isfinite(step_size) and step_size > 0.0 and not (
                abs(current_time - clock) <= min(1e-9 * max(abs(clock), step_size),
                                                 1e-3 * step_size)):
            # The native core's core_on_clock and message: a step starts where the last
            # one ended, to the rounding of t = i h against a sum of steps.
            self.log(f"{self.model_label} refused the step at t = {current_time:.17g} s: "
                     f"the instance is at t = {clock:.17g} s; a step starts where the last "
                     f"one ended (restore a saved FMU state to go back)", Fmi2Status.error)
            return False
        end = current_time + step_size
        if ends_past_stop(self.stop, end, step_size):
            # The native core's check and message: FMI 2.0 asks for an error there.
            self.log(f"{self.model_label} refused the step at t = {current_time:.17g} s: "
                     f"the step of {step_size!r} s from t = {current_time:.17g} s would end "
                     f"at t = {end!r} s, past the stop time {self.stop!r} s the host set "
                     f"at initialisation; a step may end at the stop time at the latest",
                     Fmi2Status.error)
            return False
        try:
            self.step(current_time, step_size)
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            self.log(f"{self.model_label} refused the step at t = {current_time!r} s: "
                     f"{error}; the state is unchanged", Fmi2Status.error)
            return False
        self.clock = current_time + step_size
        return True

    def step(self, current_time: float, step_size: float) -> None:
        raise NotImplementedError

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(Real, vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(Integer, vrs, values)

    def _set(self, kind: Any, vrs: list[int], values: list[Any]) -> None:
        # pythonfmu's own set_* raise on a reference they do not know, which it turns
        # into fmi2Fatal; here the value is refused with a message and the rest is set.
        # A host may set parameters and inputs only (outputs and locals have setters for
        # restoring a saved state), and nothing once terminated.
        if self._out_of_turn(f"fmi2Set{kind.__name__}",
                             (_INSTANTIATED, _INITIALIZATION_MODE, _STEP_COMPLETE)):
            return
        for vr, value in zip(vrs, values, strict=False):
            variable = self.vars.get(vr)
            if (not isinstance(variable, kind) or variable.setter is None
                    or variable.causality not in (Fmi2Causality.parameter,
                                                  Fmi2Causality.input)):
                self.log(f"{self.model_label} has no {kind.__name__} variable with value "
                         f"reference {vr} that a host may set (only parameters and "
                         f"inputs); {value!r} was ignored", Fmi2Status.error)
                continue
            variable.setter(value)

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get(Real, vrs, math.nan)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(Integer, vrs, 0)

    def _get(self, kind: Any, vrs: list[int], missing: Any) -> list[Any]:
        getters: list[Any] = self._getters[kind]
        if self.fmi_state == _INSTANTIATED and vrs:
            # FMI 2.0 has no values before initialisation; the native build answers
            # fmi2Error, and pythonfmu can only say OK: no value, and why.
            self._out_of_turn(f"fmi2Get{kind.__name__}", (_INITIALIZATION_MODE,))
            return [missing for _ in vrs]
        try:
            return [getters[vr]() for vr in vrs]
        except (IndexError, TypeError):  # a reference that is not of this type
            self.log(f"{self.model_label} has no {kind.__name__} variable with value "
                     f"reference in {list(vrs)!r}", Fmi2Status.error)
            return [getters[vr]() if 0 <= vr < len(getters) and getters[vr] else missing
                    for vr in vrs]

    # pythonfmu's own get_boolean, get_string, set_boolean and set_string raise a TypeError
    # for a variable of another type (every variable of the kit's models is a Real or an
    # Integer), which its wrapper turns into fmi2Fatal and the double release of the
    # instance's objects "When something is wrong" in docs/fmu.md tells of; here the call
    # is refused in the native build's words, nothing is set and what is read is False
    # or "" (pythonfmu answers fmi2OK: it has no fmi2Error short of the fatal path).
    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._typed(Boolean, vrs, False, super().get_boolean)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._typed(String, vrs, "", super().get_string)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._typed(Boolean, vrs, None, lambda v: super(SpecSlave, self).set_boolean(v, values))

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._typed(String, vrs, None, lambda v: super(SpecSlave, self).set_string(v, values))

    def _typed(self, kind: Any, vrs: list[int], missing: Any,
               call: Callable[[list[int]], Any]) -> Any:
        """``call(vrs)`` when every reference is a variable of ``kind``; else the refusal
        logged at ERROR, and ``missing`` for each (a set: nothing)."""
        if all(isinstance(self.vars.get(vr), kind) for vr in vrs):
            return call(vrs)
        direction = "Set" if missing is None else "Get"
        self.log(f"{self.model_label}: fmi2{direction}{kind.__name__} refused: the model has "
                 f"no {kind.__name__} (value references {list(vrs)!r})", Fmi2Status.error)
        return None if missing is None else [missing for _ in vrs]

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        state = super()._get_fmu_state()  # every variable, by name
        state[_FORMAT_KEY] = STATE_FORMAT
        state[_MODEL_KEY] = self.model_label  # so that no other model's state is taken
        state[_CLOCK_KEY] = self.clock  # where the next step starts
        state[_SEQUENCE_KEY] = self.fmi_state  # where the calling sequence was
        for key, name in self._slave_keys.items():
            state[key] = getattr(self, name)
        return state

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        body = json.dumps(state, sort_keys=True, separators=(",", ":")).encode("ascii")
        return body + b"\n" + hashlib.sha256(body).hexdigest().encode("ascii")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        """The state in serialised bytes, or, for bytes that are none, a dict that says
        why, which fmi2SetFMUstate logs and restores nothing from. (pythonfmu 0.7.0 calls
        this on the class: there is no instance to log through, and it answers
        fmi2DeSerializeFMUstate with fmi2OK unless this raises, which is fmi2Fatal.)"""
        body, newline, digest = bytes(state).rpartition(b"\n")
        if not newline or len(digest) != 64 or not _HEX_DIGITS.issuperset(digest):
            return {_REFUSED_KEY: (
                f"the bytes given to fmi2DeSerializeFMUstate are no serialised state of "
                f"format version {STATE_FORMAT} (canonical JSON, a newline and the SHA-256 "
                f"of the JSON in 64 hex digits): they do not end in such a checksum (cut "
                f"short, or of another format)")}
        found = hashlib.sha256(body).hexdigest()
        if found != digest.decode("ascii"):
            return {_REFUSED_KEY: (
                f"the bytes given to fmi2DeSerializeFMUstate are damaged: they end in the "
                f"SHA-256 checksum {digest[:12].decode()}..., but the bytes before it give "
                f"{found[:12]}...")}
        try:
            restored = json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):  # made so on purpose
            restored = None
        if not isinstance(restored, dict):
            return {_REFUSED_KEY: "the bytes given to fmi2DeSerializeFMUstate match their "
                                  "checksum but hold no JSON object (no state of crashfmu's)"}
        return restored

    def _misfit(self, state: Any) -> str | None:
        """Why ``state`` is no state this instance can restore, or None when it is one: of
        this format's version and this model, with every key it saves and no other, each
        variable's value of its type."""
        label = self.model_label
        if not isinstance(state, dict):
            return "it is no FMU state of crashfmu's"
        if _REFUSED_KEY in state:
            return str(state[_REFUSED_KEY])
        version = state.get(_FORMAT_KEY)
        if type(version) is not int or version != STATE_FORMAT:
            named = "names no format version" if version is None else \
                f"is of format version {version!r}"
            return f"the state {named}; this build reads version {STATE_FORMAT} only"
        model = state.get(_MODEL_KEY)
        if model != label:
            return (f"it is a state of {model!r}, not of {label!r}" if model is not None
                    else f"the state names no model; it must be {label}'s")
        missing = [key for key in self._state_keys if key not in state]
        if missing:
            return (f"the state lacks {', '.join(missing)}; a state of {label} holds every "
                    f"variable of it and the kit's own keys ({', '.join(self._state_keys)})")
        known = set(self._state_keys)
        extra = sorted(key for key in state if key not in known)
        if extra:
            return (f"the state holds {', '.join(extra)}, which {label} has no variable "
                    f"of (a state of another build?)")
        for variable in self.vars.values():
            value = state[variable.name]
            whole = isinstance(variable, Integer)
            if type(value) is not int and (whole or type(value) is not float):
                return (f"the state's {variable.name} = {value!r} is no "
                        f"{'whole number (Integer)' if whole else 'number (Real)'}")
        for key, name in self._slave_keys.items():
            kind = type(getattr(self, name))
            if type(state[key]) is not kind:
                return (f"the state's {key} = {state[key]!r} is no {kind.__name__}, as "
                        f"{label}'s {name} is")
        clock = state[_CLOCK_KEY]
        if clock is not None and type(clock) not in (int, float):
            return f"the state's time {clock!r} is no number"
        if state[_SEQUENCE_KEY] not in _SEQUENCE:
            return (f"the state's place in the calling sequence, "
                    f"{state[_SEQUENCE_KEY]!r}, is none of {', '.join(_SEQUENCE)}")
        return None

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        # Nothing changes until the whole state is checked and its model is built: a
        # state refused leaves the instance as it was, to step on from where it is.
        why = self._misfit(state)
        if why is None:
            why = self._restore(state)
        if why is not None:
            self.log(f"{self.model_label}: fmi2SetFMUstate refused: {why}; nothing was "
                     f"restored (the instance is as it was)", Fmi2Status.error)

    def _restore(self, state: dict[str, Any]) -> str | None:
        """Put a checked state back; None, or why not (and then nothing has changed)."""
        values = {name: state[name] for name in self._table}
        try:  # parameters first: the state's model, built from them, takes the rest
            model = self.build(values)
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            return f"{self.model_label} refuses the state's parameters: {error}"
        kept = {name: getattr(self, name) for name in (*self._table, *self.spec.inputs)}
        kept_model = self.model
        try:
            for name, value in values.items():
                setattr(self, name, value)
            self.model = model
            for variable in self.vars.values():  # inputs, outputs and locals
                if variable.name not in self._table and variable.setter is not None:
                    variable.setter(state[variable.name])
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            for name, value in kept.items():
                setattr(self, name, value)
            self.model = kept_model
            return f"it could not be restored ({error})"
        for key, name in self._slave_keys.items():
            setattr(self, name, state[key])
        clock = state[_CLOCK_KEY]  # None: not known
        self.clock = None if clock is None else float(clock)
        # The model is built from the state's parameters: a refusal of the parameters the
        # instance was initialised with no longer holds (the native build steps on too).
        self.refusal, self.refusal_reason = None, ""
        # The instance goes back to where the state's calling sequence was, whatever it
        # was, as the native build's does: a state saved while running makes it run (a
        # fresh instance given one steps on), one saved before initialisation ended takes
        # parameters again and no step, one saved terminated takes no step. (Before, only
        # a running state moved it: one saved while instantiated left a running instance
        # running, at that state's time 0 with its parameters unchecked.)
        sequence = state[_SEQUENCE_KEY]
        self.fmi_state = sequence
        self.initialized = sequence in (_STEP_COMPLETE, _TERMINATED)
        self.terminated = sequence == _TERMINATED
        return None
