"""Pulse studies: parameter sweeps over a model, run on Dask, stored so that they resume.

``study`` reads a study file and lays out its cases; ``evaluate`` computes a batch of cases
on a worker; ``runner`` runs the batches on a Dask cluster and keeps the results.
"""

__all__ = ["DEFAULT_SAMPLES", "MAX_CASES"]

#: The largest study run without ``--max-cases``: 1e7 cases, about 1 GB of results
#: (a closed-form study of direct metrics runs it in a few seconds; an FMU study of that
#: size takes days on a few cores). Here, so that ``crashfmu --help`` imports no numpy.
MAX_CASES = 10_000_000
#: crashfmu sensitivity's default Saltelli base sample N: N (D + 2) cases (2,560 for 3
#: ranges). Here, for the same reason.
DEFAULT_SAMPLES = 512
