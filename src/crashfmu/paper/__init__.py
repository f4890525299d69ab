"""The paper's own computations (Luo et al. 2023): the closed-form inversion, its
drop-weight variant with gravity, drop-test design and reconstruction, and the e(v) relation.

Numpy and scipy over ``crashfmu.model``; nothing here knows of FMI or files.
"""
