"""The pythonfmu build's deviations from FMI 2.0 that the slave kit can close (the others
are listed in docs/fmu.md): a step after fmi2Terminate, an unknown value reference given
to fmi2SetReal, another model's serialised state, and calls out of FMI 2.0's calling
sequence (an output set, a step in Initialization Mode or off the FMU's clock, a value read
before initialisation, a set or a second fmi2Terminate after terminate), each refused in
the native build's words."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from crashfmu.fmu.host import FmuInstance


def test_a_step_after_terminate_is_refused(fmu_dir: Path) -> None:
    with FmuInstance(fmu_dir / "CrashPulse.fmu", "late") as inst:
        inst.initialize()
        inst.step(1e-4)
        inst.slave.terminate()
        with pytest.raises(FMICallException, match="discard"):
            inst.step(1e-4)
        assert "the instance was terminated" in inst.messages[-1].text
        assert inst.messages[-1].status == "ERROR"
        inst.reset()  # a reset brings it back
        inst.initialize()
        inst.step(1e-4)


def test_an_unknown_value_reference_is_refused_not_fatal(fmu_dir: Path) -> None:
    # pythonfmu answers its own KeyError with fmi2Fatal (and a later crash of the host);
    # the kit logs the reference at ERROR and sets the others.
    with FmuInstance(fmu_dir / "CrashPulse.fmu", "unknown") as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.slave.setReal([999, inst.ref("mass")], [1.0, 1234.0])
        assert "no Real variable with value reference 999" in inst.messages[-1].text
        assert inst.messages[-1].status == "ERROR"
        inst.slave.exitInitializationMode()
        assert inst.get("mass") == {"mass": 1234.0}
        inst.step(1e-4)


def test_another_models_state_restores_nothing(fmu_dir: Path) -> None:
    with FmuInstance(fmu_dir / "CrashPulse.fmu", "vehicle") as vehicle:
        vehicle.initialize(speed=20.0)
        vehicle.step(1e-3)
        foreign = vehicle.serialize(vehicle.get_state())
    with FmuInstance(fmu_dir / "Occupant.fmu", "occupant") as occupant:
        occupant.initialize(speed=5.0)  # CrashPulse's state has an Occupant's mass, speed
        before = occupant.get("x", "v", "speed")
        # (At its own time: the host's clock stays where the FMU's is, which restores
        # nothing, so that the steps below start on the FMU's clock.)
        occupant.set_state((occupant.deserialize(foreign)[0], occupant.time))
        assert "a state that is not one of its own" in occupant.messages[-1].text
        assert occupant.get("x", "v", "speed") == before
        own = occupant.serialize(occupant.get_state())  # its own still restores
        occupant.step(1e-3)
        occupant.set_state(occupant.deserialize(own))
        assert occupant.get("x", "v", "speed") == before


# ------------------------------------------------- calls out of FMI 2.0's sequence
def _attempt(inst: FmuInstance, call: Callable[[], object]) -> tuple[str, list[str], object]:
    """The status ``call`` returned ("OK" when fmpy did not raise), the ERROR messages it
    logged, and what it returned."""
    heard = len(inst.messages)
    try:
        got, status = call(), "OK"
    except FMICallException as error:
        got, status = None, {2: "Discard", 3: "Error"}.get(error.status, str(error.status))
    return status, inst.errors_since(heard), got


def _native(inst: FmuInstance) -> bool:
    """Whether ``inst`` is a native build (pythonfmu's needs its execution tool)."""
    return not inst.model_description.coSimulation.needsExecutionTool


def _refused(inst: FmuInstance, call: Callable[[], object], pythonfmu_status: str,
             said: str) -> object:
    """Assert ``call`` is refused with a message saying ``said``: fmi2Error by the native
    build; by the pythonfmu build with ``pythonfmu_status`` (Discard for a step, else OK:
    what its wrapper lets the kit say; docs/fmu.md lists each), the message at ERROR."""
    status, errors, got = _attempt(inst, call)
    assert status == ("Error" if _native(inst) else pythonfmu_status)
    assert len(errors) == 1
    assert said in errors[0], errors
    return got


def test_a_host_cannot_set_an_output(any_crashpulse: Path) -> None:
    # The vendor set x = 1.0 after initialisation: OK, and the next step started there.
    with FmuInstance(any_crashpulse, "set") as inst, \
            FmuInstance(any_crashpulse, "twin") as twin:
        for each in (inst, twin):
            each.initialize()
            each.step(1e-3)
        ref = inst.ref("x")
        _refused(inst, lambda: inst.slave.setReal([ref], [1.0]), "OK",
                 f"CrashPulse has no Real variable with value reference {ref} that a host "
                 f"may set (only parameters and inputs)")
        if _native(inst):
            return  # in the error state now
        assert inst.get("x") == twin.get("x")
        inst.step(1e-3)
        twin.step(1e-3)
        assert inst.get("x", "v") == twin.get("x", "v")  # the same bits: nothing was set


def test_no_step_before_initialisation_ends(any_crashpulse: Path) -> None:
    # The vendor stepped in Initialization Mode with mass = -1: OK, and it integrated.
    with FmuInstance(any_crashpulse, "early") as inst:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(mass=-1.0)
        _refused(inst, lambda: inst.slave.doStep(0.0, 1e-3), "Discard",
                 "CrashPulse: fmi2DoStep is not allowed while the instance is in "
                 "initialisation mode")
        assert inst.get("x") == {"x": 0.0}  # nothing was integrated


def test_a_step_must_start_on_the_fmus_clock(any_crashpulse: Path) -> None:
    with FmuInstance(any_crashpulse, "clock") as inst:
        inst.initialize()
        inst.slave.doStep(0.0, 1e-3)
        # Rounding of a host's t = i h against the FMU's sum is taken (the native core's
        # bound: 1e-9 of max(|t|, h), at most 1e-3 h; here 1e-12 s, 1e-15 s is within).
        inst.slave.doStep(1e-3 + 1e-15, 1e-3)
        _refused(inst, lambda: inst.slave.doStep(4e-3, 1e-3), "Discard",
                 "CrashPulse refused the step at t = 0.0040000000000000001 s: the instance "
                 "is at t = 0.0020000000000010001 s; a step starts where the last one ended")
        if _native(inst):
            return
        inst.slave.doStep(2e-3 + 1e-15, 1e-3)  # from where it is, it steps on
        state = inst.slave.getFMUstate()
        inst.slave.doStep(3e-3 + 1e-15, 1e-3)
        inst.slave.setFMUstate(state)  # a restored state brings its clock back
        inst.slave.doStep(3e-3, 1e-3)  # (fmpy raises if it is refused)


def test_no_value_before_initialisation(any_crashpulse: Path) -> None:
    with FmuInstance(any_crashpulse, "unread") as inst:
        got = _refused(inst, lambda: inst.slave.getReal([inst.ref("v")]), "OK",
                       "CrashPulse: fmi2GetReal is not allowed while the instance is "
                       "instantiated")
        if not _native(inst):
            assert got is not None
            assert all(math.isnan(v) for v in got)  # type: ignore[attr-defined]


def test_nothing_is_set_or_terminated_after_terminate(any_crashpulse: Path) -> None:
    with FmuInstance(any_crashpulse, "ended") as inst:
        inst.initialize()
        inst.step(1e-3)
        inst.slave.terminate()
        before = inst.get("F_ext", "x")
        ref = inst.ref("F_ext")
        _refused(inst, lambda: inst.slave.setReal([ref], [5.0]), "OK",
                 "CrashPulse: fmi2SetReal is not allowed while the instance is terminated")
        if _native(inst):
            return
        assert inst.get("F_ext", "x") == before  # values stay readable, and unchanged
        _refused(inst, inst.slave.terminate, "OK",
                 "CrashPulse: fmi2Terminate is not allowed while the instance is terminated")


def test_a_saved_state_given_to_a_fresh_instance_steps_on(any_crashpulse: Path) -> None:
    # (a reviewer) A host that restores a state saved at t = 0.01 s into an instance only
    # instantiated, and steps on from there: the native build takes it, and so did the
    # pythonfmu build until its calling-sequence checks refused the step as "instantiated".
    with FmuInstance(any_crashpulse, "saved") as first:
        first.initialize()
        for i in range(100):
            first.slave.doStep(i * 1e-4, 1e-4)
        saved = first.slave.serializeFMUstate(first.slave.getFMUstate())
        first.slave.doStep(0.01, 1e-4)
        expected = first.get("x", "v")
    with FmuInstance(any_crashpulse, "fresh") as fresh:
        fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(saved))
        status, errors, _ = _attempt(fresh, lambda: fresh.slave.doStep(0.01, 1e-4))
        assert (status, errors) == ("OK", [])
        assert fresh.get("x", "v") == expected  # the same step from the same state
