"""Running a study: chunks of cases on Dask workers (or in this process), results streamed
to Parquet as they come, a rerun resuming where an interrupted one stopped.

Results live under ``--out``:

- ``study.json``: the study's fingerprint, text and units, written (atomically) once the
  study is accepted; a changed study under the same folder is refused.
- ``parts/*.parquet``: one file per finished chunk, written beside and moved into place.
- ``results.parquet``: at the end, every case exactly once, in the study's order, with the
  unit of each column in the schema's metadata.
- ``.lock``: held (``flock``) while a run writes there; a second run is refused, naming
  the process that holds it.

A closed-form study of direct metrics run in this process skips the parts: it is
evaluated a chunk at a time and written straight to ``results.parquet``, once.

Memory is bounded by the chunk size, not by the study's: cases are laid out a chunk at a
time, at most a few chunks are in flight on the cluster, results go to Parquet as columns
(never Python rows), a rerun reads only the ids of what is stored, and the final merge
reads the parts a few at a time.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CrashfmuError
from . import MAX_CASES
from .evaluate import DIRECT_METRICS, Payload, evaluate_chunk, metric_units, release_payload
from .study import CLOSED_FORM, Study, StudyError, case_ids, results_bytes, too_many_cases

__all__ = [
    "MAX_CASES",
    "StudyResult",
    "StudyRunError",
    "check_out",
    "check_size",
    "estimated_bytes",
    "progress_bar",
    "read_results",
    "run_study",
    "silence_dask_logs",
    "units_of",
]

_DIRECT_CHUNK = 500_000   # cases per chunk of direct closed-form metrics
_CASE_CHUNK = 20          # cases per task of FMU, system and history runs
_MERGE_CHUNK = 200_000    # rows per row group of results.parquet when merging parts
#: How results are written: dictionary codes for the few strings only (tried on floats,
#: the encoder's attempt costs half the writing time), snappy compression, and a CRC of
#: every page, so that a damaged file is found when read, not taken for results.
_PARQUET: dict[str, Any] = {"compression": "snappy", "use_dictionary": ["status", "message"],
                            "write_page_checksum": True}
#: How results are read back: every page checked against its CRC.
VERIFIED_READ: dict[str, Any] = {"page_checksum_verification": True}
#: The names crashfmu writes under --out, and its temporaries: only these are ever
#: replaced, set aside or removed there (anything else in the folder is the user's).
_PART = re.compile(r"part-[0-9]+\.parquet")
_PART_TMP = re.compile(r"part-[0-9]+\.tmp")
_OWN_TMP = ("study.json.tmp", "results.parquet.tmp", "results.csv.tmp")
_OWN = (".lock", "study.json", "results.parquet", "results.csv", "parts", "fmus",
        "fmus-native", *_OWN_TMP)
_UNITS_KEY = b"crashfmu.units"
_STUDY_KEY = b"crashfmu.study"


class StudyRunError(CrashfmuError, RuntimeError):
    """Some chunks could not run (a file missing on a worker, a worker or the scheduler
    lost, a timeout): nothing of them is stored, and a rerun tries them again."""


@dataclass
class StudyResult:
    """What a run of a study gave: where its results are, how many cases, computed now or
    found stored, how many failed and the first messages."""

    path: Path
    cases: int
    computed: int
    skipped: int
    failed: int
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def table(self, columns: list[str] | None = None) -> Any:
        """The results (a pyarrow Table; only ``columns`` if given)."""
        return read_results(self.path, columns)


def read_results(path: str | Path, columns: list[str] | None = None) -> Any:
    """A study's ``results.parquet`` (only ``columns`` if given), each page checked
    against its CRC: a damaged file raises OSError, it is never read as numbers."""
    import pyarrow.parquet as pq

    return pq.read_table(path, columns=columns, **VERIFIED_READ)


def units_of(study: Study) -> dict[str, str]:
    """The unit of every column of a study's results ("1": dimensionless)."""
    metrics = metric_units(study.model)
    return {"case_id": "", **study.units(), **{m: metrics[m] for m in study.metrics},
            "status": "", "message": "", "seconds": "s"}


