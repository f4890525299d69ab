"""The airbag's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the README's equations written out again, on purpose
without the FMU's code (standard library only).

With the penetration ``p = x_occupant - x_vehicle - gap``, its rate ``p'`` and the fill
``clamp((t - fire_time) / fill_time, 0, 1)``, the bag pushes with ``fill (k p + c p')`` on
its law and ``fill vent_force`` at the vents. Modes: out of contact (0) until ``p`` and the
law are both above zero (meet), on the law until either falls through zero (leave) or the
law rises through the vent force (vent), and at the vents until the law falls back through
it. The fill's start and end are times of the law's clock. ``contact_time`` is the first
time the bag pushed: the meeting, or the firing if the occupant was in its place then.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

OUT, ON, VENT = "out", "on", "vent"
NOT_YET = -1.0


class AirbagLaw:
    """The airbag: no state; inputs both bodies' motion."""

    states: tuple[str, ...] = ()
    scales: tuple[float, ...] = ()
    max_step = float("inf")

    def __init__(self, parameters: Mapping[str, float]) -> None:
        motion = ("x_vehicle", "v_vehicle", "x_occupant", "v_occupant")
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "F": motion, "penetration": ("x_vehicle", "x_occupant"), "fill": (),
            "contact_time": ()}
        self.fire_time = parameters["fire_time"]
        self.fill_time = parameters["fill_time"]
        self.gap = parameters["gap"]
        self.k = parameters["stiffness"]
        self.c = parameters["damping"]
        self.vent = parameters["vent_force"]
        self.clock = (self.fire_time, self.fire_time + self.fill_time)
        self.mode = OUT
        self.contact = NOT_YET

    def start(self) -> list[float]:
        return []

    def fill(self, t: float) -> float:
        return min(1.0, max(0.0, (t - self.fire_time) / self.fill_time))

    def _motion(self, u: Mapping[str, float]) -> tuple[float, float]:
        """(penetration p [m], the law k p + c p' [N])."""
        p = u["x_occupant"] - u["x_vehicle"] - self.gap
        return p, self.k * p + self.c * (u["v_occupant"] - u["v_vehicle"])

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name == "F":
            if self.mode == OUT:
                return 0.0
            return self.fill(t) * (self.vent if self.mode == VENT else self._motion(u)[1])
        if name == "penetration":
            return u["x_occupant"] - u["x_vehicle"] - self.gap
        if name == "fill":
            return self.fill(t)
        if name == "contact_time":
            return self.contact
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        return []

    def events(self) -> dict[str, int]:
        if self.mode == OUT:
            return {"meet": +1}
        if self.mode == ON:
            return {"leave": -1, "vent": +1}
        return {"unvent": -1}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        p, push = self._motion(u)
        if name in ("meet", "leave"):  # in contact and pushing, whichever comes last
            return min(p * max(self.k, 1.0), push)
        return push - self.vent  # vent, unvent

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        if name == "meet":  # met at speed, the law may start above the vent force
            self.mode = VENT if self._motion(u)[1] > self.vent else ON
            if self.contact == NOT_YET and t > self.fire_time:
                self.contact = t
        elif name == "leave":
            self.mode = OUT
        elif name == "vent":
            self.mode = VENT
        elif name == "unvent":
            self.mode = ON
        elif (name == "clock" and t == self.fire_time and self.contact == NOT_YET
              and self.mode != OUT):
            self.contact = t  # the occupant was in the bag's place when it fired
        return []


def law(parameters: Mapping[str, float]) -> AirbagLaw:
    """The airbag's law for these parameter values (SI units)."""
    return AirbagLaw(parameters)
