"""The run length an SSP file's own DefaultExperiment gives, and what an FMU's own gives a
system without one (``crashfmu.systems.ssp``).

Every engine runs a system from 0 s to its stop: a start time other than 0 s, which SSP
allows, is refused rather than run over (the run would take the start as part of it and
be longer than the file asks). An FMU's DefaultExperiment that starts elsewhere gives no
stop time of a run from 0 s either; that is said, and the run asks for its stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree as ET

from ..errors import InputError
from .checked_values import xs_double

__all__ = ["FmuExperiment", "default_stop", "fmu_experiment"]


def default_stop(experiment: ET.Element | None, where: str) -> float | None:
    """The stop time [s] of the .ssd's ``DefaultExperiment`` (None where it gives none).

    Raises InputError naming ``where`` for a stop or start time that is no number, and
    for a start time other than 0 s."""
    if experiment is None:
        return None
    start_text = experiment.get("startTime", "0")
    try:
        start = xs_double(start_text)
    except ValueError:
        raise InputError(f"{where}: DefaultExperiment startTime {start_text!r} is not a "
                         f"number") from None
    if start != 0.0:
        raise InputError(f"{where}: DefaultExperiment startTime is {start_text} s; crashfmu "
                         f"runs a system from 0 s, so give startTime 0 and the run's length "
                         f"as its stopTime")
    stop_text = experiment.get("stopTime")
    if stop_text is None:
        return None
    try:
        return xs_double(stop_text)
    except ValueError:
        raise InputError(f"{where}: DefaultExperiment stopTime {stop_text!r} is not a "
                         f"number") from None


@dataclass(frozen=True)
class FmuExperiment:
    """What an FMU's own DefaultExperiment gives a system run from 0 s: its stop time and
    step size [s] (None: none), and why it gives none where it has a value (``""``: it
    has none, or gives it)."""

    stop: float | None = None
    step: float | None = None
    stop_unused: str = ""
    step_unused: str = ""


def fmu_experiment(root: ET.Element, where: str) -> FmuExperiment:
    """The stop time and step size [s] of the FMU model description ``root``'s
    DefaultExperiment, as a system run from 0 s takes them, with ``where`` (the FMU) in
    what says why a value is not taken: a value that is no number, a run that starts
    other than at 0 s or ends before it starts, a step that is not positive."""
    experiment = root.find("DefaultExperiment")
    if experiment is None:
        return FmuExperiment()

    def number(key: str, default: str | None = None) -> tuple[float | None, str]:
        text = experiment.get(key, default)
        if text is None:
            return None, ""
        try:
            return xs_double(text), ""
        except ValueError:
            return None, f"{where}: its DefaultExperiment {key} {text!r} is not a number"

    start, start_wrong = number("startTime", "0")
    stop, stop_unused = number("stopTime")
    step, step_unused = number("stepSize")
    if stop is not None:
        if start_wrong:
            stop, stop_unused = None, start_wrong
        elif start != 0.0:
            stop, stop_unused = None, (f"{where}: its DefaultExperiment runs from {start:g} s "
                                       f"to {stop:g} s, and a system runs from 0 s")
        elif stop <= 0.0:
            stop, stop_unused = None, (f"{where}: its DefaultExperiment stopTime {stop:g} s "
                                       f"asks for no run")
    if step is not None and not step > 0.0:
        step, step_unused = None, (f"{where}: its DefaultExperiment stepSize {step:g} s is "
                                   f"no step")
    return FmuExperiment(stop, step, stop_unused, step_unused)
