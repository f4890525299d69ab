"""``crashfmu optimize``: the best point of a study's ``[vary]`` ranges for its objective,
within its constraints, found by scipy's differential evolution whose candidates are study
cases, evaluated on Dask (the sweep's workers, on the native fast path) and stored as they
come, so that an interrupted optimisation resumes.

Each generation's candidates are one batch of cases: the constraint function, which the
optimiser calls first with the whole generation (``vectorized``, ``updating="deferred"``),
evaluates them all at once on the cluster; the objective then reads the same cases from
the cache. A case is stored under ``--out`` in ``parts/`` as a sweep's chunk is (its id is
the hash of its parameter values). The optimiser is deterministic for its seed, so a
rerun asks for the same candidates: those stored are read, not run again, and the search
continues where it stopped.

A case the model refuses (a parameter out of its range, a step the FMU refuses) or that
leaves an objective or constrained metric undefined (NaN) is infeasible, never the best.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .execute import StudyCluster
from .optimize_file import Constraint, OptimizeStudy
from .store import (
    FOREIGN,
    VERIFIED_READ,
    Lock,
    check_out,
    chunk_table,
    foreign_part,
    part_files,
    remove_temporaries,
    results_schema,
    set_aside,
    store_part,
)
from .study import case_ids

__all__ = ["FAILED_VIOLATION", "OptimizeResult", "run_optimize"]

#: The constraint violation of a case that failed or left a metric undefined: far above any
#: scaled violation of a case that ran (each is relative to its bound), so that the
#: optimiser prefers any case that ran to one that did not.
FAILED_VIOLATION = 1e6
_CHUNK = 20  # cases per Dask task, as a sweep's


@dataclass
class OptimizeResult:
    """What an optimisation gave: the best case (None if no case was feasible), the
    evaluations in the order the optimiser asked for them, and the history."""

    out: Path
    best: dict[str, Any] | None
    evaluations: int
    computed: int
    stored: int
    failed: int
    generations: list[dict[str, Any]]
    parameters: dict[str, np.ndarray]   #: every evaluation's varied values, in order [SI]
    objective: np.ndarray               #: every evaluation's objective metric (NaN: failed)
    feasible: np.ndarray                #: whether each evaluation met every constraint
    message: str = ""
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0
    #: with two objectives: the Pareto front (see ``_front``), and every evaluation's
    #: second objective metric
    front: list[dict[str, Any]] = field(default_factory=list)
    second: np.ndarray = field(default_factory=lambda: np.zeros(0))


class _Evaluations:
    """Every case the optimiser asked for: computed on the cluster (or found stored),
    cached by id, its parts written under ``parts``."""

    def __init__(self, study: OptimizeStudy, parts: Path, cluster: StudyCluster,
                 warn: Callable[[str], None],
                 progress: Callable[[int, int, float], None] | None, started: float
                 ) -> None:
        self.study, self.parts, self.cluster, self.warn = study, parts, cluster, warn
        self.progress, self.started = progress, started
        self.metrics = list(study.metrics)
        self.schema = results_schema(study)
        self.cache: dict[int, tuple[np.ndarray, bool, str]] = {}
        self.order: list[int] = []        # ids in the order first asked for
        self._seen: set[int] = set()
        self.points: list[np.ndarray] = []
        self.computed = self.failed = 0
        self.failures: list[str] = []
        self.generations: list[dict[str, Any]] = []
        self.stored = self._read_stored()

    def _read_stored(self) -> int:
        """The cases stored by an earlier run of this optimisation, into the cache (each
        part read whole, every page checked; a damaged part set aside and computed
        again)."""
        import pyarrow.parquet as pq

        for f in part_files(self.parts):
            try:
                if f.is_symlink():
                    raise OSError("a symbolic link, not a part crashfmu wrote")
                table = pq.read_table(f, **VERIFIED_READ)
                why = foreign_part(self.study, self.schema, table.schema)
                if why is not None:
                    aside = set_aside(f, FOREIGN)
                    self.warn(f"{f}: {why}; set aside as {aside.name}, its cases are "
                              f"computed again")
                    continue
                ids = table.column("case_id").to_numpy()
                values = np.column_stack([table.column(m).to_numpy(zero_copy_only=False)
                                          for m in self.metrics])
                ok = [s == "ok" for s in table.column("status").to_pylist()]
                messages = table.column("message").to_pylist()
            except (OSError, ValueError, KeyError) as error:
                aside = set_aside(f)
                self.warn(f"{f} cannot be read ({str(error).splitlines()[0]}); set aside "
                          f"as {aside.name}, its cases are computed again")
                continue
            for i, cid in enumerate(ids):
                self.cache.setdefault(int(cid), (values[i], ok[i], messages[i]))
        return len(self.cache)

    def columns(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray],
                                              np.ndarray]:
        """The cases of candidates ``x`` (N parameters x S candidates): ids, columns,
        and why each cannot run."""
        varied = {name: np.ascontiguousarray(x[j], dtype=float)
                  for j, name in enumerate(self.study.vary)}
        columns, why = self.study.columns_of(varied, x.shape[1])
        return case_ids(columns), columns, why

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The metrics (S x metrics) and ok flags (S) of candidates ``x`` (N x S): the
        ones not in the cache computed on the cluster, one batch, each chunk stored."""
        x = np.atleast_2d(np.asarray(x, dtype=float).T).T  # (N,) -> (N, 1)
        if x.shape[1] == 0:  # no feasible candidate in a generation: nothing to run
            return np.zeros((0, len(self.metrics))), np.zeros(0, dtype=bool)
        ids, columns, why = self.columns(x)
        todo = [i for i, cid in enumerate(ids) if int(cid) not in self.cache]
        todo = list({int(ids[i]): i for i in reversed(todo)}.values())[::-1]  # once each
        if todo:
            index = np.array(todo)

            def chunks() -> Any:
                for start in range(0, index.size, _CHUNK):
                    at = index[start:start + _CHUNK]
                    yield ids[at], {k: v[at] for k, v in columns.items()}, why[at]

            self.cluster.run(chunks(), finished=self._finished, lost=lambda _ids: None)
        values = np.array([self.cache[int(cid)][0] for cid in ids])
        ok = np.array([self.cache[int(cid)][1] for cid in ids], dtype=bool)
        new = 0
        for i, cid in enumerate(ids):
            if int(cid) not in self._seen:
                self._seen.add(int(cid))
                self.order.append(int(cid))
                self.points.append(x[:, i].copy())
                new += 1
        if new:  # a generation (the objective's call asks for the same cases again)
            self._generation()
        return values, ok

    def _finished(self, ids: np.ndarray, columns: dict[str, np.ndarray],
                  result: Any) -> None:
        store_part(self.parts, chunk_table(self.study, self.schema, ids, columns, result))
        ok = np.asarray(result["ok"], dtype=bool)
        for i, cid in enumerate(ids):
            message = result["messages"].get(i, "")
            values = np.array([float(result[m][i]) for m in self.metrics])
            self.cache[int(cid)] = (values, bool(ok[i]), message)
            if not ok[i]:
                self.failed += 1
                if len(self.failures) < 5:
                    case = ", ".join(f"{k} = {float(v[i]):.6g}"
                                     for k, v in columns.items() if k in self.study.vary)
                    self.failures.append(f"{case}: {message}")
        self.computed += len(ids)
        if self.progress:
            self.progress(min(self.computed + self.stored, self.study.budget),
                          self.study.budget,
                          time.perf_counter() - self.started)

    def _generation(self) -> None:
        """The history after this batch: evaluations so far and the best feasible
        objective among them."""
        objective, feasible = self.scores()
        best = objective[feasible] if feasible.any() else np.array([])
        self.generations.append({
            "evaluations": len(self.order),
            "best": None if best.size == 0 else float(best.min() if self._minimize
                                                      else best.max())})

    @property
    def _minimize(self) -> bool:
        return self.study.objectives[0][1] == "minimize"

    def scores(self) -> tuple[np.ndarray, np.ndarray]:
        """The objective metric of every evaluation so far, and whether it is feasible."""
        at = self.metrics.index(self.study.objectives[0][0])
        objective = np.array([self.cache[c][0][at] for c in self.order])
        feasible = np.array([self.violations(self.cache[c][0], self.cache[c][1]).max() <= 0
                             for c in self.order], dtype=bool)
        return objective, feasible

    def violations(self, values: np.ndarray, ok: bool,
                   extra: tuple[Constraint, ...] = ()) -> np.ndarray:
        """Each constraint's violation (the study's, then ``extra``: a Pareto search's
        bound on its other objective), relative to its bound, and the case's own: 0 where
        it ran and its objectives are defined, ``FAILED_VIOLATION`` where not."""
        at = {m: i for i, m in enumerate(self.metrics)}
        out = []
        for c in (*self.study.constraints, *extra):
            value = float(values[at[c.metric]])
            violated = c.violation(value)
            scale = max(abs(b) for b in (c.low, c.high) if b is not None) or 1.0
            out.append(FAILED_VIOLATION if not math.isfinite(violated) or not ok
                       else violated / scale)
        defined = all(math.isfinite(float(values[at[m]])) for m, _ in self.study.objectives)
        out.append(0.0 if ok and defined else FAILED_VIOLATION)
        return np.array(out)

    def column(self, metric: str) -> np.ndarray:
        """A metric of every evaluation so far, in the order asked."""
        at = self.metrics.index(metric)
        return np.array([self.cache[c][0][at] for c in self.order])


