"""Running a study on Dask: batches of cases on worker processes, results stored as they
come, a rerun resuming where an interrupted one stopped.

Results live under ``--out``: ``study.json`` (the study's fingerprint: a changed study under
the same folder is refused), ``parts/*.parquet`` (one file per finished batch, written
atomically), and at the end ``results.parquet``, every case exactly once. A rerun reads the
parts, skips every case already stored, and computes the rest.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .evaluate import DIRECT_METRICS, evaluate_batch, evaluate_columns, metric_units
from .study import Study, case_ids

__all__ = ["StudyResult", "run_study"]


class StudyResult:
    """A finished study: its table (a pyarrow Table), where it is stored, what this run
    did (cases computed now, cases found stored)."""

    def __init__(self, table: Any, path: Path, computed: int, skipped: int,
                 seconds: float) -> None:
        self.table, self.path = table, path
        self.computed, self.skipped, self.seconds = computed, skipped, seconds


def _source(study: Study, out: Path) -> str:
    """The FMU or .ssp the study runs, built into ``out/fmus`` when missing or stale."""
    if study.model == "closed-form":
        return ""
    from ..project import ensure_fmus

    if study.backend == "native":
        built = ensure_fmus(out / "fmus-native", backend="c")
    else:
        built = ensure_fmus(out / "fmus")
    if study.is_system:
        name = Path(study.model).name
        if name not in built:
            systems = ", ".join(k for k in built if k.endswith(".ssp"))
            raise ValueError(f"{study.path}: model = {study.model!r} is not one of the "
                             f"project's systems ({systems})")
        return str(built[name])
    return str(built["CrashPulse"])


def _stored(parts: Path) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(parts.glob("*.parquet"))
    if not files:
        return None
    return pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")


def run_study(study: Study, out_dir: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, batch_size: int | None = None,
              progress: Callable[[int, int, float], None] | None = None) -> StudyResult:
    """Run ``study`` on a Dask cluster (a LocalCluster of ``workers`` processes, or the
    one at ``scheduler``) and store the results under ``out_dir``."""
    import pyarrow.parquet as pq
    from dask.distributed import Client, LocalCluster, as_completed

    started = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    units = metric_units(study.model)
    unknown = [m for m in study.metrics if m not in units]
    if unknown:
        raise ValueError(f"{study.path}: metrics {unknown} are not known for {study.model}; "
                         f"known: {', '.join(units)}")
    stamp = out / "study.json"
    fingerprint = study.fingerprint()
    if stamp.is_file():
        recorded = json.loads(stamp.read_text()).get("fingerprint")
        if recorded != fingerprint:
            raise ValueError(f"{out} holds the results of another study (its study file has "
                             f"changed); give a new --out, or remove {out} to start again")
    else:
        stamp.write_text(json.dumps({"fingerprint": fingerprint, "study": study.text,
                                     "units": units}, indent=2) + "\n")
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    columns, why = study.columns()
    all_ids = case_ids(columns)
    stored = _stored(parts)
    done = (np.zeros(0, dtype=np.uint64) if stored is None
            else stored.column("case_id").to_numpy())
    todo = np.flatnonzero(~np.isin(all_ids, done))
    source = _source(study, out)
    columnar = study.model == "closed-form" and all(m in DIRECT_METRICS for m in study.metrics)
    if todo.size and columnar and scheduler is None:
        # Direct closed-form quantities cost less than starting a cluster: evaluated here,
        # on one core, a chunk at a time (--scheduler still sends them to a cluster).
        size = batch_size or 200_000
        finished = 0
        for i, start in enumerate(range(0, todo.size, size)):
            chunk = todo[start:start + size]
            result = evaluate_columns({k: v[chunk] for k, v in columns.items()}, why[chunk],
                                      list(study.metrics))
            _store(parts, i, _columns_table(study, columns, all_ids, chunk, result))
            finished += len(chunk)
            if progress:
                progress(finished, int(todo.size), time.perf_counter() - started)
    elif todo.size:
        from dask.distributed import Client, LocalCluster, as_completed

        own = None
        if scheduler is None:
            # Processes, one thread each: pythonfmu instances share one GIL per process.
            # The dashboard on a free port, so that two clusters on one machine never
            # collide over the default one.
            own = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                               threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(scheduler if scheduler else own)
        try:
            futures: list[Any]
            if columnar:
                # Whole chunks evaluated at once: no case is a task, or even a Python object.
                size = batch_size or 200_000
                chunks = [todo[i:i + size] for i in range(0, todo.size, size)]
                futures = [client.submit(evaluate_columns,
                                         {k: v[chunk] for k, v in columns.items()},
                                         why[chunk], list(study.metrics), pure=False,
                                         retries=2) for chunk in chunks]
            else:
                cases = study.cases()
                size = batch_size or 20
                chunks = [todo[i:i + size] for i in range(0, todo.size, size)]
                futures = [client.submit(evaluate_batch, study.model, source,
                                         [(str(all_ids[j]), cases[j]) for j in chunk],
                                         list(study.metrics), study.step, study.stop,
                                         pure=False, retries=2) for chunk in chunks]
            index = {f.key: chunk for f, chunk in zip(futures, chunks, strict=True)}
            finished = 0
            for i, future in enumerate(as_completed(futures)):
                result = future.result()
                chunk = index[future.key]
                table = (_columns_table(study, columns, all_ids, chunk, result) if columnar
                         else _rows_table(study, result, all_ids[chunk]))
                _store(parts, i, table)
                finished += len(chunk)
                if progress:
                    progress(finished, int(todo.size), time.perf_counter() - started)
        finally:
            client.close()
            if own is not None:
                own.close()
    table = _stored(parts)
    # Every case exactly once, in the study's order: a batch retried after a lost worker
    # may have been stored twice; the first copy stands.
    ids = table.column("case_id").to_numpy()
    if not (ids.size == all_ids.size and np.array_equal(ids, all_ids)):  # else: as it is
        unique, first = np.unique(ids, return_index=True)
        order = np.argsort(all_ids)
        place = np.minimum(np.searchsorted(all_ids[order], unique), len(order) - 1)
        known = all_ids[order][place] == unique
        table = table.take(first[known][np.argsort(order[place[known]])])
    path = out / "results.parquet"
    pq.write_table(table, path.with_suffix(".tmp"))
    path.with_suffix(".tmp").replace(path)
    computed, skipped = int(todo.size), len(all_ids) - int(todo.size)
    return StudyResult(table, path, computed, skipped, time.perf_counter() - started)


def _store(parts: Path, index: int, table: Any) -> None:
    """One finished batch as a Parquet part, written beside and moved into place, so that
    a killed run leaves no half file."""
    import pyarrow.parquet as pq

    part = parts / f"part-{time.time_ns()}-{index}.parquet"
    pq.write_table(table, part.with_suffix(".tmp"))
    part.with_suffix(".tmp").replace(part)


def _rows_table(study: Study, rows: list[dict[str, Any]], ids: np.ndarray) -> Any:
    import pyarrow as pa

    # Every column in every part: a failed case has no metrics, and pyarrow takes a
    # table's columns from its first row. The rows keep the batch's order.
    names = [*study.cases_columns(), *study.metrics, "status", "message", "seconds"]
    table = pa.Table.from_pylist([{c: r.get(c) for c in names} for r in rows])
    return table.add_column(0, "case_id", pa.array(ids.astype(np.uint64)))


def _columns_table(study: Study, columns: dict[str, np.ndarray], ids: np.ndarray,
                   chunk: np.ndarray, result: dict[str, Any]) -> Any:
    import pyarrow as pa

    data: dict[str, Any] = {"case_id": pa.array(ids[chunk])}
    data.update({name: pa.array(columns[name][chunk]) for name in study.cases_columns()})
    data.update({m: pa.array(result[m]) for m in study.metrics})
    # Few distinct strings: built from codes into a dictionary, then plain strings.
    ok = result["ok"]
    data["status"] = pa.DictionaryArray.from_arrays(
        pa.array((~ok).astype(np.int32)), pa.array(["ok", "failed"])).cast(pa.string())
    words = ["", *sorted(set(result["messages"].values()))]
    codes = np.zeros(len(chunk), dtype=np.int32)
    for i, text in result["messages"].items():
        codes[i] = words.index(text)
    data["message"] = pa.DictionaryArray.from_arrays(pa.array(codes),
                                                     pa.array(words)).cast(pa.string())
    data["seconds"] = pa.array(np.full(len(chunk), np.nan))
    return pa.table(data)


def progress_bar(enabled: bool) -> Callable[[int, int, float], None] | None:
    """A tqdm progress bar on stderr (cases done, rate, time left), or None."""
    if not enabled:
        return None
    from tqdm import tqdm

    bar: dict[str, Any] = {}

    def update(done: int, total: int, _elapsed: float) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=total, unit="case", file=sys.stderr)
        bar["bar"].update(done - bar["bar"].n)
        if done >= total:
            bar["bar"].close()
    return update



