"""crashfmu: the spring-mass frontal crash pulse of Luo et al. (AIMS Press, 2023).

The closed-form inversion (``Inversion``), its drop-weight variant with gravity, the e(v)
relation, comparison metrics, and the FMI 2.0 co-simulation FMU ``CrashPulse`` built from
the same physics.
"""

from .closed_form import G_STANDARD, History, Inversion
from .comparison import agreement, max_abs_error, max_rel_error, nrmse, r_squared
from .drop_test import drop_energy, drop_height, drop_speed, equal_energy_height, reconstruct_impact
from .drop_weight import compare_gravity_solutions, exact_drop_weight, paper_drop_weight
from .model import __version__
from .model.dynamics import CrashPulseModel
from .model.parameters import PARAMETERS, CrashParameters
from .restitution import fit_restitution, paper_restitution

__all__ = [
    "G_STANDARD",
    "PARAMETERS",
    "CrashParameters",
    "CrashPulseModel",
    "History",
    "Inversion",
    "__version__",
    "agreement",
    "compare_gravity_solutions",
    "drop_energy",
    "drop_height",
    "drop_speed",
    "equal_energy_height",
    "exact_drop_weight",
    "fit_restitution",
    "max_abs_error",
    "max_rel_error",
    "nrmse",
    "paper_drop_weight",
    "paper_restitution",
    "r_squared",
    "reconstruct_impact",
]