def run_optimize(study: OptimizeStudy, out_dir: str | Path, *, workers: int | None = None,
                 scheduler: str | None = None,
                 progress: Callable[[int, int, float], None] | None = None,
                 warn: Callable[[str], None] | None = None) -> OptimizeResult:
    """Search ``study``'s ranges for its best case, evaluating candidates on Dask and
    storing them under ``out_dir`` (see the module's notes).

    Raises
    ------
    StudyError
        ``out_dir`` holds another study, or is in use: nothing was written.
    StudyRunError
        some cases could not run (a worker or the scheduler lost); what finished is
        stored, and a rerun resumes.
    """
    started = time.perf_counter()
    warn = warn or (lambda message: warnings.warn(message, stacklevel=3))
    out = Path(out_dir)
    check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    lock = Lock(out, study)
    try:
        from .runner import claim_out  # the sweep's: fingerprint, model, parts

        source, parts = claim_out(study, out, "evaluations")
        with StudyCluster(study, source, workers=workers, scheduler=scheduler) as cluster:
            evaluations = _Evaluations(study, parts, cluster, warn, progress, started)
            if len(study.objectives) == 1:
                message = _search(study, evaluations, 0, (), study.budget)
            else:
                message = _pareto_searches(study, evaluations)
        objective_values, feasible = evaluations.scores()
        best = _best(study, evaluations, objective_values, feasible)
        points = np.array(evaluations.points) if evaluations.points else \
            np.zeros((0, len(study.vary)))
        front = _front(study, evaluations, feasible) if len(study.objectives) > 1 else []
        return OptimizeResult(
            out=out, best=best, evaluations=len(evaluations.order),
            computed=evaluations.computed, stored=evaluations.stored,
            failed=sum(1 for c in evaluations.order if not evaluations.cache[c][1]),
            generations=evaluations.generations,
            parameters={n: points[:, j] for j, n in enumerate(study.vary)},
            objective=objective_values, feasible=feasible, message=message,
            failures=evaluations.failures, seconds=time.perf_counter() - started,
            front=front,
            second=(evaluations.column(study.objectives[1][0])
                    if len(study.objectives) > 1 else np.zeros(0)))
    finally:
        remove_temporaries(out)
        lock.release()


