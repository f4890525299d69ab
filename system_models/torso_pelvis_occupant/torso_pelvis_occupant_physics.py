"""A two-mass occupant: the torso, held by the shoulder belt and the airbag, and the
pelvis, held by the lap belt and the knee bolster, joined by a spine of stiffness and
damping. Standard library only: this module is bundled into the FMUs.

In the ground frame, x toward the barrier from the vehicle's point of first contact, with
``F_spine = spine_stiffness (x_torso - x_pelvis) + spine_damping (v_torso - v_pelvis)``:

* ``torso_mass x_torso'' = -(F_shoulder + F_airbag + F_spine)``;
* ``pelvis_mass x_pelvis'' = -(F_lap + F_knee) + F_spine``.

Each restraint force is >= 0 and pushes its body rearward. Both bodies start at x = 0
with ``speed``. The sum of the four inputs is the output ``F_restraint``, the load the
occupant puts back into the vehicle (a direct feedthrough of the four).

With the forces held over a communication step, the step is solved exactly: the centre of
mass moves on a parabola, and the torso's position relative to the pelvis, ``r``, is a
damped oscillator under a constant force (``r'' + (c / mu) r' + (k / mu) r = f``, with
the reduced mass ``mu = m_t m_p / (m_t + m_p)`` and ``f = -F_torso / m_t + F_pelvis /
m_p``), solved in closed form whether it is under-, critically or over-damped. The
defaults and their sources are in ``system_models/torso_pelvis_occupant/README.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .spec import ModelSpec, Parameter, Signal, check_fields, check_finite

__all__ = ["SPEC", "TORSO_PELVIS_INPUTS", "TORSO_PELVIS_OUTPUTS", "TORSO_PELVIS_PARAMETERS",
           "TorsoPelvisModel", "TorsoPelvisParameters", "oscillator_step"]

_INF = math.inf

#: The occupant's parameters, in the order the FMU declares them.
TORSO_PELVIS_PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("torso_mass", "kg", 45.0, 0.0, _INF, True, True,
                  "upper body held by the shoulder belt and the airbag: head, neck, "
                  "thorax, arms",
                  label="Torso mass"),
        Parameter("pelvis_mass", "kg", 32.7, 0.0, _INF, True, True,
                  "lower body held by the lap belt and the knee bolster: pelvis, "
                  "abdomen, legs",
                  label="Pelvis mass"),
        Parameter("spine_stiffness", "N/m", 5.0e4, 0.0, _INF, True, True,
                  "stiffness of the spine between torso and pelvis",
                  label="Spine stiffness"),
        Parameter("spine_damping", "N.s/m", 1.0e3, 0.0, _INF, False, True,
                  "damping of the spine between torso and pelvis",
                  label="Spine damping"),
        Parameter("speed", "m/s", 13.89, -_INF, _INF, True, True,
                  "initial velocity of both bodies toward the barrier; a system sets it "
                  "to the vehicle's impact speed",
                  label="Occupant initial speed"),
    )
}

#: The inputs: the four restraints' forces, each >= 0 and acting rearward.
TORSO_PELVIS_INPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("F_shoulder", "N", "shoulder belt tension on the torso, >= 0, acting rearward"),
        Signal("F_airbag", "N", "airbag force on the torso, >= 0, acting rearward"),
        Signal("F_lap", "N", "lap belt tension on the pelvis, >= 0, acting rearward"),
        Signal("F_knee", "N", "knee bolster force on the pelvis, >= 0, acting rearward"),
    )
}

#: The outputs (FMU names).
TORSO_PELVIS_OUTPUTS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("x_torso", "m", "torso displacement in the ground frame, toward the barrier",
               body="chest"),
        Signal("v_torso", "m/s", "torso velocity, positive toward the barrier",
               body="chest"),
        Signal("a_torso", "m/s2", "torso acceleration at the end of the last step, "
                                  "positive toward the barrier", body="chest"),
        Signal("x_pelvis", "m", "pelvis displacement in the ground frame, toward the "
                                "barrier", body="pelvis"),
        Signal("v_pelvis", "m/s", "pelvis velocity, positive toward the barrier",
               body="pelvis"),
        Signal("a_pelvis", "m/s2", "pelvis acceleration at the end of the last step, "
                                   "positive toward the barrier", body="pelvis"),
        Signal("F_restraint", "N", "sum of the four restraint forces, F_shoulder + "
                                   "F_airbag + F_lap + F_knee: what the restraints put on "
                                   "the vehicle"),
    )
}

#: The TorsoPelvisOccupant as the world outside its physics sees it.
SPEC = ModelSpec(
    name="TorsoPelvisOccupant",
    description="Two-mass occupant: torso and pelvis joined by a spine, held by shoulder "
                "belt, airbag, lap belt and knee bolster (crashfmu)",
    parameters=TORSO_PELVIS_PARAMETERS, inputs=TORSO_PELVIS_INPUTS,
    outputs=TORSO_PELVIS_OUTPUTS,
    locals={"F_torso_applied": Signal("F_torso_applied", "N",
                                      "F_shoulder + F_airbag held over the last step "
                                      "(behind the output a_torso)"),
            "F_pelvis_applied": Signal("F_pelvis_applied", "N",
                                       "F_lap + F_knee held over the last step (behind "
                                       "the output a_pelvis)")},
    feedthrough={"F_restraint": tuple(TORSO_PELVIS_INPUTS)},
    stop_time=0.15, step_size=1e-4, role="occupant")


@dataclass(frozen=True)
class TorsoPelvisParameters:
    """Validated parameters (see ``TORSO_PELVIS_PARAMETERS`` for units and ranges)."""

    torso_mass: float = TORSO_PELVIS_PARAMETERS["torso_mass"].default
    pelvis_mass: float = TORSO_PELVIS_PARAMETERS["pelvis_mass"].default
    spine_stiffness: float = TORSO_PELVIS_PARAMETERS["spine_stiffness"].default
    spine_damping: float = TORSO_PELVIS_PARAMETERS["spine_damping"].default
    speed: float = TORSO_PELVIS_PARAMETERS["speed"].default

    def __post_init__(self) -> None:
        check_fields(self, TORSO_PELVIS_PARAMETERS)


def oscillator_step(r: float, rate: float, h: float, half_damping: float, omega2: float,
                    rest: float) -> tuple[float, float]:
    """``(r, r')`` after ``h`` [s] of ``r'' + 2 a r' + w^2 r = w^2 rest``, from ``r`` [m]
    and ``rate`` [m/s], with ``a = half_damping`` [1/s] >= 0 and ``w^2 = omega2``
    [1/s^2] > 0: exact, under-, critically or over-damped.

    With ``y = r - rest``, ``b^2 = w^2 - a^2``, ``C = cos(b h)`` and ``S = sin(b h) / b``
    (their hyperbolic forms where ``b^2 < 0``, ``C = 1`` and ``S = h`` where it is 0):
    ``y(h) = e^(-a h) (y C + (y' + a y) S)``, ``y'(h) = e^(-a h) (y' C - (a y' + w^2 y) S)``.
    The over-damped case is written, where ``g h >= 1`` (``g^2 = a^2 - w^2``), with
    ``e^((g - a) h)`` and ``e^(-(g + a) h)``, which cannot overflow where ``e^(-a h)
    cosh(g h)`` would; below, with sinh and cosh, which lose nothing to cancellation.
    """
    y = r - rest
    beta2 = omega2 - half_damping * half_damping
    if beta2 > 0.0:
        beta = math.sqrt(beta2)
        decay = math.exp(-half_damping * h)
        c, s = decay * math.cos(beta * h), decay * math.sin(beta * h) / beta
    elif beta2 < 0.0:
        gamma = math.sqrt(-beta2)
        if gamma * h < 1.0:  # sinh of a small argument: no cancellation, no overflow
            decay = math.exp(-half_damping * h)
            c, s = decay * math.cosh(gamma * h), decay * math.sinh(gamma * h) / gamma
        else:
            slow = math.exp((gamma - half_damping) * h)
            fast = math.exp(-(gamma + half_damping) * h)
            c, s = 0.5 * (slow + fast), 0.5 * (slow - fast) / gamma
    else:
        decay = math.exp(-half_damping * h)
        c, s = decay, decay * h
    y1 = y * c + (rate + half_damping * y) * s
    rate1 = rate * c - (half_damping * rate + omega2 * y) * s
    return rest + y1, rate1


class TorsoPelvisModel:
    """State and exact stepping of torso and pelvis under piecewise-constant restraint
    forces.

    Attributes: ``x_torso``, ``x_pelvis`` [m], ``v_torso``, ``v_pelvis`` [m/s],
    ``a_torso``, ``a_pelvis`` [m/s^2] (at the end of the last step, for its forces) and
    ``F_torso_applied``, ``F_pelvis_applied`` [N], those forces.
    """

    def __init__(self, params: TorsoPelvisParameters) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Back to the start: both bodies at x = 0, moving at ``speed``, no force."""
        self.x_torso = self.x_pelvis = 0.0
        self.v_torso = self.v_pelvis = self.params.speed
        self.a_torso = self.a_pelvis = 0.0
        self.F_torso_applied = self.F_pelvis_applied = 0.0

    @staticmethod
    def restraint_force(f_shoulder: float, f_airbag: float, f_lap: float,
                        f_knee: float) -> float:
        """The four restraints' total force on the occupant [N]."""
        return f_shoulder + f_airbag + f_lap + f_knee

    def spine_force(self) -> float:
        """The spine's force [N] at the present state: pulls the torso rearward and the
        pelvis forward while the torso is ahead of the pelvis."""
        p = self.params
        return (p.spine_stiffness * (self.x_torso - self.x_pelvis)
                + p.spine_damping * (self.v_torso - self.v_pelvis))

    def advance(self, h: float, f_shoulder: float, f_airbag: float, f_lap: float,
                f_knee: float) -> None:
        """Step exactly by ``h`` seconds with the four forces [N] held.

        Raises InputError (a ValueError), changing nothing, for a step that is not a
        finite number > 0, a force that is not finite, or a step that would leave the
        floating-point range.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise InputError(f"step size = {h!r} s is not allowed: the communication "
                             f"step must be a finite number > 0 s")
        for name, value in (("F_shoulder", f_shoulder), ("F_airbag", f_airbag),
                            ("F_lap", f_lap), ("F_knee", f_knee)):
            if not math.isfinite(value):
                check_finite(name, value, "N")
        p = self.params
        m_t, m_p = p.torso_mass, p.pelvis_mass
        total = m_t + m_p
        reduced = m_t * m_p / total
        on_torso, on_pelvis = f_shoulder + f_airbag, f_lap + f_knee
        # The centre of mass: a parabola under the total force.
        accel = -(on_torso + on_pelvis) / total
        x_c = (m_t * self.x_torso + m_p * self.x_pelvis) / total
        v_c = (m_t * self.v_torso + m_p * self.v_pelvis) / total
        x_c1, v_c1 = x_c + h * (v_c + 0.5 * accel * h), v_c + accel * h
        # The torso relative to the pelvis: a damped oscillator under a constant force.
        omega2 = p.spine_stiffness / reduced
        rest = (-on_torso / m_t + on_pelvis / m_p) / omega2
        r1, rate1 = oscillator_step(self.x_torso - self.x_pelvis, self.v_torso - self.v_pelvis,
                                    h, 0.5 * p.spine_damping / reduced, omega2, rest)
        x_t, x_p = x_c1 + m_p / total * r1, x_c1 - m_t / total * r1
        v_t, v_p = v_c1 + m_p / total * rate1, v_c1 - m_t / total * rate1
        spine = p.spine_stiffness * r1 + p.spine_damping * rate1
        a_t, a_p = -(on_torso + spine) / m_t, (spine - on_pelvis) / m_p
        if not math.isfinite(x_t + x_p + v_t + v_p + a_t + a_p):
            raise InputError(f"F_shoulder + F_airbag = {on_torso!r} N and F_lap + F_knee = "
                             f"{on_pelvis!r} N over a step of {h:g} s drive the occupant "
                             f"beyond floating-point range")
        self.x_torso, self.x_pelvis, self.v_torso, self.v_pelvis = x_t, x_p, v_t, v_p
        self.a_torso, self.a_pelvis = a_t, a_p
        self.F_torso_applied, self.F_pelvis_applied = on_torso, on_pelvis
