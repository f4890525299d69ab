"""Writes TorsoPelvisOccupant_in.csv and TorsoPelvisOccupant_out.csv, the occupant's
conformance case, from the exact solution (run: python torso_pelvis_occupant_conformance.py).

Constant forces on the default occupant (torso 45 kg, pelvis 32.7 kg, spine 5e4 N/m and
1e3 N.s/m, 13.89 m/s): F_shoulder = 3000 N and F_airbag = 1000 N on the torso, F_lap =
2000 N and F_knee = 500 N on the pelvis. The centre of mass decelerates at a constant
(F_T + F_P) / M; the torso relative to the pelvis, r = x_torso - x_pelvis, starts at 0 at
rest and obeys mu r'' + c r' + k r = mu f with mu = m_t m_p / M and f = -F_T / m_t + F_P / m_p:
under-damped at the defaults, so
    r = r_eq (1 - e^(-a t) (cos(b t) + (a / b) sin(b t))),  r_eq = mu f / k,
    a = c / (2 mu), b = sqrt(k / mu - a^2).
Standard library only, and nothing of crashfmu: the expected values do not come from the
model under test (which steps a general form of this solution from each step's state).
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).parent
STEP, STOP = 1e-4, 0.1  # [s]
M_T, M_P, K, C, SPEED = 45.0, 32.7, 5.0e4, 1.0e3, 13.89  # the defaults (README.md)
F_SHOULDER, F_AIRBAG, F_LAP, F_KNEE = 3000.0, 1000.0, 2000.0, 500.0  # [N]


def exact(t: float) -> tuple[float, float, float, float, float, float]:
    """x_torso, v_torso, a_torso, x_pelvis, v_pelvis, a_pelvis at t [s]."""
    total, mu = M_T + M_P, M_T * M_P / (M_T + M_P)
    f_t, f_p = F_SHOULDER + F_AIRBAG, F_LAP + F_KNEE
    accel = -(f_t + f_p) / total
    x_c, v_c = SPEED * t + 0.5 * accel * t * t, SPEED + accel * t
    f = -f_t / M_T + f_p / M_P
    r_eq, a = mu * f / K, C / (2.0 * mu)
    b = math.sqrt(K / mu - a * a)
    decay = math.exp(-a * t)
    r = r_eq * (1.0 - decay * (math.cos(b * t) + a / b * math.sin(b * t)))
    rate = r_eq * decay * (a * a / b + b) * math.sin(b * t)
    spine = K * r + C * rate
    return (x_c + M_P / total * r, v_c + M_P / total * rate, -(f_t + spine) / M_T,
            x_c - M_T / total * r, v_c - M_T / total * rate, (spine - f_p) / M_P)


def main(out_dir: Path = HERE) -> None:
    """Write the two files into out_dir (the folder of this script unless told)."""
    n = round(STOP / STEP)
    with (out_dir / "TorsoPelvisOccupant_in.csv").open("w") as out:
        out.write("time,F_shoulder,F_airbag,F_lap,F_knee\n")
        for i in range(n + 1):
            out.write(f"{i * STEP!r},{F_SHOULDER!r},{F_AIRBAG!r},{F_LAP!r},{F_KNEE!r}\n")
    with (out_dir / "TorsoPelvisOccupant_out.csv").open("w") as out:
        out.write("# Exact: constant forces, the centre of mass on a parabola, the spine an "
                  "under-damped oscillator (torso_pelvis_occupant_conformance.py)\n"
                  "# tolerance x_torso 1e-9 rounding of 1000 exact steps of a 1.4 m path\n"
                  "# tolerance v_torso 1e-9 rounding of 1000 steps of 13.89 m/s\n"
                  "# tolerance a_torso 1e-7 the spine force (5e4 N/m times r) over 45 kg, "
                  "from r to rounding\n"
                  "# tolerance x_pelvis 1e-9 as x_torso\n"
                  "# tolerance v_pelvis 1e-9 as v_torso\n"
                  "# tolerance a_pelvis 1e-7 as a_torso, over 32.7 kg\n"
                  "# tolerance F_restraint 1e-9 one sum, to rounding\n")
        out.write("time,x_torso,v_torso,a_torso,x_pelvis,v_pelvis,a_pelvis,F_restraint\n")
        total = F_SHOULDER + F_AIRBAG + F_LAP + F_KNEE
        for k in range(100):  # 0.3 ms past each millisecond, a step after the start
            t = round(3 + 10 * k) * STEP
            values = ",".join(repr(v) for v in exact(t))
            out.write(f"{t!r},{values},{total!r}\n")


# ------------------------------------------------- the conformance tests' tables
# Read by tests/test_conformance.py and tests/fmi2_raw.py through the registry entry
# (tests/model_tables.py says what each is); plain data, from first principles.

#: Parameter and input values away from the defaults, read back in Initialization Mode.
INITIALIZATION_SETTINGS: list[dict[str, float]] = [
    {"torso_mass": 50.0, "speed": 12.5, "F_shoulder": 2000.0, "F_knee": 300.0},
    {"speed": -1.0, "spine_damping": 0.0}]
#: The pair probe's occupant: two 40 kg bodies at 12.5 m/s, 2 kN on each.
PAIR_SETTINGS: dict[str, float] = {"torso_mass": 40.0, "pelvis_mass": 40.0, "speed": 12.5,
                                   "F_shoulder": 2000.0, "F_lap": 2000.0}


def pair_expected(t: float) -> dict[str, float]:
    """50 m/s2 on both bodies at t [s]: the spine stays relaxed, x = v t - 50 t^2 / 2."""
    x = 12.5 * t - 50.0 * t * t / 2.0
    return {"x_torso": x, "x_pelvis": x, "v_pelvis": 12.5 - 50.0 * t, "torso_mass": 40.0}


if __name__ == "__main__":
    main()
