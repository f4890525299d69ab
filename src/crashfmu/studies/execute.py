"""Where a study's chunks run: in this process, on a local Dask cluster of its own, or on
the one at a scheduler's address; the model goes to every worker once, as bytes, and each
worker releases its copy at the end.

At most a few chunks are in flight on the cluster (twice the workers, and two), so memory
is bounded by the chunk size, not by the study's. Nothing here reads or writes the store:
each finished chunk is handed to the caller, which stores it before the next is taken.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ..errors import require_extra
from .errors import StudyRunError
from .evaluate import CLOSED_FORM, DIRECT_METRICS, Payload, evaluate_chunk, release_payload
from .study import Study

__all__ = ["Chunk", "StudyCluster", "run_chunks", "runs_here", "silence_dask_logs"]

# Studies run on Dask (the studies extra): a library call without it stops here.
require_extra("studies", "crashfmu.studies (running a study)", ("dask", "distributed"))

#: A chunk of cases: their ids, their parameter columns, and why each cannot run ("").
Chunk = tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]


def runs_here(study: Study, workers: int | None, scheduler: str | None) -> bool:
    """Whether a study's chunks run in this process, without a cluster: a closed-form
    study of direct metrics, or of histories on the one worker asked for."""
    direct = all(m in DIRECT_METRICS for m in study.metrics)
    return scheduler is None and study.model == CLOSED_FORM and (direct or workers == 1)


def run_chunks(study: Study, source: Payload | tuple[Payload, ...] | str,
               chunks: Iterator[Chunk], *,
               workers: int | None, scheduler: str | None,
               finished: Callable[[np.ndarray, dict[str, np.ndarray], Any], None],
               lost: Callable[[np.ndarray], None]) -> None:
    """Evaluate every chunk of ``chunks``: ``finished(ids, columns, result)`` for each that
    ran, ``lost(ids)`` for each that could not (a worker or a file lost).

    A closed-form study of direct metrics, or of histories on one worker, runs here when
    no ``scheduler`` is given; the others on Dask: a LocalCluster of ``workers`` processes
    (default: one per core), or the cluster at ``scheduler``.

    Raises
    ------
    StudyRunError
        the scheduler cannot be reached or was lost; or, after every other chunk, some
        chunks could not run.
    """
    with StudyCluster(study, source, workers=workers, scheduler=scheduler) as cluster:
        cluster.run(chunks, finished=finished, lost=lost)


class StudyCluster:
    """Where a study's chunks run, kept open over many rounds of chunks (an optimiser's
    generations): a Dask client of a LocalCluster of its own or of the one at
    ``scheduler``, started at the first chunks to run, the model sent to every worker
    once; or this process (``runs_here``). Used as a context manager: on leaving, each
    worker releases its copy of the model and a cluster of its own is closed.

    Raises
    ------
    StudyRunError
        (in ``run``) the scheduler cannot be reached, or was lost.
    """

    def __init__(self, study: Study, source: Payload | tuple[Payload, ...] | str, *,
                 workers: int | None,
                 scheduler: str | None) -> None:
        self.study, self.source = study, source
        self.workers, self.scheduler = workers, scheduler
        self.here = runs_here(study, workers, scheduler)
        self.stored = 0
        self._client: Any = None
        self._own: Any = None
        self._shared: Any = source
        self._restore: Callable[[], None] = lambda: None

    def __enter__(self) -> StudyCluster:
        return self

    def _start(self) -> None:
        """The client, at the first chunks to run: a rerun that finds every case stored
        starts no cluster."""
        if self.here or self._client is not None:
            return
        import logging

        from dask.distributed import Client, LocalCluster

        self._restore = silence_dask_logs()
        try:
            if self.scheduler is None:
                # Processes, one thread each: pythonfmu instances share one GIL per
                # process. The dashboard on a free port: two clusters never collide.
                self._own = LocalCluster(n_workers=self.workers or os.cpu_count() or 1,
                                         threads_per_worker=1, processes=True,
                                         dashboard_address=":0",
                                         silence_logs=logging.CRITICAL)
            self._client = Client(self.scheduler if self.scheduler else self._own,
                                  timeout="20s")
        except (OSError, TimeoutError) as error:
            self._close()
            raise StudyRunError(f"cannot reach the Dask scheduler at {self.scheduler}: "
                                f"{str(error).splitlines()[0]}") from None
        try:
            # The file goes to every worker once, as bytes: no worker reads the client's
            # disk.
            if self.source:
                self._shared = self._client.scatter(self.source, broadcast=True)
        except (OSError, TimeoutError) as error:
            self._close()
            raise self._lost(error) from None

    def __exit__(self, *exc: object) -> None:
        # Every chunk is done: each worker closes what it made from the file (a file per
        # measured pulse) and removes its copy (a cluster's workers live on after us).
        sources = self.source if isinstance(self.source, tuple) else (self.source,)
        for payload in sources if self._client is not None else ():
            if isinstance(payload, Payload):
                with contextlib.suppress(Exception):
                    self._client.run(release_payload, payload.digest)
        self._close()

    def _close(self) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
        if self._own is not None:
            with contextlib.suppress(Exception):
                self._own.close()
        self._client = self._own = None
        self._restore()

    def _lost(self, error: BaseException) -> StudyRunError:
        return StudyRunError(f"the Dask scheduler was lost ({type(error).__name__}: "
                             f"{str(error).splitlines()[0] if str(error) else ''}); "
                             f"{self.stored} cases were stored: run again with the same "
                             f"--out to finish")

    def run(self, chunks: Iterator[Chunk], *,
            finished: Callable[[np.ndarray, dict[str, np.ndarray], Any], None],
            lost: Callable[[np.ndarray], None]) -> None:
        """Evaluate every chunk of ``chunks`` (see ``run_chunks``).

        Raises
        ------
        StudyRunError
            the scheduler was lost; or, after every other chunk, some could not run.
        """
        study = self.study
        metrics = list(study.metrics)
        if self.here:
            # No cluster needed: vectorised, or histories on the one core asked for.
            for ids, columns, why in chunks:
                finished(ids, columns, evaluate_chunk(study.model, self.source, columns,
                                                      why, metrics, study.step,
                                                      study.stop))
            return
        from dask.distributed import as_completed

        self._start()
        client = self._client
        lost_cases = 0
        failures: list[str] = []
        try:
            in_flight = 2 * max(len(client.scheduler_info().get("workers", {})), 1) + 2
            index: dict[Any, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
            queue = as_completed()

            def submit() -> bool:
                task = next(chunks, None)
                if task is None:
                    return False
                ids, columns, why = task
                future = client.submit(evaluate_chunk, study.model, self._shared, columns,
                                       why, metrics, study.step, study.stop, pure=False,
                                       retries=2)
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
                    lost(ids)
                    if len(failures) < 3:
                        failures.append(f"{type(error).__name__}: "
                                        f"{str(error).splitlines()[0]}"
                                        if str(error) else type(error).__name__)
                else:
                    finished(ids, columns, result)
                    self.stored += len(ids)
                submit()
        except (OSError, TimeoutError) as error:  # the scheduler went away mid-study
            raise self._lost(error) from None
        if failures:
            raise StudyRunError(f"{lost_cases} cases could not run, and are not stored "
                                f"(run again with the same --out to retry them): "
                                f"{'; '.join(failures)}")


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
