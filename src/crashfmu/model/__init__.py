"""The models' physics, their parameter tables and specs: standard library only.

This package is bundled into every FMU (as ``crashfmu_<model>_model``), so it imports
nothing but the standard library and refers to itself by relative imports only. The
version below is the project's one version: the package, the wheel and every FMU read it.
"""

__version__ = "0.2.0.dev0"
