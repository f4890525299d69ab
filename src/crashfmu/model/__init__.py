"""The crash model's parameters and dynamics, standard library only.

This package is bundled into the FMU (as ``crashfmu_model``), so it imports nothing but the
standard library and refers to itself by relative imports only.
"""
