"""MeasuredPulse: a vehicle moved by a measured acceleration record, as an FMI 2.0
co-simulation slave.

Thin: its variables come from the spec (``crashfmu_measuredpulse_model.measured_pulse``);
the record is read once per instance from the FMU's ``resources/`` (``TABLE_RESOURCE``,
checked by ``decode_table``), and ``do_step`` puts the vehicle at the step's end, exactly.
The equations and the table's format are in README.md beside this file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from crashfmu_measuredpulse_kit import SpecSlave
from crashfmu_measuredpulse_model import __version__
from crashfmu_measuredpulse_model.measured_pulse import (
    DEFAULT_TABLE,
    SPEC,
    TABLE_RESOURCE,
    MeasuredPulseModel,
    MeasuredPulseParameters,
    PulseTable,
    decode_table,
    starting_at,
)
from pythonfmu.enums import Fmi2Status


def _read_table(resources: str | None) -> tuple[PulseTable | None, str]:
    """The record in the resources folder (a path, or a file:// URI), or None and why."""
    if not resources:
        return None, "the host gave no resources folder, where the pulse table is"
    folder = unquote(urlparse(resources).path) if resources.startswith("file:") else resources
    path = Path(folder) / TABLE_RESOURCE
    try:
        data = path.read_bytes()
    except OSError as error:
        return None, f"the pulse table {TABLE_RESOURCE} cannot be read ({error.strerror})"
    try:
        return decode_table(data, TABLE_RESOURCE), ""
    except ValueError as error:
        return None, str(error)


class MeasuredPulse(SpecSlave):  # type: ignore[misc]  # the kit by its in-FMU name: unseen here
    """A vehicle whose acceleration is a recorded table, integrated exactly."""

    spec = SPEC
    version = __version__
    # The end of the record is noted once per run: a state carries whether it was, so
    # that a host that rolls back to before the end hears it again, as the native build
    # (its model's noted flag is part of its state) says it again.
    state_attributes = ("end_noted",)

    def __init__(self, **kwargs: Any) -> None:
        # Read before the kit builds the model: its first build needs the table.
        self.table, self.table_refusal = _read_table(kwargs.get("resources"))
        self.end_noted = False
        if self.table is not None:
            # The test's speed and mass, which the build wrote as the description's starts.
            self.spec = starting_at(self.table)
        super().__init__(**kwargs)

    def build(self, values: dict[str, float]) -> Any:
        params = MeasuredPulseParameters(**values)
        if self.table is None:
            if not hasattr(self, "model"):
                # The kit's first build, while the instance is made: a model on the
                # default table keeps every getter working; initialisation then refuses.
                return MeasuredPulseModel(params, DEFAULT_TABLE)
            raise ValueError(self.table_refusal)
        return MeasuredPulseModel(params, self.table)

    def step(self, current_time: float, step_size: float) -> None:
        self.model.advance(step_size)
        if self.model.ended and not self.end_noted:
            self.end_noted = True
            self.log(f"{self.model_label}: the record ends at t = {self.model.table.end!r} "
                     f"s; from there on a = 0 (the vehicle goes on at its last velocity)",
                     Fmi2Status.warning)
