"""The MeasuredPulse's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the README's equations written out again, on purpose
without the FMU's code (standard library only).

``x' = v``, ``v' = scale a(t)``, with ``a(t)`` the record interpolated linearly between
its samples and 0 past its end; ``crush = x``. No inputs, one mode, no events; the
integrator (not an exact formula, as the FMU's) carries the motion, so the check is
independent of the FMU's cubic. The record is the FMU's default (a 100 ms half sine
sampled every 2 ms, README.md) unless ``law`` is given another as ``record`` (times [s]
and accelerations [m/s2], from t = 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


def default_record() -> tuple[list[float], list[float]]:
    """The FMU's default record (README.md), from its formula."""
    times = [i * 0.002 for i in range(51)]
    return times, [-17.0 * math.pi / 0.2 * math.sin(math.pi * t / 0.1) for t in times]


class MeasuredPulseLaw:
    """The vehicle on its record: states ``x`` [m], ``v`` [m/s]."""

    states = ("x", "v")
    clock: tuple[float, ...] = ()

    def __init__(self, parameters: Mapping[str, float],
                 record: tuple[Sequence[float], Sequence[float]]) -> None:
        self.feedthrough: dict[str, tuple[str, ...]] = {"x": (), "v": (), "a": (),
                                                        "crush": ()}
        self.speed = parameters["speed"]
        self.scale = parameters["scale"]
        self.times = [float(t) for t in record[0]]
        self.accelerations = [float(a) for a in record[1]]
        self.scales = (1.0, max(abs(self.speed), 1.0))
        # One kink of a(t) per step at most: the integrator's steps straddle no sample
        # interval's worth of a change unseen.
        self.max_step = min(b - a for a, b in zip(self.times, self.times[1:], strict=False))

    def acceleration(self, t: float) -> float:
        """scale a(t) [m/s2]: the record, linear between samples, 0 past its end."""
        if t > self.times[-1]:
            return 0.0
        lo, hi = 0, len(self.times) - 1  # times[lo] <= t < times[hi], by halving
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if self.times[mid] <= t else (lo, mid)
        i = lo
        share = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        a = self.accelerations[i] + share * (self.accelerations[i + 1] - self.accelerations[i])
        return self.scale * a

    def start(self) -> list[float]:
        return [0.0, self.speed]

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name in ("x", "crush"):
            return y[0]
        if name == "v":
            return y[1]
        if name == "a":
            return self.acceleration(t)
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        return [y[1], self.acceleration(t)]

    def events(self) -> dict[str, int]:
        return {}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        raise KeyError(name)

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        return list(y)


def law(parameters: Mapping[str, float],
        record: tuple[Sequence[float], Sequence[float]] | None = None) -> MeasuredPulseLaw:
    """The MeasuredPulse's law for these parameter values (SI units), on ``record`` (the
    FMU's default when None)."""
    return MeasuredPulseLaw(parameters, record or default_record())
