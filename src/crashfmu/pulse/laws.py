"""Vehicle laws fitted to a measured pulse: ``paper``, ``bilinear`` and ``table``.

Each fit runs from first contact to separation (the record's, see ``pulse_metrics``) and
is judged by R^2 (the paper's Eq 10) of acceleration, velocity and displacement against
the record. The laws are in ``crashfmu.model.vehicle_laws``; how each is fitted:

* ``paper``: the least-squares (x_max, e) of ``invert_pulse`` (today's ``invert
  --pulse``), loading ``k = m (v0 / x_max)**2``, unloading ``k / e**2``.
* ``bilinear``: (k1, k2, x_knee) by least squares on the acceleration from first contact
  to separation, from four starts (the knee makes the cost many-valleyed), each candidate
  with the unloading below.
* ``table``: the record's own loading curve ``F(x) = -m a(t)`` against its crush x(t)
  from first contact to t_m. Up to t_m the record moves toward the barrier (v > 0), so
  its crush grows from sample to sample and F is single-valued in x. The smoothing rule:
  points every ``bin_width`` (0.5 mm unless given) of crush from 0 to the record's peak
  crush, each the mean of the record's force over the samples within half a bin of it
  (the linear interpolation of the samples where there are none), held at >= 0, the last
  force held beyond the last point.

The unloading of ``bilinear`` and ``table`` starts at the peak with the loading force
there, along its own stiffness ``k_u``, fitted to the record's rebound: the quarter
sinusoid of the unloading leaves at ``F_u / sqrt(k_u m)``, so ``k_u = F_u**2 / (m
v_r**2)`` gives the record's rebound speed ``v_r`` exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.vehicle_laws import (
    LAWS,
    Impact,
    VehicleLaw,
    bilinear_law,
    paper_law,
    table_law,
)
from ..verify.comparison import r_squared
from .inversion import invert_pulse
from .metrics import Kinematics, from_time_zero

__all__ = ["DEFAULT_BIN_WIDTH", "LawFit", "fit_law", "impact_history", "loading_table"]

#: Crush between the points of a ``table`` law [m].
DEFAULT_BIN_WIDTH = 5e-4


@dataclass(frozen=True)
class LawFit:
    """A vehicle law fitted to a record, and how well it follows it.

    Attributes
    ----------
    law : VehicleLaw
        The fitted law.
    impact : Impact
        Its free impact at the record's mass and v0.
    parameters : dict
        Name to (value, unit, meaning) of each fitted number.
    time : ndarray
        The samples compared [s], from first contact to separation.
    measured : dict
        ``a`` [m/s^2], ``v`` [m/s], ``x`` [m] of the record at ``time``.
    model : dict
        The same of the law.
    r2 : dict
        R^2 (Eq 10) of ``acceleration``, ``velocity`` and ``displacement``.
    """

    law: VehicleLaw
    impact: Impact
    parameters: dict[str, tuple[float, str, str]]
    time: np.ndarray
    measured: dict[str, np.ndarray]
    model: dict[str, np.ndarray]
    r2: dict[str, float]


def impact_history(impact: Impact, t: ArrayLike) -> dict[str, np.ndarray]:
    """``x`` [m], ``v`` [m/s], ``a`` [m/s^2] and ``F`` [N] of an impact at times ``t``
    [s] >= 0."""
    states = np.array([impact.state(float(ti)) for ti in np.asarray(t, dtype=float)])
    states = states.reshape(-1, 4)
    return {"x": states[:, 0], "v": states[:, 1], "a": states[:, 2], "F": states[:, 3]}


def loading_table(crush: ArrayLike, force: ArrayLike, x_peak: float,
                  bin_width: float = DEFAULT_BIN_WIDTH
                  ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The smoothed loading curve of the module notes: (crush [m], force [N]) points every
    ``bin_width`` [m] from 0 to ``x_peak`` [m], from the record's samples ``crush`` [m]
    (increasing) and ``force`` [N]."""
    x = np.asarray(crush, dtype=float)
    f = np.asarray(force, dtype=float)
    if not (bin_width > 0.0 and np.isfinite(bin_width)):
        raise InputError(f"bin width = {bin_width!r} m is not allowed: a finite number > 0")
    if not x_peak > bin_width:
        raise InputError(f"the record's peak crush {x_peak!r} m is not more than one bin "
                         f"({bin_width:g} m): there is no loading curve to tabulate")
    points = np.append(np.arange(0.0, x_peak, bin_width), x_peak)
    if points[-1] - points[-2] < 0.5 * bin_width:
        points = np.delete(points, -2)  # no sliver of a last bin
    means = np.interp(points, x, f)
    low = np.searchsorted(x, points - 0.5 * bin_width, side="left")
    high = np.searchsorted(x, points + 0.5 * bin_width, side="right")
    sums = np.concatenate([[0.0], np.cumsum(f)])
    filled = high > low
    means[filled] = (sums[high] - sums[low])[filled] / (high - low)[filled]
    return tuple(float(p) for p in points), tuple(float(m) for m in np.maximum(means, 0.0))


def _rebound_stiffness(force: float, mass: float, v_rebound: float) -> float:
    """``k_u`` [N/m] of an unloading from ``force`` [N] that leaves at ``v_rebound``."""
    return force * force / (mass * v_rebound * v_rebound)


