"""Pulse studies on a real local Dask cluster of two worker processes.

Reliability: a worker killed mid-sweep, a sweep interrupted with SIGINT and run again, a
grid partly out of range; each ends with every case exactly once. And a sweep's numbers
are the numbers of single runs of the same cases.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from crashfmu.studies.runner import run_study
from crashfmu.studies.study import case_id, load_study

ROOT = Path(__file__).parents[1]


def _study(tmp_path: Path, body: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


@pytest.fixture(scope="module")
def cluster() -> object:
    """A local Dask cluster of two worker processes, one thread each, on this machine."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as local:
        yield local


CRASHPULSE = """
model = "CrashPulse"
metrics = ["peak_deceleration", "t_max", "delta_v", "olc"]
step = 1e-4
[fixed]
mass = 1300.0
x_max = 0.6
[vary]
speed = [8.0, 11.0, 14.0]
e = [0.0, 0.15, 0.4, 1.5]
"""


def test_a_partly_bad_grid_records_its_failures_and_equals_single_runs(
        tmp_path: Path, cluster: object, crashpulse: Path) -> None:
    from crashfmu import CrashParameters
    from crashfmu.fmu import simulate_crashpulse
    from crashfmu.pulse.metrics import pulse_metrics

    study = load_study(_study(tmp_path, CRASHPULSE))
    result = run_study(study, tmp_path / "out",
                       scheduler=cluster.scheduler_address)  # type: ignore[attr-defined]
    rows = result.table().to_pylist()
    assert len(rows) == 12
    assert len({r["case_id"] for r in rows}) == 12
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["e"] for r in failed} == {0.0, 1.5}
    assert all("e = " in r["message"] and "(0, 1]" in r["message"] for r in failed)
    # Every good case is what a single run of that case through fmpy gives.
    for row in (r for r in rows if r["status"] == "ok"):
        params = CrashParameters(mass=row["mass"], speed=row["speed"], x_max=row["x_max"],
                                 e=row["e"])
        single = simulate_crashpulse(crashpulse, params, stop_time=1.5 * params.t_end,
                                     step=1e-4)
        found = {n: v for n, v, _, _ in pulse_metrics(single["time"], single["a"],
                                                      params.speed).rows()}
        for name in ("peak_deceleration", "delta_v", "olc"):
            # The same FMU code on the same steps: equal but for the stop time's last
            # sample (1.5 t_end rounded to the step both ways).
            assert row[name] == pytest.approx(found[name], rel=1e-9), name
        assert row["t_max"] == pytest.approx(params.t_max, rel=1e-12)


HELD = """
model = "closed-form"
metrics = ["peak_deceleration", "olc"]
[fixed]
mass = 1300.0
x_max = 0.6
[vary]
speed = { from = 6.0, to = 16.0, steps = 20 }
e = { from = 0.1, to = 0.5, steps = 10 }
"""
"""200 closed-form cases with a history metric: on Dask (it needs no FMU built), 20 a chunk
from the CLI; each chunk held by the test (``HOLD_ENV``) until the test lets it go."""


def _hold(tmp_path: Path, tickets: int) -> Path:
    """A hold folder that lets ``tickets`` chunks run (``evaluate.HOLD_ENV``)."""
    gate = tmp_path / "hold"
    gate.mkdir()
    for n in range(tickets):
        (gate / f"ticket-{n}").touch()
    return gate


def _wait_for_parts(parts: Path, count: int, process: subprocess.Popen[str] | None = None
                    ) -> None:
    """Until ``count`` parts are stored (60 s at most: the hold lets them through at once)."""
    deadline = time.monotonic() + 60
    while len(list(parts.glob("*.parquet")) if parts.is_dir() else []) < count:
        assert process is None or process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"{count} parts were not stored in 60 s"
        time.sleep(0.02)


