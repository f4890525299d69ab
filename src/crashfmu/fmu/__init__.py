"""Building the project's FMUs and running them with fmpy."""

from .build import MODELS, build_all, build_fmu
from .simulate import OUTPUTS, simulate_crashpulse

__all__ = ["MODELS", "OUTPUTS", "build_all", "build_fmu", "simulate_crashpulse"]
