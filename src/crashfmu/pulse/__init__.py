"""Crash pulses as measured: metrics, SAE J211 filters, file readers, inversion.

Conventions: vehicle longitudinal acceleration [m/s^2], positive forward (toward the
barrier), so a frontal crash pulse is negative; time [s] from first contact.
"""

from .filters import CFC_CLASSES, cfc_filter
from .metrics import PulseMetrics, clip_3ms, pulse_metrics

__all__ = ["CFC_CLASSES", "PulseMetrics", "cfc_filter", "clip_3ms", "pulse_metrics"]