@pytest.mark.slow
def test_a_killed_worker_still_gives_every_case_once(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from dask.distributed import LocalCluster

    from crashfmu.studies.evaluate import HOLD_ENV

    # The pythonfmu build: its FMU reaches the workers as bytes, the new worker's too.
    body = CRASHPULSE.replace('model = "CrashPulse"', 'model = "CrashPulse"\nbackend = "python"'
                              ).replace("speed = [8.0, 11.0, 14.0]",
                              "speed = { from = 6.0, to = 16.0, steps = 10 }").replace(
        "e = [0.0, 0.15, 0.4, 1.5]", "e = { from = 0.1, to = 0.5, steps = 6 }")
    study = load_study(_study(tmp_path, body))
    out = tmp_path / "out"
    gate = _hold(tmp_path, 0)
    monkeypatch.setenv(HOLD_ENV, str(gate))  # the workers below start with it
    killed: list[int] = []

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        def kill_one_worker() -> None:
            # Both workers held, each with a chunk in hand (more are queued): the one
            # killed dies mid-chunk, and the nanny brings up another.
            try:
                deadline = time.monotonic() + 60
                while len(held := sorted(gate.glob("held-*"))) < 2:
                    if time.monotonic() > deadline:
                        return  # no kill: the test fails on killed == []
                    time.sleep(0.02)
                pid = int(held[0].name.removeprefix("held-"))
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            finally:
                (gate / "open").touch()  # every chunk may run now

        killer = threading.Thread(target=kill_one_worker, daemon=True)
        killer.start()
        result = run_study(study, out, scheduler=cluster.scheduler_address, batch_size=3)
        killer.join(timeout=30)
    assert killed, "the worker was not killed mid-sweep"
    ids = result.table().column("case_id").to_pylist()
    assert sorted(ids) == sorted(case_id(c) for c in study.cases())  # every case, once
    assert all(s == "ok" for s in result.table().column("status").to_pylist())


@pytest.mark.slow
def test_sigint_then_a_rerun_computes_no_stored_case(tmp_path: Path) -> None:
    from crashfmu.studies.evaluate import HOLD_ENV

    path = _study(tmp_path, HELD)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "crashfmu.cli", "sweep", str(path), "--workers", "2",
               "--out", str(out), "--json"]
    # Two chunks let through: when both are stored every other chunk is held, and the
    # SIGINT lands mid-study however fast the machine is.
    held = {**os.environ, HOLD_ENV: str(_hold(tmp_path, 2))}
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=ROOT, env=held)
    parts = out / "parts"
    _wait_for_parts(parts, 2, first)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err[-2000:]
    assert "interrupted" in err
    import pyarrow.parquet as pq

    stored = {cid for f in parts.glob("*.parquet")
              for cid in pq.read_table(f).column("case_id").to_pylist()}
    assert len(stored) == 2 * 20  # the two chunks let through, and nothing else
    unheld = {k: v for k, v in os.environ.items() if k != HOLD_ENV}
    second = subprocess.run(command, capture_output=True, text=True, cwd=ROOT,
                            check=False, timeout=300, env=unheld)
    assert second.returncode == 0, second.stderr[-2000:]
    import json

    summary = json.loads(second.stdout)
    assert summary["skipped"] == len(stored)  # nothing stored was computed again
    assert summary["computed"] == 200 - len(stored)
    table = pq.read_table(out / "results.parquet")
    ids = table.column("case_id").to_pylist()
    assert len(ids) == len(set(ids)) == 200


