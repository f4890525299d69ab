"""A seat belt between vehicle and occupant: slack, a webbing with stiffness and damping, a
pretensioner and a load limiter in series with the webbing. Its tension follows its inputs
directly; its state is the belt paid out, which it integrates within each step. Standard
library only: this module is bundled into the FMUs.

With the excursion ``d = x_occupant - x_vehicle`` [m], its rate ``d'`` [m/s], the free
length ``L = slack - pretension [t >= fire_time] + payout`` and the stretch ``s = d - L``:

* slack (``s <= 0``): ``F = 0``;
* otherwise ``F = max(0, stiffness s + damping (d' - payout'))``, the webbing (spring and
  damper in parallel) in series with the limiter;
* the limiter is rigid (``payout' = 0``) while ``stiffness s + damping d' <= load_limit``;
  beyond, it yields at ``payout' = d' - (load_limit - stiffness s) / damping``, so that
  ``F = load_limit``; with ``damping = 0`` the payout jumps so that ``stiffness s =
  load_limit``. It never rewinds, so once the load falls the belt unloads from the longer
  free length.

The belt pulls the occupant rearward and the vehicle forward (toward the barrier) with F.
Within a step the excursion goes on at the rate of the step's start; each mode of the
limiter is then solved exactly (``pay_out``), and the first time the belt pulls is located
within the step (``first_pull``), not at the next communication point.

Defaults are representative of lumped occupant-restraint models of a frontal crash (after
Huang, *Vehicle Crash Mechanics*, CRC Press 2002): 25 mm of slack, a restraint stiffness of
150 kN/m (about 7 Hz with a 77.7 kg occupant), damping of 1.4 kN s/m (about 20 % of
critical), and a pretensioner that takes up 20 mm at 12 ms. The one lumped restraint
carries the whole occupant load (shoulder belt, lap belt and, in a car, the airbag), so its
limit of 20 kN (26 g on 77.7 kg) is well above a shoulder belt's own limiter of 3 to 6 kN.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from .errors import InputError
from .restraint import RESTRAINT_INPUTS, first_pull
from .spec import ModelSpec, Parameter, Signal, check_fields, check_finite

__all__ = ["BELT_INPUTS", "BELT_OUTPUTS", "BELT_PARAMETERS", "NOT_YET", "SPEC", "BeltModel",
           "BeltParameters", "pay_out"]

_INF = math.inf
_SLACK, _TAUT, _YIELDING = 0, 1, 2  # the belt's modes within a step

#: The value of ``engage_time`` [s] before the belt has pulled.
NOT_YET = -1.0

#: The belt's parameters, in the order the FMU declares them.
BELT_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("slack", "m", 0.025, 0.0, _INF, False, True,
                  "free belt length before it takes load (excursion at first tension)",
                  label="Belt slack"),
        Parameter("stiffness", "N/m", 1.5e5, 0.0, _INF, True, True,
                  "restraint stiffness once the slack is taken up",
                  label="Belt stiffness"),
        Parameter("damping", "N.s/m", 1.4e3, 0.0, _INF, False, True,
                  "restraint damping on the excursion rate",
                  label="Belt damping"),
        Parameter("load_limit", "N", 2.0e4, 0.0, _INF, True, True,
                  "load limiter: the belt pays out rather than exceed this tension (on "
                  "the one-mass Occupant, the sum of every load path the belt stands for: "
                  "shoulder, lap and knees)",
                  label="Belt load limit"),
        Parameter("fire_time", "s", 0.012, 0.0, _INF, False, True,
                  "time the pretensioner fires, from first contact",
                  label="Pretensioner fire time"),
        Parameter("pretension", "m", 0.02, 0.0, _INF, False, True,
                  "slack the pretensioner takes up when it fires (0: no pretensioner)",
                  label="Pretensioner pull-in"),
    )
}

#: The inputs: the vehicle's and the occupant's motion, as every restraint takes them.
BELT_INPUTS: dict[str, Signal] = RESTRAINT_INPUTS

#: The outputs of the belt (FMU names).
BELT_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F", "N", "belt tension >= 0: pulls the occupant rearward and the vehicle "
                         "forward"),
        Signal("excursion", "m", "occupant excursion relative to the vehicle, "
                                 "x_occupant - x_vehicle"),
        Signal("payout", "m", "belt paid out by the load limiter"),
        Signal("engage_time", "s", "first time the belt pulled, located within the step "
                                   "(-1 until it has)"),
    )
}

#: The Belt as the world outside its physics sees it. Its tension follows its inputs
#: directly (an algebraic law), which a master must know to order its evaluation.
SPEC = ModelSpec(
    name="Belt",
    description="Seat belt with slack, pretensioner and load limiter (crashfmu)",
    parameters=BELT_PARAMETERS, inputs=BELT_INPUTS, outputs=BELT_OUTPUTS,
    locals={"time": Signal("time", "s", "time since first contact, for the pretensioner")},
    feedthrough={"F": tuple(BELT_INPUTS), "excursion": ("x_vehicle", "x_occupant")},
    stop_time=0.15, step_size=1e-4, role="restraint")


@dataclass(frozen=True)
class BeltParameters:
    """Validated belt parameters (see ``BELT_PARAMETERS`` for units and ranges)."""

    slack: float = BELT_PARAMETERS["slack"].default
    stiffness: float = BELT_PARAMETERS["stiffness"].default
    damping: float = BELT_PARAMETERS["damping"].default
    load_limit: float = BELT_PARAMETERS["load_limit"].default
    fire_time: float = BELT_PARAMETERS["fire_time"].default
    pretension: float = BELT_PARAMETERS["pretension"].default

    def __post_init__(self) -> None:
        check_fields(self, BELT_PARAMETERS)


class BeltModel:
    """The belt's law and its state at time ``time`` [s]: ``payout`` [m], and
    ``engage_time`` [s], when it first pulled (``NOT_YET`` until it has)."""

    def __init__(self, params: BeltParameters) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Back to the start: nothing paid out, never pulled, t = 0."""
        self.payout = 0.0
        self.time = 0.0
        self.engage_time = NOT_YET

    def free_length(self, time: float) -> float:
        """Excursion [m] at which the belt starts to pull, at ``time`` [s]."""
        p = self.params
        fired = p.pretension if time >= p.fire_time else 0.0
        return p.slack - fired + self.payout

    def tension(self, excursion: float, rate: float, time: float) -> float:
        """The webbing's law ``k s + c d'`` with the limiter rigid [N], >= 0 (0 while slack)."""
        p = self.params
        stretch = excursion - self.free_length(time)
        if not stretch > 0.0:
            return 0.0
        force = p.stiffness * stretch + p.damping * rate
        return force if force > 0.0 else 0.0

    def force(self, excursion: float, rate: float, time: float | None = None) -> float:
        """Belt tension [N] for this excursion [m] and its rate [m/s] (at the model's own
        time unless ``time`` [s] is given): the webbing's law, or ``load_limit`` while the
        limiter yields (``F = k s + c (d' - payout')`` is held there)."""
        force = self.tension(excursion, rate, self.time if time is None else time)
        limit = self.params.load_limit
        return limit if force > limit else force

    def advance(self, h: float, excursion: float, rate: float) -> None:
        """Move on ``h`` s, integrating the payout on the inputs of the step's start: the
        excursion [m] goes on at its rate [m/s] through the step. The pretensioner fires
        at ``fire_time`` within the step, and the first time the belt pulls is located
        within it (``engage_time``).

        Raises ValueError, changing nothing, for a bad step or inputs that are not finite.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise InputError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        for name, value in (("excursion", excursion), ("excursion rate", rate)):
            if not math.isfinite(value):
                check_finite(name, value, "m" if name == "excursion" else "m/s")
        p = self.params
        start, end = self.time, self.time + h
        cuts = [start, p.fire_time, end] if start < p.fire_time < end else [start, end]
        for a, b in itertools.pairwise(cuts):
            stretch = excursion + rate * (a - start) - self.free_length(a)
            if self.engage_time < 0.0:
                found = first_pull(stretch, rate, b - a, p.stiffness, p.damping)
                if found is not None:
                    self.engage_time = a + found
            self.payout = pay_out(self.payout, stretch, rate, b - a, p.stiffness,
                                  p.damping, p.load_limit)
        self.time = end


def pay_out(payout: float, stretch: float, rate: float, span: float, stiffness: float,
            damping: float, load_limit: float) -> float:
    """The payout [m] after ``span`` [s] of the limiter's law, the excursion going on at
    ``rate`` [m/s] from a stretch ``s = d - L`` [m] (the free length L including
    ``payout`` [m]).

    While ``k s + c d' <= load_limit`` the limiter is rigid; beyond, it yields at
    ``payout' = d' - (load_limit - k s) / c``, holding ``F = load_limit``, until ``k s +
    c d'`` falls back to the limit; it never rewinds; with ``c = 0`` the payout jumps so
    that ``k s = load_limit``. With d' held, each mode is solved exactly: while yielding
    ``g = k s + c d' - load_limit`` relaxes as ``g' = k d' - (k / c) g``, towards ``c d'``
    with the time constant ``c / k``.
    """
    k, c, limit = stiffness, damping, load_limit
    excess = k * stretch + c * rate - limit
    mode = (_SLACK if not stretch > 0.0 else
            _YIELDING if excess > 0.0 or (excess == 0.0 and rate > 0.0) else _TAUT)
    left = span
    for _ in range(8):  # slack -> taut -> yielding -> taut -> slack at most
        if mode == _SLACK:  # the belt carries nothing: the limiter is rigid
            if not rate > 0.0 or -stretch / rate >= left:
                break
            left -= -stretch / rate
            stretch = 0.0
            mode = _YIELDING if c * rate >= limit else _TAUT
        elif mode == _TAUT:  # pulling below the limit: the limiter is rigid
            excess = k * stretch + c * rate - limit
            if rate > 0.0:  # on to the limit
                reach, stretch_then, mode = -excess / (k * rate), (limit - c * rate) / k, _YIELDING
            elif rate < 0.0:  # back to slack
                reach, stretch_then, mode = stretch / -rate, 0.0, _SLACK
            else:
                break
            if reach >= left:
                break
            left -= reach
            stretch = stretch_then
        elif c == 0.0:  # no damper: the payout takes up at once what exceeds the limit
            payout += stretch - limit / k
            stretch = limit / k
            if rate > 0.0:  # and follows the excursion while it grows
                payout += rate * left
                break
            mode = _TAUT
        else:  # yielding at the limit: g = k s + c d' - limit relaxes towards c d'
            excess = k * stretch + c * rate - limit
            decay = c / k
            release = (decay * math.log1p(excess / (-c * rate)) if rate < 0.0
                       else _INF)
            run = release if release < left else left
            paid = rate * run + (excess - c * rate) * -math.expm1(-run / decay) / k
            payout += paid
            if not release < left:
                break
            left -= run
            stretch = (limit - c * rate) / k  # released: k s + c d' = load_limit
            mode = _TAUT
    return payout