def estimated_bytes(study: Study) -> int:
    """The size of a study's results before compression: 8 bytes a number, and the
    status and message as dictionary codes."""
    return results_bytes(study.size, len(study.cases_columns()), len(study.metrics))


def check_size(study: Study, max_cases: int = MAX_CASES) -> None:
    """Refuse a study larger than ``max_cases``, with its count and output size."""
    if study.size > max_cases:
        raise StudyError(f"{study.path}: "
                         f"{too_many_cases(study.size, estimated_bytes(study), max_cases)}")


def _schema(study: Study) -> Any:
    import pyarrow as pa

    units = units_of(study)
    fields = [pa.field("case_id", pa.uint64())]
    fields += [pa.field(n, pa.float64(), metadata={"unit": units[n]})
               for n in (*study.cases_columns(), *study.metrics)]
    fields += [pa.field("status", pa.string()), pa.field("message", pa.string()),
               pa.field("seconds", pa.float64(), metadata={"unit": "s"})]
    return pa.schema(fields, metadata={_UNITS_KEY: json.dumps(units).encode(),
                                       _STUDY_KEY: study.fingerprint().encode()})


def _table(study: Study, schema: Any, ids: np.ndarray, columns: dict[str, np.ndarray],
           result: dict[str, Any]) -> Any:
    """A chunk's results as a table of ``schema``, built from columns: no Python rows."""
    import pyarrow as pa

    size = len(ids)
    data = [pa.array(ids, type=pa.uint64())]
    data += [pa.array(np.asarray(columns[n], dtype=float)) for n in study.cases_columns()]
    data += [pa.array(np.asarray(result[m], dtype=float)) for m in study.metrics]
    ok = np.asarray(result["ok"], dtype=bool)
    # Few distinct strings: built from codes into a dictionary, then plain strings.
    data.append(pa.DictionaryArray.from_arrays(
        pa.array((~ok).astype(np.int32)), pa.array(["ok", "failed"])).cast(pa.string()))
    words = ["", *sorted(set(result["messages"].values()))]
    code = {w: i for i, w in enumerate(words)}
    codes = np.zeros(size, dtype=np.int32)
    for i, text in result["messages"].items():
        codes[i] = code[text]
    data.append(pa.DictionaryArray.from_arrays(pa.array(codes),
                                               pa.array(words)).cast(pa.string()))
    data.append(pa.array(np.asarray(result["seconds"], dtype=float)))
    return pa.Table.from_arrays(data, schema=schema)


