"""SAE J211-1 channel frequency class (CFC) filters.

The standard's digital filter (J211-1, Appendix C) is a 2-pole Butterworth low-pass run
forward and then backward over the record, which makes it phaseless with a 4-pole roll-off.
With sample interval T and design frequency wd = 2 pi CFC 2.0775:

    wa = tan(wd T / 2),  d = 1 + sqrt(2) wa + wa^2
    a0 = wa^2 / d,  a1 = 2 a0,  a2 = a0
    b1 = -2 (wa^2 - 1) / d,  b2 = (-1 + sqrt(2) wa - wa^2) / d
    y[i] = a0 x[i] + a1 x[i-1] + a2 x[i-2] + b1 y[i-1] + b2 y[i-2]

End handling (the standard leaves it open): each end is extended by its point reflection
(2 x[0] - x[k], an odd reflection that keeps the end value and slope) over ``pad`` seconds,
10 ms by default, and each pass starts from the steady state of its first value; the
padding is cut off afterwards. That is scipy's ``filtfilt`` with ``padtype="odd"``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError

__all__ = [
    "CFC_CLASSES",
    "CFC_DESIGN_FACTOR",
    "cfc_coefficients",
    "cfc_filter",
    "check_uniform",
]

#: The channel frequency classes of J211-1 [Hz].
CFC_CLASSES = (60, 180, 600, 1000)
#: Design frequency of the 2-pole filter per Hz of CFC (J211-1 Appendix C).
CFC_DESIGN_FACTOR = 2.0775
#: Timing jitter tolerated in a "uniform" record, relative to its sample interval.
UNIFORM_TOLERANCE = 1e-3


def cfc_coefficients(cfc: float, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Numerator ``b`` and denominator ``a`` (scipy's convention) of one 2-pole pass."""
    wd = 2.0 * math.pi * cfc * CFC_DESIGN_FACTOR
    wa = math.tan(wd * dt / 2.0)
    d = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / d
    b1 = -2.0 * (wa * wa - 1.0) / d
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / d
    return np.array([a0, 2.0 * a0, a0]), np.array([1.0, -b1, -b2])


def check_uniform(time: ArrayLike, what: str = "the record") -> float:
    """The sample interval [s] of ``time``; an ``InputError`` if it is not uniform."""
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"{what} needs a one-dimensional time axis of at least 2 samples")
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(f"{what}: time sample {bad} is {t[bad]!r}; every time must be finite")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0:
        raise InputError(f"{what}: time must increase from sample to sample")
    worst = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[worst] - dt) > UNIFORM_TOLERANCE * dt:
        raise InputError(
            f"{what} is not uniformly sampled: step {worst} is {steps[worst]:.6g} s against "
            f"a median of {dt:.6g} s (tolerance {UNIFORM_TOLERANCE:g} of it); the CFC filter "
            f"needs uniform sampling, so resample the record first")
    return dt


def cfc_filter(time: ArrayLike, signal: ArrayLike, cfc: float, pad: float = 0.01
               ) -> NDArray[np.float64]:
    """Filter ``signal`` (any unit) sampled at ``time`` [s] with channel class ``cfc``.

    Raises
    ------
    InputError
        (a ValueError) for a CFC other than 60, 180, 600 or 1000; non-uniform sampling;
        NaN or infinite values; a sample rate too low for the class (below 4 x the design
        frequency, where the digital filter no longer follows the analogue one; J211
        recommends far more); or a record shorter than one period of the CFC.
    """
    from scipy.signal import filtfilt

    if cfc not in CFC_CLASSES:
        raise InputError(f"CFC {cfc!r} is not a J211 channel frequency class: use one of "
                         f"{', '.join(map(str, CFC_CLASSES))}")
    x = np.asarray(signal, dtype=float)
    t = np.asarray(time, dtype=float)
    if x.shape != t.shape:
        raise InputError(f"signal and time differ in length: {x.size} vs {t.size} samples")
    dt = check_uniform(t)
    if not np.all(np.isfinite(x)):
        bad = int(np.flatnonzero(~np.isfinite(x))[0])
        raise InputError(f"the signal is {x[bad]!r} at sample {bad} (t = {t[bad]:.6g} s): "
                         f"a CFC filter cannot pass NaN or infinite values")
    rate = 1.0 / dt
    design = CFC_DESIGN_FACTOR * cfc
    if rate < 4.0 * design:
        raise InputError(f"a sample rate of {rate:.6g} Hz is too low for CFC {cfc}: it needs "
                         f"at least {4.0 * design:.6g} Hz (J211 recommends sampling at 10x "
                         f"the class's -3 dB frequency or more)")
    duration = t[-1] - t[0]
    if duration < 1.0 / cfc or x.size < 16:
        raise InputError(f"the record ({x.size} samples over {duration * 1e3:.4g} ms) is too "
                         f"short to filter at CFC {cfc}: it needs at least 16 samples and "
                         f"{1e3 / cfc:.4g} ms")
    b, a = cfc_coefficients(cfc, dt)
    padlen = min(x.size - 1, max(0, round(pad / dt)))
    return np.asarray(filtfilt(b, a, x, padtype="odd", padlen=padlen))
