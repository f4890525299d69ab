"""The belt's law in continuous time, for the monolithic check
(``crashfmu.verify.monolithic``): the README's equations written out again, on purpose
without the FMU's code (standard library only).

The webbing (spring ``k`` and damper ``c`` in parallel) is in series with the load
limiter. With the excursion ``d = x_occupant - x_vehicle``, the free length ``L0 = slack -
pretension [t >= fire_time]`` and the payout ``p`` (a state, moving only while the limiter
yields), the stretch is ``s = d - L0 - p``. Modes:

* slack: ``F = 0``, until ``s`` and ``k s + c d'`` are both above zero (engage);
* taut: ``F = k s + c d'``, back to slack when that falls through zero, to limiting when
  it rises through the limit;
* limiting: ``F = limit`` and ``p' = d' - (limit - k s) / c``, so that the tension holds;
  the limiter lets go (taut, ``p`` frozen) when ``k s + c d'`` falls back through the
  limit. Without a damper (``c = 0``) the payout is algebraic, ``p = d - L0 - limit / k``,
  and it lets go when ``d'`` falls through zero.

The pretensioner fires at ``fire_time`` (a time of the law's clock): the free length
shortens at once and the mode is found afresh. ``engage_time`` is the first time the belt
pulled (-1 before).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

SLACK, TAUT, LIMIT = "slack", "taut", "limit"
NOT_YET = -1.0


class BeltLaw:
    """The belt: state ``payout`` [m]; inputs both bodies' motion."""

    states = ("payout",)
    max_step = float("inf")

    def __init__(self, parameters: Mapping[str, float]) -> None:
        motion = ("x_vehicle", "v_vehicle", "x_occupant", "v_occupant")
        self.feedthrough: dict[str, tuple[str, ...]] = {
            "F": motion, "excursion": ("x_vehicle", "x_occupant"),
            "payout": ("x_vehicle", "x_occupant"), "engage_time": ()}
        self.slack = parameters["slack"]
        self.k = parameters["stiffness"]
        self.c = parameters["damping"]
        self.limit = parameters["load_limit"]
        self.fire_time = parameters["fire_time"]
        self.pretension = parameters["pretension"]
        self.scales = (max(self.slack, 0.01),)  # payouts are of the order of the slack
        self.clock = (self.fire_time,)
        self.mode = SLACK
        self.engaged = NOT_YET
        # Whether the pretensioner has fired: switched at its time, not read off the clock,
        # so that the integration up to the firing sees the slack of before throughout.
        self.fired = self.fire_time <= 0.0

    def start(self) -> list[float]:
        return [0.0]

    def free_length(self) -> float:
        """``L0`` [m]: the slack, less what the pretensioner took up once it fired."""
        return self.slack - (self.pretension if self.fired else 0.0)

    def _motion(self, t: float, y: Sequence[float], u: Mapping[str, float]
                ) -> tuple[float, float, float]:
        """(stretch [m], its rate d' [m/s], the webbing's law k s + c d' [N])."""
        stretch = u["x_occupant"] - u["x_vehicle"] - self.free_length() - y[0]
        rate = u["v_occupant"] - u["v_vehicle"]
        return stretch, rate, self.k * stretch + self.c * rate

    def payout(self, t: float, y: Sequence[float], u: Mapping[str, float]) -> float:
        """The payout [m]: the state, or without a damper the limiter's own relation."""
        if self.mode == LIMIT and self.c == 0.0:
            return (u["x_occupant"] - u["x_vehicle"] - self.free_length()
                    - self.limit / self.k)
        return y[0]

    def output(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> float:
        if name == "F":
            if self.mode == SLACK:
                return 0.0
            if self.mode == LIMIT:
                return self.limit
            return self._motion(t, y, u)[2]
        if name == "excursion":
            return u["x_occupant"] - u["x_vehicle"]
        if name == "payout":
            return self.payout(t, y, u)
        if name == "engage_time":
            return self.engaged
        raise KeyError(name)

    def derivatives(self, t: float, y: Sequence[float], u: Mapping[str, float]
                    ) -> list[float]:
        if self.mode != LIMIT or self.c == 0.0:
            return [0.0]
        stretch, rate, _ = self._motion(t, y, u)
        return [rate - (self.limit - self.k * stretch) / self.c]

    def events(self) -> dict[str, int]:
        if self.mode == SLACK:
            return {"engage": +1}
        if self.mode == TAUT:
            return {"slacken": -1, "limit": +1}
        return {"release": -1}

    def guard(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
              ) -> float:
        stretch, rate, pull = self._motion(t, y, u)
        if name == "engage":  # stretched and pulling, whichever comes last
            return min(self.k * stretch, pull)
        if name == "slacken":
            return pull
        if name == "limit":
            return pull - self.limit
        if self.c == 0.0:  # release without a damper: the excursion stops growing
            return self.k * rate
        return pull - self.limit  # release: with the moving payout, back to the limit

    def switch(self, name: str, t: float, y: Sequence[float], u: Mapping[str, float]
               ) -> list[float]:
        if name == "engage":
            self.mode = TAUT
            if self.engaged == NOT_YET:
                self.engaged = t
        elif name == "slacken":
            self.mode = SLACK
        elif name == "limit":
            self.mode = LIMIT
        elif name == "release":
            payout = self.payout(t, y, u)
            self.mode = TAUT
            return [payout]
        elif name == "clock" and t == self.fire_time:
            payout = self.payout(t, y, u)
            self.fired = True
            self.mode = TAUT  # the payout is frozen while the mode is found afresh
            stretch, _, pull = self._motion(t, [payout], u)
            if stretch <= 0.0 or pull <= 0.0:
                self.mode = SLACK
            elif pull > self.limit:  # pays out at once what keeps it at the limit
                self.mode = LIMIT
            if self.mode != SLACK and self.engaged == NOT_YET:  # pulled in by the
                self.engaged = t                                  # pretensioner
            return [payout]
        return list(y)


def law(parameters: Mapping[str, float]) -> BeltLaw:
    """The belt's law for these parameter values (SI units)."""
    return BeltLaw(parameters)
