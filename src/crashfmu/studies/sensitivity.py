"""``crashfmu sensitivity``: which parameters matter, as Sobol first-order and total
indices (SALib) of every metric of a study over its ``[vary]`` ranges.

The study file is a sweep's, its ``[vary]`` ranges only (``{ from, to }``, with units);
the command adds the design: Saltelli's extension of a scrambled Sobol' sequence of base
size N (``--samples``, a power of 2), N (D + 2) cases for D varied parameters (second-order
indices are not computed). That design is a study like any other: ``run_study`` runs it
on Dask (a closed-form study of direct metrics in this process), stores it under
``--out`` and resumes it; the indices are computed from its ``results.parquet`` (in the
study's order, which is the design's). A failed case, or a metric a case leaves undefined,
makes that metric's indices NaN (said, and counted).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import DEFAULT_SAMPLES
from .errors import StudyError
from .study import Study
from .study_file import parse_study_file, read_study_data

__all__ = ["DEFAULT_SAMPLES", "MAX_SAMPLES", "load_sensitivity_study", "sobol_indices"]

#: The largest base sample: 2^20 (some 5 million cases for 3 parameters).
MAX_SAMPLES = 2 ** 20
_RESAMPLES = 100  # bootstrap resamples of the confidence intervals (SALib's default)
_CONFIDENCE = 0.95


def load_sensitivity_study(path: str | Path, samples: int = DEFAULT_SAMPLES,
                           seed: int = 0) -> Study:
    """A study file read and checked as a sweep's, its ``[vary]`` ranges only, with the
    Saltelli design of base size ``samples`` as its ``[design]``.

    Raises
    ------
    StudyError
        one line naming the file and the key (or ``--samples``); nothing has run.
    """
    if isinstance(samples, bool) or not 2 <= samples <= MAX_SAMPLES \
            or samples & (samples - 1):
        # The allowed powers of 2 around it (the largest two, above the largest).
        below = min(2 ** max(1, int(math.log2(max(samples, 2)))), MAX_SAMPLES // 2)
        raise StudyError(f"--samples {samples}: give a power of 2 from 2 to {MAX_SAMPLES:,} "
                         f"(a Sobol' sequence is balanced only at 2^n), e.g. {below} or "
                         f"{2 * below}")
    if isinstance(seed, bool) or not 0 <= seed < 2 ** 32:
        raise StudyError(f"--seed {seed}: give a whole number from 0 to {2 ** 32 - 1}")
    path = Path(path)
    text, data = parse_study_file(path)
    if "design" in data:
        raise StudyError(f"{path}: [design]: has no meaning for crashfmu sensitivity, "
                         f"which draws Saltelli's design over [vary]'s ranges itself "
                         f"(--samples); remove it")
    fields = read_study_data(path, text, data, ranges_for="crashfmu sensitivity")
    for name, (low, high) in fields["vary"].items():
        if not low < high:
            raise StudyError(f"{path}: [vary] {name}: from = to = {low:g} cannot matter; "
                             f"put it in [fixed]")
    if len(fields["vary"]) < 2:
        raise StudyError(f"{path}: [vary]: names one parameter; Sobol indices share a "
                         f"metric's variance out among two or more")
    study = Study(**fields)
    design = {"kind": "saltelli", "base": samples, "seed": seed,
              "samples": samples * (len(study.vary) + 2)}
    return dataclasses.replace(study, design=design)


def sobol_indices(study: Study, results: Path) -> tuple[dict[str, dict[str, dict[str, float]]],
                                                        dict[str, int]]:
    """``indices[parameter][metric] = {S1, S1_conf, ST, ST_conf}`` from a finished
    Saltelli study's ``results``, and how many cases of each metric were not usable
    (failed, or NaN: then that metric's indices are NaN)."""
    from SALib.analyze import sobol

    from .store import read_results

    names = list(study.vary)
    problem = {"num_vars": len(names), "names": names,
               "bounds": [list(map(float, study.vary[n])) for n in names]}
    table = read_results(results, list(study.metrics))
    indices: dict[str, dict[str, dict[str, float]]] = {n: {} for n in names}
    unusable: dict[str, int] = {}
    for metric in study.metrics:
        values = table.column(metric).to_numpy(zero_copy_only=False).astype(float)
        bad = int(np.count_nonzero(~np.isfinite(values)))
        unusable[metric] = bad
        if bad or not np.ptp(values) > 0:
            found: dict[str, Any] = {k: np.full(len(names), np.nan)
                                     for k in ("S1", "S1_conf", "ST", "ST_conf")}
        else:
            found = sobol.analyze(problem, values, calc_second_order=False,
                                  num_resamples=_RESAMPLES, conf_level=_CONFIDENCE,
                                  # SALib takes a seed of 0 for none: + 1, so that
                                  # every seed gives the same intervals again
                                  seed=int(study.design["seed"]) + 1)
        for j, name in enumerate(names):
            indices[name][metric] = {k: float(found[k][j])
                                     for k in ("S1", "S1_conf", "ST", "ST_conf")}
    return indices, unusable
