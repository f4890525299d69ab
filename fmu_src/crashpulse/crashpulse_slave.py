"""CrashPulse: the spring-mass frontal crash model as an FMI 2.0 co-simulation slave.

Thin: its variables come from the model's spec (``crashfmu_crashpulse_model.parameters``),
and ``do_step`` calls the exact stepper of ``crashfmu_crashpulse_model.dynamics``. The
equations are in README.md beside this file. Inside the FMU, ``crashfmu_crashpulse_model``
is the project's ``crashfmu.model`` package, bundled under a name no installed package uses.
"""

from __future__ import annotations

from typing import Any

from crashfmu_crashpulse_kit import SpecSlave
from crashfmu_crashpulse_model import __version__
from crashfmu_crashpulse_model.dynamics import CrashPulseModel
from crashfmu_crashpulse_model.parameters import SPEC, CrashParameters


class CrashPulse(SpecSlave):  # type: ignore[misc]  # the kit by its in-FMU name: unseen here
    """Vehicle (or drop weight) against a crushable structure, stepped exactly."""

    spec = SPEC
    version = __version__

    def build(self, values: dict[str, float]) -> Any:
        return CrashPulseModel(CrashParameters(**values))

    def step(self, current_time: float, step_size: float) -> None:
        self.model.advance(step_size, self.F_ext)
