"""The restitution-speed relation e(v): the paper's quadratic fit, and fits to own data.

The paper (§3.1) fits its vehicle simulations with ``e = 62.42 - 1.89 v + 0.0196 v^2``,
with e in **percent** and v in **km/h** (the printed text gives no units; at 50 km/h this
gives 16.9 %, near the example's 15.7 %). The quadratic has its minimum at 48.2 km/h and
rises beyond, which is not physical. The paper does not state its speed range; crashfmu
takes 10 to 50 km/h (from low-speed bumper tests up to the 50 km/h NCAP speed the paper
evaluates) and refuses, or on request clamps, speeds outside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..verify.comparison import r_squared

__all__ = [
    "PAPER_FIT_PERCENT_KMH",
    "PAPER_FIT_RANGE_KMH",
    "RestitutionFit",
    "fit_restitution",
    "paper_restitution",
]

#: Coefficients (constant, linear, quadratic) of the paper's fit: e [%] of v [km/h].
PAPER_FIT_PERCENT_KMH = (62.42, -1.89, 0.0196)
#: Speeds [km/h] over which crashfmu uses the paper's fit.
PAPER_FIT_RANGE_KMH = (10.0, 50.0)


def paper_restitution(speed_kmh: ArrayLike,
                      outside: Literal["refuse", "clamp"] = "refuse") -> np.ndarray:
    """Restitution e (a fraction, 0..1) from the paper's fit at impact speed [km/h].

    Parameters
    ----------
    speed_kmh : array_like
        Impact speed in km/h.
    outside : {"refuse", "clamp"}
        What to do with speeds outside ``PAPER_FIT_RANGE_KMH``: raise InputError, or
        evaluate the fit at the nearest end of the range.
    """
    v = np.asarray(speed_kmh, dtype=float)
    low, high = PAPER_FIT_RANGE_KMH
    if not np.all(np.isfinite(v)):
        raise InputError("speed must be a finite number in km/h")
    if outside == "clamp":
        v = np.clip(v, low, high)
    elif outside == "refuse":
        bad = (v < low) | (v > high)
        if np.any(bad):
            first = float(v[bad].flat[0]) if v.ndim else float(v)
            raise InputError(
                f"speed = {first:g} km/h is outside the paper's e(v) fit, which crashfmu "
                f"uses from {low:g} to {high:g} km/h (the quadratic turns upward at "
                f"48.2 km/h); pass outside='clamp' to use the nearest end")
    else:
        raise InputError(f"outside must be 'refuse' or 'clamp', not {outside!r}")
    c0, c1, c2 = PAPER_FIT_PERCENT_KMH
    return np.asarray((c0 + c1 * v + c2 * v * v) / 100.0)


@dataclass(frozen=True)
class RestitutionFit:
    """A polynomial e(v) fitted to measured (v, e) pairs.

    ``coefficients`` run from the constant term up, in the units of the data given.
    """

    coefficients: tuple[float, ...]
    r_squared: float
    speed_range: tuple[float, float]

    def __call__(self, speed: ArrayLike) -> np.ndarray:
        """Evaluate the fit at ``speed`` (same unit as the fitted data)."""
        return np.asarray(np.polynomial.polynomial.polyval(np.asarray(speed, float),
                                                           self.coefficients))


def fit_restitution(speed: ArrayLike, e: ArrayLike, degree: int = 2) -> RestitutionFit:
    """Least-squares polynomial e(v) of ``degree`` through the data, with its R^2 (Eq 10)."""
    v = np.asarray(speed, dtype=float).ravel()
    y = np.asarray(e, dtype=float).ravel()
    if v.shape != y.shape:
        raise InputError(f"speed and e differ in length: {v.size} vs {y.size}")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(y))):
        raise InputError("speed and e must be finite numbers")
    if degree < 0 or v.size <= degree:
        raise InputError(f"a degree-{degree} fit needs more than {degree} points; "
                         f"got {v.size}")
    coefficients = np.polynomial.polynomial.polyfit(v, y, degree)
    fitted = np.polynomial.polynomial.polyval(v, coefficients)
    return RestitutionFit(tuple(float(c) for c in coefficients), r_squared(y, fitted),
                          (float(v.min()), float(v.max())))
