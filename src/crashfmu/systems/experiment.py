"""The run length an SSP file's own DefaultExperiment gives, and what an FMU's own gives a
system without one (``crashfmu.systems.ssp``).

Every engine runs a system from 0 s to its stop: a start time other than 0 s, which SSP
allows, is refused rather than run over (the run would take the start as part of it and
be longer than the file asks). An FMU's DefaultExperiment that starts elsewhere gives no
stop time of a run from 0 s either; that is said, and the run asks for its stop.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from xml.etree import ElementTree as ET

from ..errors import InputError
from .checked_values import xs_double

__all__ = ["SSP_STOP", "FmuExperiment", "RunLength", "checked_run_values", "default_stop",
           "fmu_experiment", "no_stop_said", "run_length"]


#: How the reason an .ssp's own stop time is not taken begins (``no_stop_said``).
SSP_STOP = "the .ssp's DefaultExperiment stopTime"


def default_stop(experiment: ET.Element | None, where: str) -> tuple[float | None, str]:
    """The stop time [s] of the .ssd's ``DefaultExperiment`` (None where it gives none),
    and why it is not taken where it gives one that is no run's length (not finite, not
    > 0 s: xs:double has INF and NaN, and 1e400 reads as INF; ``""`` otherwise). Such a
    stop is left as the FMUs' experiments' are, so that a run given its stop (--stop, a
    study's stop) runs; one that is not is refused saying why (``no_stop_said``).

    Raises InputError naming ``where`` for a stop or start time that is no number, and
    for a start time other than 0 s."""
    if experiment is None:
        return None, ""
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
        return None, ""
    try:
        stop = xs_double(stop_text)
    except ValueError:
        raise InputError(f"{where}: DefaultExperiment stopTime {stop_text!r} is not a "
                         f"number") from None
    # (It was taken: the run's own check said only "stop = inf s is not allowed", which did
    # not say where the stop came from.)
    if not (math.isfinite(stop) and stop > 0.0):
        return None, (f"{SSP_STOP} {stop_text!r} ({where}) is no run's length, which is a "
                      f"finite time > 0 s")
    return stop, ""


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
    what says why a value is not taken: a time that is no finite number, a run that
    starts other than at 0 s, a stop or a step that is not > 0 s."""
    experiment = root.find("DefaultExperiment")
    if experiment is None:
        return FmuExperiment()
    said = f"{where}: its DefaultExperiment"

    def number(key: str, default: str | None = None) -> tuple[float | None, str]:
        text = experiment.get(key, default)
        if text is None:
            return None, ""
        try:
            value = xs_double(text)
        except ValueError:
            return None, f"{said} {key} {text!r} is not a number"
        if not math.isfinite(value):  # xs:double's NaN and INF
            return None, f"{said} {key} {text!r} is not a finite number"
        if key != "startTime" and not value > 0.0:
            return None, f"{said} {key} {text!r} is not a time > 0 s"
        return value, ""

    start, start_wrong = number("startTime", "0")
    stop, stop_unused = number("stopTime")
    step, step_unused = number("stepSize")
    if stop is not None and start_wrong:
        stop, stop_unused = None, start_wrong
    elif stop is not None and start != 0.0:
        stop, stop_unused = None, (f"{said} runs from {experiment.get('startTime')} s to "
                                   f"{experiment.get('stopTime')} s, and a system runs "
                                   f"from 0 s")
    return FmuExperiment(stop, step, stop_unused, step_unused)


def checked_run_values(overrides: object, step: object, stop: object) -> None:
    """A library call's ``overrides``, ``step`` and ``stop`` are numbers in SI (a mapping of
    names to numbers): InputError naming the one that is not. ``"5kN"`` or ``"150ms"``
    was a ValueError or TypeError from deep in a run, naming no parameter; ``True``
    ran a 1 N load limit."""
    examples = {"step": ("1e-4", "0.1ms"), "stop": ("0.15", "150ms")}
    for name, value in (("step", step), ("stop", stop)):
        if value is not None and not _number(value):
            number, written = examples[name]
            raise InputError(f"{name}={value!r}: give a number of seconds (SI), e.g. "
                             f"{name}={number}; a value with its unit is the command "
                             f"line's (--{name} {written}) or crashfmu.units.parse_quantity's")
    if overrides is not None and not isinstance(overrides, dict):
        raise InputError(f"overrides={overrides!r}: give a dict of \"component.parameter\" "
                         f"to a number in SI, e.g. {{\"belt.load_limit\": 5e3}}")
    for name, value in (overrides or {}).items():
        if not _number(value):
            raise InputError(f"overrides[{name!r}] = {value!r}: give a number in SI (a "
                             f"Boolean parameter takes 1.0 or 0.0); a value with its unit "
                             f"is the command line's (--set {name}=VALUE) or "
                             f"crashfmu.units.parse_quantity's")


def _number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def no_stop_said(stop_unused: tuple[str, ...]) -> str:
    """Why a system read from an .ssp has no stop time, with ``stop_unused`` (its FMUs'
    experiments that give none, ``SystemDefinition.stop_unused``): the words of each
    refusal that asks for one."""
    own = [why for why in stop_unused if why.startswith(SSP_STOP)]
    theirs = [why for why in stop_unused if not why.startswith(SSP_STOP)]
    return (f"{own[0] if own else 'no stopTime in a DefaultExperiment of the .ssp'}, and "
            f"{'; '.join(theirs) or 'none in any FMU'}")


@dataclass(frozen=True)
class RunLength:
    """A system's run length: its stop time and step size [s], where each came from
    (``"system"``: the .ssp's, or crashfmu's step; ``"fmus"``; ``""``: none known, 0.15 s
    stands in), and why an FMU's experiment gave none (``SystemDefinition``'s fields of
    those names)."""

    stop_time: float
    stop_source: str
    stop_unused: tuple[str, ...]
    step_size: float
    step_source: str
    step_unused: tuple[str, ...]


def run_length(stop: float | None, experiments: list[FmuExperiment], *,
               foreign: bool, unused: str = "") -> RunLength:
    """The ``RunLength`` of a system: ``stop``, the .ssp's own (None: none), else the
    shortest of its FMUs' ``experiments`` (none is run past its own default end); the
    finest of their steps where ``foreign`` (a component is not crashfmu's model;
    crashfmu's steps are 1e-4 s); ``unused``: why the .ssp's own stop is not taken."""
    stops = [e.stop for e in experiments if e.stop is not None]
    steps = [e.step for e in experiments if e.step is not None] if foreign else []
    stop_unused = (*filter(None, [unused]),
                   *(e.stop_unused for e in experiments if e.stop_unused))
    if stop is not None:  # (and what the FMUs say of theirs is not wanted)
        stop_time, stop_source, stop_unused = stop, "system", ()
    else:
        stop_time, stop_source = (min(stops), "fmus") if stops else (0.15, "")
    step_unused = tuple(e.step_unused for e in experiments if e.step_unused) if foreign \
        else ()
    step_size, step_source = (min(steps), "fmus") if steps else (1e-4, "system")
    return RunLength(stop_time, stop_source, stop_unused, step_size, step_source,
                     step_unused)
