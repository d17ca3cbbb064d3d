"""The Dask backend: a real LocalCluster gives the local backend's table; a killed worker
loses one run, the rest finish, and --resume completes it."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from puma_contact.grid.compare import GridOptions, run_sweep

VOLATILE = {"wall_time"}


def _table(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [{k: v for k, v in row.items() if k not in VOLATILE} for row in csv.DictReader(f)]


def test_dask_local_cluster_gives_the_local_table(tmp_path):
    grid = ("d_scale", [0.0, 0.5], ["pd", "arhfpc"], {"duration": 0.3})
    run_sweep(*grid, tmp_path / "local", GridOptions(jobs=1, figures=False))
    run_sweep(*grid, tmp_path / "dask", GridOptions(backend="dask", scheduler="local:2", figures=False))
    local, dask = _table(tmp_path / "local" / "sweep_d_scale.csv"), _table(tmp_path / "dask" / "sweep_d_scale.csv")
    assert len(local) == 4
    assert local == dask
    # The results log grew with every run, on both backends.
    assert len(_table(tmp_path / "dask" / "results.csv")) == 4


@pytest.fixture
def cluster():
    """Two worker processes; a task whose worker dies is not retried (allowed-failures 0)."""
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None)
        client = Client(c)
        yield c, client
        client.close()
        c.close()


# The long run outlasts the kill (it comes as soon as the run's recording grows), and --resume
# runs it again in full: 60 s of simulated time take 1-2 s on an idle machine.
LONG = 60


def _sweep(folder: Path, scheduler: str, *extra: str) -> subprocess.Popen:
    args = [
        sys.executable,
        "-m",
        "puma_contact",
        "sweep",
        "--no-figures",
        "--param",
        "duration",
        "--values",
        f"0.3,{LONG}",
        "--controllers",
        "pd",
        "--backend",
        "dask",
        "--scheduler",
        scheduler,
        "--out",
        str(folder),
        *extra,
    ]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_killed_worker_loses_one_run_and_resume_completes_it(tmp_path, cluster):
    c, client = cluster
    folder = tmp_path / "sweep"
    pids = client.run(os.getpid)  # worker address -> pid, asked before the runs start
    proc = _sweep(folder, c.scheduler_address)
    long = folder / f"pd_duration_{LONG}.mcap"
    deadline = time.monotonic() + 120
    victim = None
    while victim is None and time.monotonic() < deadline:
        busy = [w for w, keys in client.processing().items() if keys]
        done = (folder / "results.csv").exists()
        if done and len(busy) == 1:  # the short run is in, the long one is running
            victim = busy[0]
        time.sleep(0.1)
    assert victim is not None, "the long run never started"
    # Its recording has grown past its first blocks: it is simulating, with most of its ticks to go.
    wait = time.monotonic() + 120
    while not (long.exists() and long.stat().st_size > 1_500_000) and time.monotonic() < wait:
        time.sleep(0.01)
    assert long.exists(), sorted(p.name for p in folder.iterdir())
    os.kill(pids[victim], signal.SIGKILL)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    rows = _table(folder / "sweep_duration.csv")
    assert [r["status"] for r in rows] == ["completed", "lost"]
    assert rows[1]["reason"]
    short = folder / "pd_duration_0.3.mcap"
    stamp = short.stat().st_mtime_ns

    again = _sweep(folder, c.scheduler_address, "--resume")
    _out, err = again.communicate(timeout=180)
    assert again.returncode == 0, err
    rows = _table(folder / "sweep_duration.csv")
    assert [r["status"] for r in rows] == ["completed", "completed"]
    assert short.stat().st_mtime_ns == stamp  # the finished run was not run again
    assert float(rows[1]["i_rse"]) > 0
