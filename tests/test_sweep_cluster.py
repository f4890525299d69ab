"""Studies on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes
started here on 127.0.0.1, each in a working directory of its own (not the client's), and
stopped by their process ids.

The workers never see the client's folders: a study's FMU reaches them as bytes. A lost
scheduler is a run failure: the sweep says so in one line, stores nothing of the lost
chunks, and a rerun on a new cluster computes exactly what was not stored.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DASK = Path(sys.executable).with_name("dask")

STUDY = """
model = "CrashPulse"
metrics = ["peak_deceleration", "delta_v", "olc"]
step = 1e-4
[fixed]
mass = 1300.0
x_max = 0.6
[vary]
speed = {{ from = 6.0, to = 16.0, steps = {speeds} }}
e = [0.0, 0.15, 0.3, 0.45]
"""


class Cluster:
    """A scheduler and two workers, as separate processes, each in its own folder."""

    def __init__(self, folder: Path, env: dict[str, str] | None = None) -> None:
        self.folder = folder
        self.env = env or {}  # more variables for the workers (a hold of their chunks)
        folder.mkdir(parents=True, exist_ok=True)
        address_file = folder / "scheduler.json"
        address_file.unlink(missing_ok=True)
        self.processes: list[subprocess.Popen[bytes]] = []
        self.scheduler = self._start(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(address_file)], folder / "scheduler")
        deadline = time.monotonic() + 60
        while not address_file.is_file():
            assert self.scheduler.poll() is None, "the scheduler did not start"
            assert time.monotonic() < deadline, "the scheduler did not start in 60 s"
            time.sleep(0.1)
        time.sleep(0.2)  # written, then complete
        self.address = json.loads(address_file.read_text())["address"]
        for n in (1, 2):
            self._start([str(DASK), "worker", self.address, "--host", "127.0.0.1",
                         "--nthreads", "1", "--no-dashboard", "--local-directory",
                         str(folder / f"worker{n}" / "scratch")], folder / f"worker{n}")
        from dask.distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)

    def _start(self, command: list[str], cwd: Path) -> subprocess.Popen[bytes]:
        cwd.mkdir(parents=True, exist_ok=True)
        # A session of its own: the worker's nanny and its worker process go together.
        # Its temporary files in the cluster's folder: what a sweep leaves there is seen.
        (self.folder / "tmp").mkdir(exist_ok=True)
        env = {**os.environ, "TMPDIR": str(self.folder / "tmp"), **self.env}
        process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, start_new_session=True,
                                   env=env)
        self.processes.append(process)
        return process

    def stop_scheduler(self) -> None:
        os.killpg(self.scheduler.pid, signal.SIGKILL)
        self.scheduler.wait(timeout=30)

    def stop(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    started = Cluster(tmp_path / "cluster")
    try:
        yield started
    finally:
        started.stop()


@pytest.fixture
def held_cluster(tmp_path: Path) -> Iterator[Cluster]:
    """A cluster whose workers hold each chunk until it takes a ticket in ``hold`` (two
    there), or ``hold/open`` exists (``evaluate.HOLD_ENV``)."""
    from crashfmu.studies.evaluate import HOLD_ENV

    hold = tmp_path / "hold"
    hold.mkdir()
    for n in range(2):
        (hold / f"ticket-{n}").touch()
    started = Cluster(tmp_path / "cluster", env={HOLD_ENV: str(hold)})
    try:
        yield started
    finally:
        (hold / "open").touch()
        started.stop()


def _sweep(args: list[str], cwd: Path, **kwargs: object) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "crashfmu.cli", "sweep", *args],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kwargs)  # type: ignore[call-overload]


@pytest.mark.slow
def test_a_cluster_whose_workers_work_elsewhere_runs_every_case(
        tmp_path: Path, cluster: Cluster, crashpulse: Path) -> None:
    # The client in a folder of its own, --out relative to it: the workers' working
    # directories are other folders, where relout/ does not exist.
    from crashfmu import CrashParameters
    from crashfmu.fmu import simulate_crashpulse
    from crashfmu.pulse.metrics import pulse_metrics

    client_dir = tmp_path / "client"
    client_dir.mkdir()
    (client_dir / "study.toml").write_text(STUDY.format(speeds=3))
    run = _sweep(["study.toml", "--scheduler", cluster.address, "--out", "relout",
                  "--json"], client_dir)
    out, err = run.communicate(timeout=600)
    # e = 0 is refused by the model: 3 case failures, stored, exit status 3.
    assert run.returncode == 3, err[-3000:]
    summary = json.loads(out)
    assert (summary["cases"], summary["failed"]) == (12, 3), summary
    assert all("e = 0.0 is not allowed" in m for m in summary["first_failures"])
    assert not (cluster.folder / "worker1" / "relout").exists()
    # The workers live on, and keep no copy of the model (each kept its CrashPulse.fmu
    # and an extracted copy under /tmp/crashfmu_study_* after every sweep).
    left = sorted(str(p.relative_to(cluster.folder)) for pattern in
                  ("crashfmu_*", "*.fmu", "modelDescription.xml")
                  for p in cluster.folder.rglob(pattern))
    assert left == []
    assert all(process.poll() is None for process in cluster.processes)
    import pyarrow.parquet as pq

    rows = pq.read_table(client_dir / "relout" / "results.parquet").to_pylist()
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == 9
    for row in ok:  # each equals a single run of that case through fmpy, here
        params = CrashParameters(mass=row["mass"], speed=row["speed"], x_max=row["x_max"],
                                 e=row["e"])
        single = simulate_crashpulse(crashpulse, params, stop_time=1.5 * params.t_end,
                                     step=1e-4)
        found = {n: v for n, v, _, _ in pulse_metrics(single["time"], single["a"],
                                                      params.speed).rows()}
        for name in ("peak_deceleration", "delta_v", "olc"):
            # The same FMU code on the same steps, on another process: equal to rounding.
            assert row[name] == pytest.approx(found[name], rel=1e-9), name


@pytest.mark.slow
def test_a_lost_scheduler_stores_nothing_of_its_chunks_and_a_rerun_finishes(
        tmp_path: Path, held_cluster: Cluster) -> None:
    client_dir = tmp_path / "client"
    client_dir.mkdir()
    # 160 cases of the pythonfmu build, 20 a chunk, each chunk held on its worker until
    # the test lets it go (HOLD_ENV): two are let through, and when both are stored the
    # scheduler is stopped while every other chunk is still held.
    (client_dir / "study.toml").write_text(STUDY.format(speeds=40).replace(
        'model = "CrashPulse"', 'model = "CrashPulse"\nbackend = "python"'))
    args = ["study.toml", "--scheduler", held_cluster.address, "--out", "out", "--json"]
    run = _sweep(args, client_dir)
    parts = client_dir / "out" / "parts"
    deadline = time.monotonic() + 300
    while not (parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 2):
        assert run.poll() is None, run.communicate()
        assert time.monotonic() < deadline, "no part was stored in 300 s"
        time.sleep(0.05)
    held_cluster.stop_scheduler()
    (tmp_path / "hold" / "open").touch()  # the held chunks end, with nobody to tell
    _, err = run.communicate(timeout=300)
    assert run.returncode == 1, err[-3000:]
    lines = [line for line in err.splitlines() if line.startswith("crashfmu sweep: the")]
    assert len(lines) == 1, err[-3000:]
    assert "run again with the same --out" in lines[0]
    assert "Traceback" not in err
    import pyarrow.parquet as pq

    stored = [pq.read_table(f) for f in parts.glob("*.parquet")]
    ids = {i for t in stored for i in t.column("case_id").to_pylist()}
    assert len(ids) == 2 * 20  # the two chunks let through, and nothing else
    # What is stored is results only: ok, or refused by the model (e = 0).
    for table in stored:
        for row in table.to_pylist():
            assert row["status"] == "ok" or "e = 0.0 is not allowed" in row["message"]
    held_cluster.stop()
    again = Cluster(tmp_path / "cluster2")
    try:
        rerun = _sweep(["study.toml", "--scheduler", again.address, "--out", "out",
                        "--json"], client_dir)
        out, err = rerun.communicate(timeout=600)
    finally:
        again.stop()
    assert rerun.returncode == 3, err[-3000:]
    summary = json.loads(out)
    assert summary["skipped"] == len(ids)
    assert summary["computed"] == 160 - len(ids)
    assert summary["failed"] == 40  # the e = 0 cases, every one once
    table = pq.read_table(client_dir / "out" / "results.parquet")
    assert table.num_rows == len(set(table.column("case_id").to_pylist())) == 160


@pytest.mark.slow
def test_a_missing_file_on_a_worker_is_a_run_failure(cluster: Cluster) -> None:
    # An absolute path that the worker's machine does not have: raised out of the chunk
    # (nothing of it a result), naming the host; never stored as failed cases.
    import numpy as np
    from dask.distributed import Client

    from crashfmu.studies.evaluate import evaluate_chunk

    with Client(cluster.address, timeout="30s") as client:
        future = client.submit(evaluate_chunk, "CrashPulse", "/nonexistent/CrashPulse.fmu",
                               {"speed": np.array([10.0])}, np.array([""], dtype=object),
                               ["peak_deceleration"], 1e-4, None, pure=False)
        with pytest.raises(FileNotFoundError, match="not found on the worker on"):
            future.result(timeout=60)
        relative = client.submit(evaluate_chunk, "CrashPulse", "out/fmus/CrashPulse.fmu",
                                 {"speed": np.array([10.0])}, np.array([""], dtype=object),
                                 ["peak_deceleration"], 1e-4, None, pure=False)
        with pytest.raises(FileNotFoundError, match="absolute path"):
            relative.result(timeout=60)