def _search(study: OptimizeStudy, evaluations: _Evaluations, which: int,
            extra: tuple[Constraint, ...], budget: int) -> str:
    """One differential evolution of objective ``which`` within the study's constraints
    and ``extra``, in at most about ``budget`` evaluations; scipy's message."""
    from scipy.optimize import NonlinearConstraint, differential_evolution

    metric, sense = study.objectives[which]
    sign = 1.0 if sense == "minimize" else -1.0
    at = evaluations.metrics.index(metric)

    def objective(x: np.ndarray) -> np.ndarray:
        values, _ok = evaluations.evaluate(x)
        return np.asarray(sign * values[:, at], dtype=float)

    def constraint(x: np.ndarray) -> np.ndarray:
        values, ok = evaluations.evaluate(x)
        return np.array([evaluations.violations(v, k, extra)
                         for v, k in zip(values, ok, strict=True)]).T

    width = len(study.constraints) + len(extra) + 1
    population = study.popsize * len(study.vary)
    found = differential_evolution(
        objective, study.bounds(), maxiter=max(budget // population - 1, 1),
        popsize=study.popsize, seed=study.seed, polish=False, tol=study.tol,
        updating="deferred", vectorized=True,
        constraints=NonlinearConstraint(constraint, -np.inf, np.zeros(width)),
        init="latinhypercube")
    return str(found.message)


def _pareto_searches(study: OptimizeStudy, evaluations: _Evaluations) -> str:
    """The epsilon-constraint method over two objectives: the best of each alone, then
    the first's best under ``front_points - 2`` bounds on the second, evenly between
    those two ends. Every search shares the cache: a case is evaluated once."""
    runs = study.front_points
    budget = study.budget // runs
    messages = [_search(study, evaluations, 0, (), budget),
                _search(study, evaluations, 1, (), budget)]
    second, sense = study.objectives[1]
    ends = []
    for which in (0, 1):
        objective = evaluations.column(study.objectives[which][0])
        _, feasible = evaluations.scores()
        if not feasible.any():
            return messages[-1]
        pick = np.where(feasible, objective if study.objectives[which][1] == "minimize"
                        else -objective, np.inf)
        ends.append(float(evaluations.column(second)[int(np.argmin(pick))]))
    for level in np.linspace(ends[0], ends[1], runs)[1:-1]:
        bound = (Constraint(second, None, float(level)) if sense == "minimize"
                 else Constraint(second, float(level), None))
        messages.append(_search(study, evaluations, 0, (bound,), budget))
    return messages[-1]


def _front(study: OptimizeStudy, evaluations: _Evaluations,
           feasible: np.ndarray) -> list[dict[str, Any]]:
    """The feasible evaluations no other feasible one beats in both objectives (ties
    kept once), sorted by the first objective: each with its varied parameters and
    every metric."""
    signs = [1.0 if sense == "minimize" else -1.0 for _, sense in study.objectives]
    scores = np.column_stack([sign * evaluations.column(m)
                              for sign, (m, _) in zip(signs, study.objectives, strict=True)])
    candidates = np.flatnonzero(feasible)
    front: list[int] = []
    for i in candidates.tolist():
        beaten = np.all(scores[candidates] <= scores[i], axis=1) & \
            np.any(scores[candidates] < scores[i], axis=1)
        if not beaten.any():
            front.append(i)
    front.sort(key=lambda i: (scores[i][0], scores[i][1]))
    unique: list[int] = []
    for i in front:
        if not unique or not np.array_equal(scores[unique[-1]], scores[i]):
            unique.append(i)
    return [{"parameters": {n: float(evaluations.points[i][j])
                            for j, n in enumerate(study.vary)},
             "metrics": {m: float(evaluations.cache[evaluations.order[i]][0][k])
                         for k, m in enumerate(evaluations.metrics)},
             "evaluation": i} for i in unique]


def _best(study: OptimizeStudy, evaluations: _Evaluations, objective: np.ndarray,
          feasible: np.ndarray) -> dict[str, Any] | None:
    """The best feasible evaluation: its case's parameters (varied, fixed and derived)
    and every metric of the study, SI; None if none was feasible."""
    if not feasible.any():
        return None
    score = np.where(feasible, objective if evaluations._minimize else -objective, np.inf)
    i = int(np.argmin(score))
    point = evaluations.points[i]
    columns, _why = study.columns_of({n: np.array([point[j]])
                                      for j, n in enumerate(study.vary)}, 1)
    values = evaluations.cache[evaluations.order[i]][0]
    return {"parameters": {n: float(v[0]) for n, v in columns.items()},
            "metrics": {m: float(values[k]) for k, m in enumerate(evaluations.metrics)},
            "evaluation": i}
