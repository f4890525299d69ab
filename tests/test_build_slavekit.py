"""The pythonfmu build's deviations from FMI 2.0 that the slave kit can close (the others
are listed in docs/fmu.md): a step after fmi2Terminate, an unknown value reference given
to fmi2SetReal, and another model's serialised state."""

from __future__ import annotations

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
        occupant.set_state(occupant.deserialize(foreign))
        assert "a state that is not one of its own" in occupant.messages[-1].text
        assert occupant.get("x", "v", "speed") == before
        own = occupant.serialize(occupant.get_state())  # its own still restores
        occupant.step(1e-3)
        occupant.set_state(occupant.deserialize(own))
        assert occupant.get("x", "v", "speed") == before