def fit_law(time: ArrayLike, acceleration: ArrayLike, mass: float, v0: float, law: str,
            *, bin_width: float = DEFAULT_BIN_WIDTH) -> LawFit:
    """Fit the vehicle law ``law`` (``paper``, ``bilinear`` or ``table``) to a measured
    pulse (see the module notes).

    ``time`` [s] is zero at first contact, ``acceleration`` [m/s^2] forward-positive (a
    frontal pulse is negative), ``mass`` [kg] and ``v0`` [m/s] are the vehicle's.

    Raises
    ------
    InputError
        for a law that is not one of ``LAWS``, and for a record that never brings the
        vehicle to rest or does not rebound.
    """
    if law not in LAWS:
        raise InputError(f"no vehicle law {law!r}: the laws are {', '.join(LAWS)}")
    t_all = np.asarray(time, dtype=float)
    a_all = np.asarray(acceleration, dtype=float)
    inverted = invert_pulse(t_all, a_all, mass, v0, fit=law == "paper")
    metrics = inverted.metrics
    t, a, _ = from_time_zero(t_all, a_all, 0.0)
    kin = Kinematics(t, a, v0)
    end = metrics.t_separation if metrics.t_separation is not None else float(t[-1])
    window = t <= end
    tw = t[window] - t[0]
    measured = {"a": a[window], "v": kin.v[window], "x": kin.x[window]}
    assert metrics.rebound_velocity is not None  # invert_pulse refuses a record without
    v_rebound = -metrics.rebound_velocity
    t_m = inverted.t_zero_velocity
    parameters: dict[str, tuple[float, str, str]]
    if law == "paper":
        assert inverted.fitted is not None
        best = inverted.fitted.model
        vehicle = paper_law(float(best.k), float(best.e))
        parameters = {
            "x_max": (float(best.x_max), "m", "maximum dynamic crush (least squares)"),
            "e": (float(best.e), "1", "coefficient of restitution (least squares)"),
            "k": (float(best.k), "N/m", "loading stiffness m (v0 / x_max)^2"),
            "k_unload": (float(best.k_unload), "N/m", "unloading stiffness k / e^2"),
        }
    elif law == "table":
        loading = t <= t_m
        crush, force = loading_table(kin.x[loading], -mass * a[loading],
                                     float(kin.x[loading][-1]), bin_width)
        f_peak = force[-1]
        if not f_peak > 0.0:
            raise InputError("the record's force at its peak crush is not > 0, so no "
                             "unloading can give its rebound")
        vehicle = table_law(crush, force, _rebound_stiffness(f_peak, mass, v_rebound))
        parameters = {
            "points": (float(len(crush)), "1", f"force-crush points, every "
                                                f"{bin_width * 1e3:g} mm of crush"),
            "x_peak": (crush[-1], "m", "the record's peak crush, the table's last point"),
            "F_peak": (f_peak, "N", "the table's force at its last point"),
            "k_unload": (vehicle.unloading_stiffness, "N/m",
                         "unloading stiffness from the peak, fitted to the rebound speed"),
        }
    else:
        vehicle = _fit_bilinear(t, a, mass, v0, end, v_rebound,
                                float(metrics.dynamic_crush or 0.0))
        parameters = {
            "k1": (vehicle.loading.force[1] / vehicle.loading.crush[1], "N/m",
                   "loading stiffness up to the knee"),
            "k2": (vehicle.loading.final_stiffness, "N/m",
                   "loading stiffness beyond the knee"),
            "x_knee": (vehicle.loading.crush[1], "m", "crush at the knee"),
            "k_unload": (vehicle.unloading_stiffness, "N/m",
                         "unloading stiffness from the peak, fitted to the rebound speed"),
        }
    impact = Impact(vehicle, mass, v0)
    model = impact_history(impact, tw)
    r2 = {"acceleration": r_squared(measured["a"], model["a"]),
          "velocity": r_squared(measured["v"], model["v"]),
          "displacement": r_squared(measured["x"], model["x"])}
    return LawFit(vehicle, impact, parameters, tw, measured, model, r2)


def _fit_bilinear(t: np.ndarray, a: np.ndarray, mass: float, v0: float, end: float,
                  v_rebound: float, x_max: float) -> VehicleLaw:
    """(k1, k2, x_knee) by least squares on the acceleration from first contact to
    separation, the unloading of each candidate fitted to the rebound speed."""
    from scipy.optimize import least_squares

    window = t <= end
    tw, aw = t[window] - t[0], a[window]
    k_paper = mass * (v0 / x_max) ** 2

    def law(p: np.ndarray) -> VehicleLaw:
        k1, k2, knee = (float(k_paper * p[0]), float(k_paper * p[1]),
                        float(x_max * p[2]))
        peak = Impact(bilinear_law(k1, k2, knee, 1.0), mass, v0)
        return bilinear_law(k1, k2, knee,
                            _rebound_stiffness(peak.unloading_force, mass, v_rebound))

    def residual(p: np.ndarray) -> np.ndarray:
        return np.asarray(impact_history(Impact(law(p), mass, v0), tw)["a"] - aw)

    # The knee makes the cost many-valleyed: start from a soft, an even and a stiff end.
    best = None
    for start in ([1.0, 1.0, 0.5], [0.5, 2.0, 0.5], [2.0, 0.5, 0.3], [1.0, 2.0, 0.8]):
        result = least_squares(residual, x0=start, bounds=([1e-3, 0.0, 1e-3],
                                                           [1e3, 1e3, 0.999]),
                               x_scale=[1.0, 1.0, 0.1])
        if best is None or result.cost < best.cost:
            best = result
    assert best is not None
    return law(best.x)


def parameters_payload(fit: LawFit) -> dict[str, Any]:
    """``fit.parameters`` as JSON: name to {value, unit, meaning}."""
    return {n: {"value": v, "unit": u, "meaning": d} for n, (v, u, d) in
            fit.parameters.items()}