class _Lock:
    """``out/.lock``, held with flock while a run writes under ``out``: the kernel lets
    it go when the process ends, however it ends, so a killed run never leaves it held."""

    def __init__(self, out: Path, study: Study) -> None:
        import fcntl

        self.path = out / ".lock"
        # O_NOFOLLOW: a link planted as .lock would have the truncation below reach the
        # file it points to, outside --out.
        try:
            flags = os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW
            descriptor = os.open(self.path, flags, 0o644)
        except OSError as error:
            raise StudyError(f"{self.path}: cannot be opened as the lock of {out} "
                             f"({error.strerror}); remove it") from None
        self.file = os.fdopen(descriptor, "a+")
        try:
            fcntl.flock(self.file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.file.seek(0)
            holder = self.file.read().strip() or "another process"
            self.file.close()
            raise StudyError(f"{out}: in use by {holder}; wait for it to finish, or give "
                             f"another --out") from None
        self.file.truncate(0)
        self.file.write(f"pid {os.getpid()} on {socket.gethostname()} since "
                        f"{time.strftime('%Y-%m-%d %H:%M:%S')} ({study.path})\n")
        self.file.flush()

    def release(self) -> None:
        import fcntl

        with contextlib.suppress(OSError):
            self.file.truncate(0)
            fcntl.flock(self.file, fcntl.LOCK_UN)
        self.file.close()


def _fresh(tmp: Path) -> Path:
    """``tmp`` with nothing at its name: a link planted there is removed, not written
    through (it could point outside --out)."""
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    return tmp


def _write_atomically(path: Path, text: str) -> None:
    tmp = _fresh(path.with_name(path.name + ".tmp"))
    with open(tmp, "x") as file:  # "x": made here, never an existing file or link
        file.write(text)
    tmp.replace(path)


def check_out(out: Path) -> None:
    """Refuse an ``--out`` crashfmu must not write into: a folder of other files (no
    study of crashfmu's in it), or one where a name crashfmu writes is a link (writing
    there would reach outside the folder)."""
    if not out.is_dir():
        return
    try:
        names = {entry.name: entry for entry in os.scandir(out)}
    except OSError as error:
        raise StudyError(f"{out}: cannot be listed ({error.strerror})") from None
    for name in _OWN:
        if name in names and names[name].is_symlink():
            raise StudyError(f"{out / name}: is a symbolic link; crashfmu writes only inside "
                             f"--out (remove the link, or give another --out)")
    others = sorted(set(names) - {".lock"})
    if others and "study.json" not in names:
        shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
        raise StudyError(f"{out}: holds files that are no study of crashfmu's ({shown}) and "
                         f"no study.json; give --out a new or empty folder, or the folder "
                         f"of an earlier run of this study")


def _recorded_fingerprint(stamp: Path) -> str | None:
    try:
        return str(json.loads(stamp.read_text())["fingerprint"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        raise StudyError(f"{stamp}: cannot be read as a study's record; remove the folder "
                         f"{stamp.parent} to start again") from None


def _complete(study: Study, out: Path) -> bool:
    """True when ``out`` holds this study's finished results (read only: a complete study
    is readable from a read-only disk)."""
    import pyarrow.parquet as pq

    path = out / "results.parquet"
    try:
        if _recorded_fingerprint(out / "study.json") != study.fingerprint():
            return False
        meta = pq.read_metadata(path)
    except (OSError, StudyError, ValueError):
        return False
    recorded = (meta.metadata or {}).get(_STUDY_KEY)
    return recorded == study.fingerprint().encode() and meta.num_rows == study.size


def _source(study: Study, out: Path) -> Payload | str:
    """The FMU or .ssp the study runs (built into ``out/fmus`` when missing or stale), as
    its bytes for the workers."""
    if study.model == CLOSED_FORM:
        return ""
    from ..project import ensure_fmus

    if study.backend == "native":
        built = ensure_fmus(out / "fmus-native", backend="c")
    else:
        built = ensure_fmus(out / "fmus")
    return Payload.of(built[Path(study.model).name if study.is_system else "CrashPulse"])


def _stored_ids(parts: Path, warn: Callable[[str], None]) -> tuple[list[Path], np.ndarray]:
    """The parts and the ids they hold (each part read whole, every page checked against
    its CRC); a part that cannot be read, or fails a check, is set aside (``*.corrupt``),
    said, and its cases computed again."""
    import pyarrow.parquet as pq

    files, ids = [], []
    for f in _parts(parts):
        try:
            if f.is_symlink():  # not a part this study wrote: its target is not read
                raise OSError("a symbolic link, not a part crashfmu wrote")
            # Read whole, so that every page is checked against its CRC: a flipped byte
            # anywhere (a metric's page too) sets the part aside.
            ids.append(pq.read_table(f, **VERIFIED_READ).column("case_id").to_numpy())
        except (OSError, ValueError, KeyError) as error:  # ArrowInvalid is a ValueError
            aside = f.with_suffix(".corrupt")
            f.replace(aside)
            warn(f"{f} cannot be read ({str(error).splitlines()[0]}); set aside as "
                 f"{aside.name}, its cases are computed again")
            continue
        files.append(f)
    return files, (np.concatenate(ids) if ids else np.zeros(0, dtype=np.uint64))


def _parts(parts: Path) -> list[Path]:
    """The parts under ``parts``, by the names crashfmu gives them, in order."""
    return sorted(f for f in parts.glob("part-*.parquet") if _PART.fullmatch(f.name))


def _remove_tmp(out: Path) -> None:
    """The temporaries a killed run left, by crashfmu's own names only."""
    own = [out / name for name in _OWN_TMP]
    own += [f for f in (out / "parts").glob("part-*.tmp") if _PART_TMP.fullmatch(f.name)]
    for tmp in own:
        with contextlib.suppress(OSError):
            tmp.unlink()


def _pending(study: Study, done: np.ndarray, size: int
             ) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]]:
    """The cases not stored yet, in study order, ``size`` at a time: (ids, columns, why)."""
    done = np.sort(done)
    for _, chunk, reasons in study.chunks(size):
        ids = case_ids(chunk)
        if done.size:
            at = np.minimum(np.searchsorted(done, ids), done.size - 1)
            todo = np.flatnonzero(done[at] != ids)
            if todo.size == 0:
                continue
            if todo.size < ids.size:
                yield ids[todo], {k: v[todo] for k, v in chunk.items()}, reasons[todo]
                continue
        yield ids, chunk, reasons


def _summary(failed: int, failures: list[str], result: dict[str, Any],
             ids: np.ndarray, columns: dict[str, np.ndarray]) -> int:
    """Count a chunk's failed cases; keep the first few messages, with the case."""
    bad = np.flatnonzero(~np.asarray(result["ok"], dtype=bool))
    for i in bad[:max(0, 5 - len(failures))]:
        case = ", ".join(f"{k} = {float(v[i]):.6g}" for k, v in columns.items())
        failures.append(f"{case}: {result['messages'][int(i)]}")
    return failed + int(bad.size)


def run_study(study: Study, out_dir: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, batch_size: int | None = None,
              progress: Callable[[int, int, float], None] | None = None,
              max_cases: int = MAX_CASES,
              announce: Callable[[int, int], None] | None = None,
              warn: Callable[[str], None] | None = None) -> StudyResult:
    """Run ``study`` and store its results under ``out_dir``.

    Closed-form studies of direct metrics run in this process unless ``scheduler`` is
    given; the others on a Dask cluster: a LocalCluster of ``workers`` processes, or the
    one at ``scheduler``. ``announce(cases, stored)`` is called before anything is
    computed, ``warn(message)`` for what the user should know (a part set aside).

    Raises
    ------
    StudyError
        the study is refused (too large, another study under ``out_dir``, ``out_dir``
        in use): nothing was written.
    StudyRunError
        some chunks could not run; what finished is stored, and a rerun resumes.
    """
    started = time.perf_counter()
    warn = warn or (lambda message: print(f"warning: {message}", file=sys.stderr))
    check_size(study, max_cases)
    out = Path(out_dir)
    path = out / "results.parquet"
    check_out(out)
    damaged = ""
    if _complete(study, out):  # nothing to do, nothing written
        try:
            failed, failures = _count_failures(path)
        except (OSError, ValueError) as error:  # a page fails its CRC: written again
            damaged = str(error).splitlines()[0] if str(error) else type(error).__name__
        else:
            if announce:
                announce(study.size, study.size)
            return StudyResult(path, study.size, 0, study.size, failed, failures,
                               time.perf_counter() - started)
    out.mkdir(parents=True, exist_ok=True)
    lock = _Lock(out, study)
    try:
        if damaged:  # set aside under the lock: no other run is writing here
            aside = path.with_suffix(".corrupt")
            path.replace(aside)
            warn(f"{path} cannot be read ({damaged}); set aside as {aside.name}, the "
                 f"results are written again")
        stamp = out / "study.json"
        recorded = _recorded_fingerprint(stamp)
        if recorded is not None and recorded != study.fingerprint():
            raise StudyError(f"{out} holds the results of another study (its study file "
                             f"has changed); give a new --out, or remove {out} to start "
                             f"again")
        if recorded is None:  # accepted: recorded, in one step, before anything is built
            # (a run killed while it builds the FMUs leaves a folder that says whose it is)
            _write_atomically(stamp, json.dumps(
                {"fingerprint": study.fingerprint(), "study": study.text,
                 "units": units_of(study)}, indent=2) + "\n")
        source = _source(study, out)
        parts = out / "parts"
        parts.mkdir(exist_ok=True)
        _remove_tmp(out)  # left by a killed run: we hold the lock, nobody writes them
        files, done = _stored_ids(parts, warn)
        stored = int(np.unique(done).size)
        if announce:
            announce(study.size, stored)
        direct = study.model == CLOSED_FORM and all(m in DIRECT_METRICS
                                                    for m in study.metrics)
        try:
            if direct and scheduler is None and not files:
                return _direct(study, path, batch_size or _DIRECT_CHUNK, progress, started)
            computed, failed, failures = _run_parts(
                study, parts, source, done, stored, workers=workers, scheduler=scheduler,
                size=batch_size or (_DIRECT_CHUNK if direct else _CASE_CHUNK),
                progress=progress, started=started)
            failed, failures = _merge(study, parts, path, failed, failures)
        finally:
            _remove_tmp(out)
        return StudyResult(path, study.size, computed, study.size - computed, failed,
                           failures, time.perf_counter() - started)
    finally:
        lock.release()


def _direct(study: Study, path: Path, size: int,
            progress: Callable[[int, int, float], None] | None,
            started: float) -> StudyResult:
    """A closed-form study of direct metrics, here, written to ``results.parquet`` once."""
    import pyarrow.parquet as pq

    from .evaluate import evaluate_columns

    schema = _schema(study)
    tmp = _fresh(path.with_name(path.name + ".tmp"))
    failed, failures = 0, list[str]()
    with pq.ParquetWriter(tmp, schema, **_PARQUET) as writer:
        for start, columns, why in study.chunks(size):
            ids = case_ids(columns)
            result = evaluate_columns(columns, why, list(study.metrics))
            writer.write_table(_table(study, schema, ids, columns, result))
            failed = _summary(failed, failures, result, ids, columns)
            if progress:
                progress(start + len(ids), study.size, time.perf_counter() - started)
    tmp.replace(path)
    return StudyResult(path, study.size, study.size, 0, failed, failures,
                       time.perf_counter() - started)


def _store(parts: Path, table: Any) -> None:
    """One finished chunk as a Parquet part, written beside and moved into place, so that
    a killed run leaves no half file."""
    import pyarrow.parquet as pq

    part = parts / f"part-{time.time_ns()}.parquet"
    tmp = part.with_suffix(".tmp")
    pq.write_table(table, tmp, **_PARQUET)
    tmp.replace(part)


def _run_parts(study: Study, parts: Path, source: Payload | str, done: np.ndarray,
               stored: int, *, workers: int | None, scheduler: str | None, size: int,
               progress: Callable[[int, int, float], None] | None,
               started: float) -> tuple[int, int, list[str]]:
    """Compute every case not stored, a part per chunk; (cases computed, of them failed,
    first failure messages). Raises StudyRunError after the rest, if some chunks could not
    run."""
    schema = _schema(study)
    pending = _pending(study, done, size)
    total = study.size - stored
    computed = failed = 0
    failures: list[str] = []
    lost: list[str] = []
    lost_cases = 0
    metrics = list(study.metrics)

    def finished(ids: np.ndarray, columns: dict[str, np.ndarray], result: Any) -> None:
        nonlocal computed, failed
        _store(parts, _table(study, schema, ids, columns, result))
        computed += len(ids)
        failed = _summary(failed, failures, result, ids, columns)
        if progress:
            progress(computed + lost_cases, total, time.perf_counter() - started)

    direct = all(m in DIRECT_METRICS for m in metrics)
    if scheduler is None and study.model == CLOSED_FORM and (direct or workers == 1):
        # No cluster needed: vectorised, or histories on the one core asked for, here.
        for ids, columns, why in pending:
            finished(ids, columns, evaluate_chunk(study.model, source, columns, why,
                                                  metrics, study.step, study.stop))
        return computed, failed, failures

    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    restore = silence_dask_logs()
    own = None
    try:
        if scheduler is None:
            # Processes, one thread each: pythonfmu instances share one GIL per process.
            # The dashboard on a free port, so that two clusters never collide over it.
            own = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                               threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.CRITICAL)
        client = Client(scheduler if scheduler else own, timeout="20s")
    except (OSError, TimeoutError) as error:
        restore()
        if own is not None:
            own.close()
        raise StudyRunError(f"cannot reach the Dask scheduler at {scheduler}: "
                        f"{str(error).splitlines()[0]}") from None
    try:
        # The file goes to every worker once, as bytes: no worker reads the client's disk.
        shared = client.scatter(source, broadcast=True) if source else source
        in_flight = 2 * max(len(client.scheduler_info().get("workers", {})), 1) + 2
        index: dict[Any, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
        queue = as_completed()

        def submit() -> bool:
            task = next(pending, None)
            if task is None:
                return False
            ids, columns, why = task
            future = client.submit(evaluate_chunk, study.model, shared, columns, why,
                                   metrics, study.step, study.stop, pure=False, retries=2)
            index[future.key] = (ids, columns)
            queue.add(future)
            return True

        while len(index) < in_flight and submit():
            pass
        for future in queue:
            ids, columns = index.pop(future.key)
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - a run failure: said, not stored
                lost_cases += len(ids)
                if len(lost) < 3:
                    lost.append(f"{type(error).__name__}: {str(error).splitlines()[0]}"
                                if str(error) else type(error).__name__)
            else:
                finished(ids, columns, result)
            submit()
        if isinstance(source, Payload):
            # Every chunk is done: each worker closes what it made from the file and
            # removes its copy (the workers of a cluster of its own live on after us).
            with contextlib.suppress(Exception):
                client.run(release_payload, source.digest)
    except (OSError, TimeoutError) as error:  # the scheduler went away mid-study
        raise StudyRunError(f"the Dask scheduler was lost ({type(error).__name__}: "
                        f"{str(error).splitlines()[0] if str(error) else ''}); "
                        f"{computed} cases were stored: run again with the same --out "
                        f"to finish") from None
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if own is not None:
            with contextlib.suppress(Exception):
                own.close()
        restore()
    if lost:
        raise StudyRunError(f"{lost_cases} cases could not run, and are not stored (run again "
                        f"with the same --out to retry them): {'; '.join(lost)}")
    return computed, failed, failures


def silence_dask_logs() -> Callable[[], None]:
    """Hush dask.distributed's log (each lost connection with its traceback: what went
    wrong is said once, in StudyRunError's line); returns what puts it back.

    Its handlers are hushed, not its loggers: dask sets a level on each of its loggers
    (``distributed.client``: warning), so the parent's level would not reach them.
    """
    import logging

    handlers = [h for name in ("distributed", "distributed.client", "tornado")
                for h in logging.getLogger(name).handlers]
    levels = [h.level for h in handlers]
    for h in handlers:
        h.setLevel(logging.CRITICAL + 1)

    def restore() -> None:
        for h, level in zip(handlers, levels, strict=True):
            h.setLevel(level)
    return restore


def _merge(study: Study, parts: Path, path: Path, failed: int,
           failures: list[str]) -> tuple[int, list[str]]:
    """``results.parquet`` from the parts: every case once (a chunk retried after a lost
    worker may be stored twice; the first copy stands), in study order, a row group at a
    time, reading a few parts at a time. Counts the failed cases over the whole study."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = _parts(parts)

    def verified(f: Path, **options: Any) -> Any:
        try:
            return pq.read_table(f, **options, **VERIFIED_READ)
        except (OSError, ValueError) as error:  # damaged since this run read it
            raise StudyRunError(f"{f} cannot be read ({str(error).splitlines()[0]}); run "
                                f"again with the same --out: it is set aside and its "
                                f"cases computed again") from None

    ids, where_file, where_row = [], [], []
    for n, f in enumerate(files):
        found = verified(f, columns=["case_id"]).column(0).to_numpy()
        ids.append(found)
        where_file.append(np.full(found.size, n, dtype=np.int32))
        where_row.append(np.arange(found.size, dtype=np.int64))
    all_ids = np.concatenate(ids) if ids else np.zeros(0, dtype=np.uint64)
    unique, first = np.unique(all_ids, return_index=True)
    in_file = np.concatenate(where_file)[first] if ids else np.zeros(0, dtype=np.int32)
    in_row = np.concatenate(where_row)[first] if ids else np.zeros(0, dtype=np.int64)
    del all_ids, ids, where_file, where_row
    schema = _schema(study)
    cache: OrderedDict[int, Any] = OrderedDict()

    def part(n: int) -> Any:
        if n not in cache:
            cache[n] = verified(files[n], schema=schema)
            while len(cache) > 8:
                cache.popitem(last=False)
        cache.move_to_end(n)
        return cache[n]

    failed, failures = 0, list[str]()
    tmp = _fresh(path.with_name(path.name + ".tmp"))
    with pq.ParquetWriter(tmp, schema, **_PARQUET) as writer:
        for _, columns, _ in study.chunks(_MERGE_CHUNK):
            wanted = case_ids(columns)
            at = np.minimum(np.searchsorted(unique, wanted), max(unique.size - 1, 0))
            if unique.size == 0 or np.any(unique[at] != wanted):
                missing = int(np.sum(unique[at] != wanted)) if unique.size else wanted.size
                raise StudyRunError(f"{missing} cases are not stored under {parts}; run again "
                                f"with the same --out to compute them")
            pieces, order = [], []
            for n in np.unique(in_file[at]):
                mine = np.flatnonzero(in_file[at] == n)
                pieces.append(part(int(n)).take(pa.array(in_row[at][mine])))
                order.append(mine)
            chunk = pa.concat_tables(pieces).take(pa.array(np.argsort(np.concatenate(order))))
            writer.write_table(chunk)
            status = chunk.column("status").to_numpy(zero_copy_only=False)
            bad = np.flatnonzero(status != "ok")
            failed += int(bad.size)
            for i in bad[:max(0, 5 - len(failures))]:
                values = ", ".join(f"{k} = {float(v[i]):.6g}" for k, v in columns.items())
                failures.append(f"{values}: {chunk.column('message')[int(i)].as_py()}")
    tmp.replace(path)
    return failed, failures


def _count_failures(path: Path) -> tuple[int, list[str]]:
    """The failed cases of stored results, read a row group at a time: every column, so
    that each page is checked against its CRC (OSError if one fails)."""
    import pyarrow.parquet as pq

    failed, failures = 0, list[str]()
    source = pq.ParquetFile(path, read_dictionary=["status"],  # codes: no string per row
                            **VERIFIED_READ)
    for batch in source.iter_batches():
        status = batch.column("status")
        codes = status.indices.to_numpy(zero_copy_only=False)
        ok_code = status.dictionary.index("ok").as_py()
        bad = np.flatnonzero(codes != ok_code)
        failed += int(bad.size)
        for i in bad[:max(0, 5 - len(failures))]:
            failures.append(str(batch.column("message")[int(i)].as_py()))
    return failed, failures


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
