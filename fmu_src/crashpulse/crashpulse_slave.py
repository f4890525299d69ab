"""CrashPulse: the spring-mass frontal crash model as an FMI 2.0 co-simulation slave.

A thin layer: it registers the variables named in the model's parameter table, reads the
input, calls the exact stepper of ``crashfmu_model.dynamics`` and exposes its state. The
equations are in README.md beside this file. Inside the FMU, ``crashfmu_model`` is the
project's ``crashfmu.model`` package, bundled under a name no installed package uses.
"""

from __future__ import annotations

import json
import math
from typing import Any

from crashfmu_model.dynamics import CrashPulseModel
from crashfmu_model.parameters import CALCULATED, PARAMETERS, SIGNALS, STATE, CrashParameters
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

_OUTPUTS = ("x", "v", "a", "crush", "F")
_UNREADABLE = "__crashpulse_unreadable_state__"


class CrashPulse(Fmi2Slave):
    """Vehicle (or drop weight) against a crushable structure, stepped exactly."""

    author = "crashfmu"
    description = ("Spring-mass frontal crash pulse (Luo et al. 2023): bilinear hysteretic "
                   "contact stepped exactly; one free impact reproduces the closed form")
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.12, step_size=1e-4)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.refusal: str | None = None  # why this instance refuses to step, if it does
        self.initialized = False  # fixed parameters are frozen once initialised
        self.restoring = False    # ... except while a saved state is put back
        for name, p in PARAMETERS.items():
            setattr(self, name, p.default)
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=f"{p.description} [{p.unit}]",
                setter=self._parameter_setter(name)))
        self.F_ext = 0.0
        self.register_variable(Real(
            "F_ext", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
            description=f"{SIGNALS['F_ext'].description} [N]"))
        # The model exists from the start (with the defaults), so that every getter works
        # before initialisation; valid parameters set later rebuild it.
        self.model = CrashPulseModel(CrashParameters())
        for name in _OUTPUTS:
            self.register_variable(Real(
                name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.exact, description=self._describe(name),
                getter=self._model_getter(name), setter=self._model_setter(name)))
        self.register_variable(Integer(
            "phase", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            initial=Fmi2Initial.exact, description=SIGNALS["phase"].description,
            getter=lambda: self.model.phase, setter=self._model_setter("phase", int)))
        # Internal state that is no output, registered so that pythonfmu saves it with
        # the FMU state (it saves registered variables only).
        for name, attribute in (("x_peak", "x_peak"), ("f_ext_applied", "f_ext")):
            self.register_variable(Real(
                name, causality=Fmi2Causality.local, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.exact,
                description=f"{STATE[name].description} [{STATE[name].unit}]",
                getter=self._model_getter(attribute), setter=self._model_setter(attribute)))
        for name, signal in CALCULATED.items():
            self.register_variable(Real(
                name, causality=Fmi2Causality.calculatedParameter,
                variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                description=f"{signal.description} [{signal.unit}]",
                getter=self._calculated_getter(name)))

        # Getters by value reference, for the hot get_real/get_integer below.
        self._getters = {kind: [v.getter if isinstance(v, kind) else None
                                for v in self.vars.values()] for kind in (Real, Integer)}

    # --------------------------------------------------------------- variable plumbing
    @staticmethod
    def _describe(name: str) -> str:
        signal = SIGNALS[name]
        return f"{signal.description} [{signal.unit}]"

    def _model_getter(self, name: str) -> Any:
        return lambda: getattr(self.model, name)

    def _model_setter(self, name: str, kind: Any = float) -> Any:
        return lambda value: setattr(self.model, name, kind(value))

    def _calculated_getter(self, name: str) -> Any:
        return lambda: getattr(self.model.params, name)

    def _parameter_setter(self, name: str) -> Any:
        def set_parameter(value: float) -> None:
            if self.initialized and not self.restoring:
                self.log(f"{name} is a fixed parameter and cannot change after "
                         f"initialisation; {name} = {value!r} was ignored", Fmi2Status.error)
                return
            setattr(self, name, value)
            # Rebuild the model when the set is valid; an invalid one is reported at
            # initialisation, where the host expects parameter problems.
            try:
                self.model = CrashPulseModel(self._parameters())
            except Exception:  # noqa: BLE001 - reported at initialisation, never raised
                return
        return set_parameter

    def _parameters(self) -> CrashParameters:
        return CrashParameters(**{name: getattr(self, name) for name in PARAMETERS})

    # --------------------------------------------------------------------- FMI calls
    # No method here may raise: pythonfmu 0.7.0 turns a Python exception into fmi2Fatal
    # and releases the instance twice, which crashes the host later (seen here as a
    # segfault at garbage collection). Problems are logged and reported as a refused step.

    def exit_initialization_mode(self) -> None:
        try:
            model = CrashPulseModel(self._parameters())
        except Exception as error:  # noqa: BLE001 - see above: never raise
            # pythonfmu offers no way to fail this call without the fatal path above, so
            # the instance stays refused: the message now, and a refused step later.
            self.refusal = f"CrashPulse refused its parameters: {error}"
            self.log(f"{self.refusal}; every step will be refused", Fmi2Status.error)
        else:
            self.refusal = None
            self.model = model
        self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.refusal is not None:
            self.log(self.refusal, Fmi2Status.error)
            return False
        try:
            self.model.advance(step_size, self.F_ext)
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            self.log(f"CrashPulse refused the step at t = {current_time!r} s: {error}; "
                     f"the state is unchanged", Fmi2Status.error)
            return False
        return True

    # A host reads outputs after every step. pythonfmu's own get_real looks each variable
    # up and checks its type in Python; a list of getters by value reference is faster.
    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get(Real, vrs, math.nan)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(Integer, vrs, 0)

    def _get(self, kind: Any, vrs: list[int], missing: Any) -> list[Any]:
        getters = self._getters[kind]
        try:
            return [getters[vr]() for vr in vrs]
        except (IndexError, TypeError):  # a reference that is not of this type
            self.log(f"CrashPulse has no {kind.__name__} variable with value reference "
                     f"in {list(vrs)!r}", Fmi2Status.error)
            return [getters[vr]() if 0 <= vr < len(getters) and getters[vr] else missing
                    for vr in vrs]

    # pythonfmu restores a saved state through these two; bytes that are not a state of
    # this model must not raise (see above), so they are logged and leave it unchanged.
    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        try:
            restored = json.loads(state.decode("utf-8"))
            if isinstance(restored, dict):
                return restored
        except (UnicodeDecodeError, ValueError):
            pass
        return {_UNREADABLE: True}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if _UNREADABLE in state or not set(PARAMETERS) <= set(state):
            self.log("CrashPulse was given a state that is not a CrashPulse state; "
                     "nothing was restored", Fmi2Status.error)
            return
        self.restoring = True
        try:
            super()._set_fmu_state(state)
        except Exception as error:  # noqa: BLE001 - never raise into pythonfmu
            self.log(f"CrashPulse could not restore the state: {error}", Fmi2Status.error)
        finally:
            self.restoring = False
