"""One model as an FMU: building it (pythonfmu or native C), hosting and running it."""

from .build import build_fmu
from .simulate import OUTPUTS, simulate_crashpulse

__all__ = ["OUTPUTS", "build_fmu", "simulate_crashpulse"]
