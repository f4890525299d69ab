"""CrashPulse's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the README's equations written out again, on purpose
without the FMU's code (standard library only).

``m x'' = m g + F_ext - F_contact`` with the hysteretic contact: loading ``k x`` on the
virgin curve, unloading and reloading ``k' (x - s)`` below the largest crush ``x_peak``
(``s = x_peak (1 - e^2)``, ``k = m v0^2 / x_max^2``, ``k' = k / e^2``), free (0) at or
below ``s``. Each phase is a mode; the events end them: the velocity falls through zero
(loading -> unloading), the crush climbs back to ``x_peak`` (-> loading) or falls to ``s``
(-> free), and a free vehicle meets its structure again at ``s``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

FREE, LOADING, UNLOADING = 0, 1, 2  # the FMU's phase codes


class CrashPulseLaw:
    """The vehicle: states ``x`` [m], ``v`` [m/s]; input ``F_ext`` [N]."""

    states = ("x", "v")
    clock: tuple[float, ...] = ()

    def __init__(self, parameters: Mapping[str, float]) -> None:
        # Each output and the inputs it reads at the same instant.
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "x": (), "v": (), "a": ("F_ext",), "crush": (), "F": (), "phase": ()}
        self.mass = parameters["mass"]
        self.speed = parameters["speed"]
        self.x_max = parameters["x_max"]
        self.e = parameters["e"]
        self.g = parameters["g"]
        omega = self.speed / self.x_max
        self.k = self.mass * omega * omega
        self.k_unload = self.k / (self.e * self.e)
        self.scales = (self.x_max, abs(self.speed))
        # The unloading oscillation is the fastest motion: dense output at 1/20 rad of it.
        self.max_step = 0.05 * self.e / omega
        self.phase = LOADING
        self.x_peak = 0.0

    def start(self) -> list[float]:
        return [0.0, self.speed]

    def permanent_set(self) -> float:
        return self.x_peak * (1.0 - self.e * self.e)

    def contact(self, x: float) -> float:
        """The contact force [N] of the present phase's own smooth law."""
        if self.phase == LOADING:
            return self.k * x
        if self.phase == UNLOADING:
            return self.k_unload * (x - self.permanent_set())
        return 0.0

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        x, v = y
        if name == "x":
            return x
        if name == "v":
            return v
        if name == "a":
            return self.g + (u["F_ext"] - self.contact(x)) / self.mass
        if name == "crush":
            return x if self.phase != FREE else self.permanent_set()
        if name == "F":
            return self.contact(x)
        if name == "phase":
            return float(self.phase)
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        return [y[1], self.output("a", t, y, u)]

    def events(self) -> dict[str, int]:
        if self.phase == LOADING:
            return {"turn": -1}
        if self.phase == UNLOADING:
            return {"virgin": +1, "separate": -1}
        return {"contact": +1}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        if name == "turn":
            return y[1]
        if name == "virgin":
            return y[0] - self.x_peak
        return y[0] - self.permanent_set()  # separate, contact

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        x, v = y
        if name == "turn":
            self.x_peak = max(self.x_peak, x)
            self.phase = UNLOADING
            return [x, 0.0]
        if name == "virgin":
            self.phase = LOADING
        elif name == "separate":
            self.phase = FREE
            return [self.permanent_set(), v]
        elif name == "contact":
            self.phase = UNLOADING if self.x_peak > self.permanent_set() else LOADING
        return [x, v]


def law(parameters: Mapping[str, float]) -> CrashPulseLaw:
    """CrashPulse's law for these parameter values (SI units)."""
    return CrashPulseLaw(parameters)
