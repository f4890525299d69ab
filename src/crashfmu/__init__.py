"""crashfmu: the spring-mass frontal crash pulse of Luo et al. (AIMS Press, 2023).

The closed-form inversion (``Inversion``), its drop-weight variant with gravity, the e(v)
relation, comparison metrics, and the FMI 2.0 co-simulation FMU ``CrashPulse`` built from
the same physics.
"""

from typing import TYPE_CHECKING, Any

from .model import __version__

# Where each public name lives. They are imported on first use (PEP 562), so that
# ``crashfmu --version`` and the command line's start do not pay for numpy and scipy.
_WHERE = {
    "G_STANDARD": "paper.closed_form", "History": "paper.closed_form",
    "Inversion": "paper.closed_form",
    "agreement": "verify.comparison", "max_abs_error": "verify.comparison",
    "max_rel_error": "verify.comparison", "nrmse": "verify.comparison",
    "r_squared": "verify.comparison",
    "drop_energy": "paper.drop_test", "drop_height": "paper.drop_test",
    "drop_speed": "paper.drop_test", "equal_energy_height": "paper.drop_test",
    "reconstruct_impact": "paper.drop_test",
    "compare_gravity_solutions": "paper.drop_weight", "exact_drop_weight": "paper.drop_weight",
    "paper_drop_weight": "paper.drop_weight",
    "CrashPulseModel": "model.dynamics",
    "PARAMETERS": "model.parameters", "CrashParameters": "model.parameters",
    "fit_restitution": "paper.restitution", "paper_restitution": "paper.restitution",
}

if TYPE_CHECKING:
    from .model.dynamics import CrashPulseModel
    from .model.parameters import PARAMETERS, CrashParameters
    from .paper.closed_form import G_STANDARD, History, Inversion
    from .paper.drop_test import (
        drop_energy,
        drop_height,
        drop_speed,
        equal_energy_height,
        reconstruct_impact,
    )
    from .paper.drop_weight import compare_gravity_solutions, exact_drop_weight, paper_drop_weight
    from .paper.restitution import fit_restitution, paper_restitution
    from .verify.comparison import agreement, max_abs_error, max_rel_error, nrmse, r_squared


def __getattr__(name: str) -> Any:
    import importlib

    if name not in _WHERE:
        raise AttributeError(f"module 'crashfmu' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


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
