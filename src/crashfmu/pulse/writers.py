"""Writing pulses as ISO-MME (ISO/TS 13499) tests, for tools that read crash test data.

A test is a folder ``<name>/`` holding ``<name>.mme`` (the test's ``Name : value`` lines),
and ``Channel/`` with the channel list ``<name>.chn`` and one file per channel,
``<name>.001``, ... . A channel file states its code, unit, time of first sample, sampling
interval and number of samples, and then holds one sample per line.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from .channel_codes import parse_channel_code

__all__ = ["MmeChannel", "write_iso_mme"]


@dataclass(frozen=True)
class MmeChannel:
    """One channel: ``values`` in ``unit``, sampled every ``interval`` [s] from
    ``first_time`` [s] (negative for samples before time zero)."""

    code: str
    values: ArrayLike
    unit: str
    first_time: float
    interval: float
    name: str = ""


def _line(name: str, value: object) -> str:
    return f"{name:<28}:{value}"  # the standard pads names to 28 characters


def write_iso_mme(folder: str | Path, name: str, channels: Sequence[MmeChannel],
                  info: Mapping[str, object]) -> Path:
    """Write the test ``name`` into ``folder`` and return the test's folder.

    ``info`` holds the test file's lines (e.g. ``"Velocity test object 1": 13.89`` [m/s],
    ``"Mass test object 1": 1500`` [kg]). Every channel code must be a 16-character
    ISO/TS 13499 code; an existing test folder is refused rather than overwritten.
    """
    test = Path(folder) / name
    if test.exists():
        raise FileExistsError(f"{test} exists; write the test into a new folder")
    for channel in channels:
        parse_channel_code(channel.code)  # refuses a malformed code, naming the layout
        if not channel.interval > 0:
            raise InputError(f"{channel.code}: sampling interval {channel.interval!r} s "
                             f"must be > 0")
    (test / "Channel").mkdir(parents=True)
    fields = {"Data format edition number": "1.6", "Test number": name,
              "Number of test objects": 1, **info}
    (test / f"{name}.mme").write_text("\n".join(_line(k, v) for k, v in fields.items())
                                      + "\n")
    listing = [_line("Instrumentation standard", "SAE J211"),
               _line("Number of channels", len(channels))]
    for number, channel in enumerate(channels, start=1):
        values = np.asarray(channel.values, dtype=float)
        head = [_line("Channel code", channel.code),
                _line("Name of the channel", channel.name or channel.code),
                _line("Unit", channel.unit),
                _line("Reference channel", "implicit"),
                _line("Time of first sample", f"{channel.first_time:.9g}"),
                _line("Sampling interval", f"{channel.interval:.9g}"),
                _line("Number of samples", values.size)]
        samples = [f"{v:.9g}" for v in values]
        (test / "Channel" / f"{name}.{number:03d}").write_text("\n".join(head + samples)
                                                              + "\n")
        listing.append(_line(f"Name of channel {number:03d}",
                             f"{channel.code} / {channel.name or channel.code}"))
    (test / "Channel" / f"{name}.chn").write_text("\n".join(listing) + "\n")
    return test
