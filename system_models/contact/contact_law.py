"""Contact's law in continuous time (the knee bolster), for the monolithic check
(``crashfmu.verify.monolithic``): the equations of issue 30 written out again, on purpose
without the FMU's code (standard library only).

With ``p = (x_body - x_vehicle) - gap`` and its rate ``p'``, ``F = min(force_limit, max(0,
stiffness p + damping p'))`` while ``p > 0``, else 0. Modes: out of contact (0) until
``p`` and the law are both above zero (meet), on the law until either falls through zero
(leave) or the law rises through the force limit (limit), and held at the limit until the
law falls back through it. ``contact_time`` is the first time it pushed (-1 before).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

OUT, ON, LIMIT = "out", "on", "limit"
NOT_YET = -1.0


class ContactLaw:
    """No state; inputs the vehicle's and the body's motion."""

    states: tuple[str, ...] = ()
    scales: tuple[float, ...] = ()
    clock: tuple[float, ...] = ()
    max_step = math.inf

    def __init__(self, parameters: Mapping[str, float]) -> None:
        self.gap = parameters["gap"]
        self.k = parameters["stiffness"]
        self.c = parameters["damping"]
        self.limit = parameters["force_limit"]
        motion = ("x_vehicle", "v_vehicle", "x_body", "v_body")
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "F": motion, "penetration": ("x_vehicle", "x_body"), "contact_time": ()}
        self.mode = OUT
        self.contact = NOT_YET

    def start(self) -> list[float]:
        return []

    def _motion(self, u: Mapping[str, float]) -> tuple[float, float]:
        """(penetration p [m], the law k p + c p' [N])."""
        p = u["x_body"] - u["x_vehicle"] - self.gap
        return p, self.k * p + self.c * (u["v_body"] - u["v_vehicle"])

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name == "F":
            if self.mode == OUT:
                return 0.0
            return self.limit if self.mode == LIMIT else self._motion(u)[1]
        if name == "penetration":
            return self._motion(u)[0]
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
            return {"leave": -1, "limit": +1}
        return {"unlimit": -1}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        p, push = self._motion(u)
        if name in ("meet", "leave"):  # in contact and pushing, whichever comes last
            return min(p * max(self.k, 1.0), push)
        return push - self.limit  # limit, unlimit

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        if name == "meet":  # met at speed, the law may start above the limit
            self.mode = LIMIT if self._motion(u)[1] > self.limit else ON
            if self.contact == NOT_YET:
                self.contact = t
        elif name == "leave":
            self.mode = OUT
        elif name in ("limit", "unlimit"):
            self.mode = LIMIT if name == "limit" else ON
        return []


def law(parameters: Mapping[str, float]) -> ContactLaw:
    """Contact's law for these parameter values (SI units)."""
    return ContactLaw(parameters)
