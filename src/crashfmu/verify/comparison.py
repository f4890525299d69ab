"""Agreement between two time histories: the paper's R^2 (Eq 10) and plain error norms."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError

__all__ = ["ROUND_OFF", "agreement", "as_bound", "max_abs_error", "max_rel_error", "nrmse",
           "r_squared"]


def _pair(y_true: ArrayLike, y_pred: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(y_true, dtype=float)
    b = np.asarray(y_pred, dtype=float)
    if a.shape != b.shape:
        raise InputError(f"the two histories differ in shape: {a.shape} vs {b.shape}")
    if a.size == 0:
        raise InputError("the histories are empty")
    return a, b


def unexplained_fraction(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """``1 - R^2`` computed directly: sum((y - y_hat)^2) / sum((y - mean(y))^2).

    For near-perfect agreement R^2 rounds to 1.0 in floating point; this keeps the digits.
    """
    a, b = _pair(y_true, y_pred)
    spread = float(np.sum((a - a.mean()) ** 2))
    return float("nan") if spread == 0.0 else float(np.sum((a - b) ** 2)) / spread


def r_squared(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """Coefficient of determination exactly as the paper's Eq 10.

    ``1 - sum((y - y_hat)^2) / sum((y - mean(y))^2)``, with ``y`` the reference ("true")
    values. 1 is perfect agreement; it can be negative. A constant reference has no
    variance and gives NaN.
    """
    return 1.0 - unexplained_fraction(y_true, y_pred)


def max_abs_error(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """Largest |y - y_hat|, in the unit of the signal."""
    a, b = _pair(y_true, y_pred)
    return float(np.max(np.abs(a - b)))


def max_rel_error(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """Largest |y - y_hat| divided by the reference's peak magnitude max |y|.

    Normalised by the peak rather than point by point, because crash signals pass through
    zero (velocity at t_m, acceleration at first contact) where a pointwise ratio explodes.
    """
    a, b = _pair(y_true, y_pred)
    peak = float(np.max(np.abs(a)))
    return float("nan") if peak == 0.0 else max_abs_error(a, b) / peak


def nrmse(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """Root-mean-square error divided by the reference's range (max - min)."""
    a, b = _pair(y_true, y_pred)
    span = float(np.ptp(a))
    rms = float(np.sqrt(np.mean((a - b) ** 2)))
    return float("nan") if span == 0.0 else rms / span


def agreement(y_true: ArrayLike, y_pred: ArrayLike) -> dict[str, float]:
    """All four measures at once, keyed ``r2``, ``max_abs``, ``max_rel``, ``nrmse``."""
    return {"r2": r_squared(y_true, y_pred), "max_abs": max_abs_error(y_true, y_pred),
            "max_rel": max_rel_error(y_true, y_pred), "nrmse": nrmse(y_true, y_pred)}


#: Below this, a relative error or 1 - R^2 is round-off, not a difference between two
#: computations. Two exact computations of a crash agree to 1e-15..1e-13 here, and the
#: digits change with the machine, numpy, scipy and libm; 1e-12 sits 100 times above the
#: largest such figure seen and 1000 times below the tightest tolerance the project checks
#: (1e-9).
ROUND_OFF = 1e-12


def as_bound(value: float, floor: float = ROUND_OFF, spec: str = ".1e") -> str:
    """An agreement figure as printed: ``"< 1e-12"`` at round-off (below ``floor``), so
    that the same agreement prints the same on every machine; otherwise ``value`` in the
    format ``spec``. NaN (nothing to compare) prints as ``nan``."""
    if value < floor:
        return f"< {floor:.0e}".replace("e-0", "e-").replace("e+0", "e+")
    return format(value, spec)