def test_a_changed_study_under_the_same_out_is_refused(tmp_path: Path) -> None:
    from crashfmu.cli import main

    closed_form = CRASHPULSE.replace("CrashPulse", "closed-form").replace("step = 1e-4\n", "")
    path = _study(tmp_path, closed_form)
    # e = 0 and 1.5 fail their cases: stored, exit status 3.
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--json"]) == 3
    path.write_text(closed_form.replace("1300.0", "1400.0"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--json"]) == 2


def test_closed_form_study_with_derived_parameters(tmp_path: Path) -> None:
    # The shipped example: x_max from a fixed stiffness, e from the paper's fit; checked
    # against the closed form evaluated here case by case.
    from crashfmu import Inversion
    from crashfmu.paper.restitution import paper_restitution

    study = load_study(ROOT / "studies" / "restitution_over_speed.toml")
    result = run_study(study, tmp_path / "out", workers=1)
    for row in result.table().to_pylist():
        assert row["status"] == "ok", row["message"]
        x_max = row["speed"] * math.sqrt(1500.0 / 8.0e5)
        e = float(paper_restitution(row["speed"] * 3.6, "clamp"))
        inv = Inversion(1500.0, row["speed"], x_max, e)
        assert row["x_max"] == pytest.approx(x_max, rel=1e-12)
        assert row["C"] == pytest.approx(float(inv.C), rel=1e-12)
        assert row["peak_deceleration"] == pytest.approx(
            float(inv.peak_deceleration) / 9.80665, rel=1e-12)
        assert row["restitution"] == pytest.approx(e, rel=1e-3)  # read off the pulse
    assert np.all(np.diff(result.table().column("C").to_numpy()) > 0)


def test_a_closed_form_study_runs_in_columns_and_resumes(tmp_path: Path) -> None:
    # Direct quantities only: evaluated a chunk at a time, no case a Python object. A
    # grid with e = 0 fails those cases alone; a rerun computes nothing.
    from crashfmu import Inversion

    body = """
model = "closed-form"
metrics = ["peak_deceleration", "t_max", "C", "delta_v"]
[fixed]
mass = 1500.0
[vary]
speed = { from = 5.0, to = 20.0, steps = 40 }
x_max = { from = 0.3, to = 0.9, steps = 25 }
e = [0.0, 0.1, 0.2, 0.3]
"""
    study = load_study(_study(tmp_path, body))
    result = run_study(study, tmp_path / "out", workers=1, batch_size=1000)
    table = result.table().to_pydict()
    assert len(table["case_id"]) == 4000 == len(set(table["case_id"]))
    status = np.array(table["status"])
    e = np.array(table["e"])
    assert np.all((status == "failed") == (e == 0.0))
    assert all("e = 0.0 is not allowed" in m for m, s in zip(table["message"], status,
                                                              strict=True) if s == "failed")
    good = status == "ok"
    inv = Inversion(1500.0, np.array(table["speed"])[good], np.array(table["x_max"])[good],
                    e[good])
    np.testing.assert_allclose(np.array(table["C"])[good], inv.C, rtol=1e-15)
    np.testing.assert_allclose(np.array(table["peak_deceleration"])[good],
                               inv.peak_deceleration / 9.80665, rtol=1e-15)
    again = run_study(study, tmp_path / "out", workers=1)
    assert (again.computed, again.skipped) == (0, 4000)


def test_the_system_example_study(tmp_path: Path, cluster: object) -> None:
    # The shipped system study: 16 coupled runs; each equals the single run of its case.
    from crashfmu.project import ensure_fmus
    from crashfmu.systems.run import run_system

    study = load_study(ROOT / "studies" / "occupant_over_speed_and_slack.toml")
    result = run_study(study, tmp_path / "out",
                       scheduler=cluster.scheduler_address)  # type: ignore[attr-defined]
    rows = result.table().to_pylist()
    assert len(rows) == 16
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows]
    # More slack, a later and harder catch: the peak grows with slack at every speed.
    for speed in {r["vehicle.speed"] for r in rows}:
        peaks = [r["occupant_peak_deceleration"] for r in
                 sorted((r for r in rows if r["vehicle.speed"] == speed),
                        key=lambda r: r["belt.slack"])]
        assert peaks == sorted(peaks)
    ssp = ensure_fmus(tmp_path / "out" / "fmus")["BeltedOccupantTwoWay.ssp"]
    case = rows[5]
    single = run_system(ssp, engine="fmpy", scheme="resolved", step=study.step,
                        overrides={k: case[k] for k in study.cases_columns()})
    for metric in study.metrics:
        assert case[metric] == pytest.approx(single.metrics[metric], rel=1e-12), metric


def test_a_system_study_with_a_bad_value_fails_that_case_alone(tmp_path: Path,
                                                               cluster: object) -> None:
    body = """
model = "BeltedOccupantOneWay.ssp"
metrics = ["occupant_peak_deceleration", "occupant_excursion"]
step = 5e-4
stop = 0.15
[vary]
"vehicle.speed" = [12.0, 15.0]
"belt.slack" = [0.02, 0.03]
"""
    # (To 150 ms: at 100 ms the occupant of 12 m/s still moves forward, and its largest
    # excursion lies beyond the run: none.)
    # A study file with belt.slack = -0.01 is refused when read (test_study_checks.py): the
    # bad value is put in here, as a library caller could, for the model to refuse it in
    # its worker, alone.
    import dataclasses

    read = load_study(_study(tmp_path, body))
    study = dataclasses.replace(read, vary={**read.vary, "belt.slack": [-0.01, 0.02, 0.03]})
    rows = run_study(study, tmp_path / "out", batch_size=6,
                     scheduler=cluster.scheduler_address).table().to_pylist()  # type: ignore[attr-defined]
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["belt.slack"] for r in failed] == [-0.01, -0.01]
    assert all("slack = -0.01 m is not allowed" in r["message"] for r in failed)
    # The cases after a failure in the same batch ran on fresh instances, and ran right.
    ok = {(r["vehicle.speed"], r["belt.slack"]): r["occupant_excursion"]
          for r in rows if r["status"] == "ok"}
    assert len(ok) == 4
    assert ok[12.0, 0.03] > ok[12.0, 0.02]


def _copies(folder: Path) -> list[str]:
    """What a sweep could leave of its model under ``folder``: crashfmu's folders, a copy
    of the FMU, an extracted FMU."""
    return sorted(str(p.relative_to(folder)) for pattern in
                  ("crashfmu_*", "*.fmu", "*.ssp", "modelDescription.xml")
                  for p in folder.rglob(pattern))


SYSTEM_PYTHON = """
model = "BeltedOccupantOneWay.ssp"
metrics = ["occupant_peak_deceleration"]
backend = "python"
[vary]
"vehicle.speed" = [12.0, 15.0]
"""


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["python", "native", "system-python"])
def test_a_sweep_on_local_workers_leaves_no_copy_of_the_model(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, backend: str) -> None:
    # Each worker left /tmp/crashfmu_study_*/CrashPulse.fmu (and fmpy's extracted copy)
    # after every sweep. Workers and Dask's scratch space write under this folder.
    import tempfile

    import dask

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))  # the workers' temporary folder
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # this process's
    body = CRASHPULSE.replace("[fixed]", f'backend = "{backend}"\n[fixed]').replace(
        "speed = [8.0, 11.0, 14.0]", "speed = [8.0, 11.0]").replace(
        "e = [0.0, 0.15, 0.4, 1.5]", "e = [0.15]")
    if backend == "system-python":  # the FMUs extracted from an .ssp, on fmpy
        body = SYSTEM_PYTHON
    study = load_study(_study(tmp_path, body))
    with dask.config.set({"temporary-directory": str(scratch)}):
        result = run_study(study, tmp_path / "out", workers=1)
    assert (result.computed, result.failed) == (2, 0)
    assert _copies(scratch) == []
