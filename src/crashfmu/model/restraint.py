"""What every restraint between vehicle and occupant takes in: both bodies' motion.

The belt and the airbag read the same four inputs (the excursion and its rate follow from
them); they are declared once here. Standard library only: bundled into the FMUs.
"""

from __future__ import annotations

from .spec import Signal

__all__ = ["RESTRAINT_INPUTS"]

#: The inputs, in the order a restraint's FMU declares them.
RESTRAINT_INPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x_vehicle", "m", "vehicle displacement, toward the barrier"),
        Signal("v_vehicle", "m/s", "vehicle velocity, toward the barrier"),
        Signal("x_occupant", "m", "occupant displacement, toward the barrier"),
        Signal("v_occupant", "m/s", "occupant velocity, toward the barrier"),
    )
}
