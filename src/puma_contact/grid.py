"""Grids of recorded runs (compare, sweep, smoke) on interchangeable backends.

Each cell is one run described by its overrides; a worker resolves the settings, runs and
records it, and returns its metrics row. Backends: `local`, a process pool (MuJoCo's control
callback is process-global, so runs are parallel in processes, never threads), and `dask`,
a Dask `distributed` cluster (`pip install puma-contact[cluster]`). Rows are appended to a
results CSV as they arrive, so an interrupted or partly failed grid keeps every finished run;
with `resume` a cell whose row and recording already exist with the same settings hash is
not run again.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from puma_contact import settings as settings_mod
from puma_contact.loop import StopRequest, install_stop_handlers
from puma_contact.runner import run_recorded
from puma_contact.targets import RerunTargets

METRIC_KEYS = (
    "i_rse", "i_rse_joint", "i_rse_force", "rms_e1", "rms_e2", "rms_e3", "force_rms", "force_max", "settling_time",
    "max_tau1", "max_tau2", "max_tau3", "saturation_share", "limit_share", "observer_rms", "contact_lost",
    "contact_lost_time",
)
BACKENDS = ("local", "dask")
Worker = Callable[["Cell"], dict[str, Any]]


@dataclass(frozen=True)
class Cell:
    """One run of a grid: a label, its overrides and where its recording goes."""

    label: dict[str, Any]
    overrides: dict[str, Any]
    path: Path
    rrd: bool = False  # also save the run's Rerun stream beside its recording

    def settings_hash(self) -> str:
        """Hash of the resolved settings: the identity of a run for --resume."""
        resolved = settings_mod.flatten(settings_mod.resolve(overrides=self.overrides))
        return hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()[:16]


def run_cell(cell: Cell) -> dict[str, Any]:
    """Worker: run one cell and return its row (label, status, metrics, recording)."""
    if StopRequest.signal_name:  # a queued run reached a worker after the grid was stopped
        raise GridInterrupted(StopRequest.signal_name)
    s = settings_mod.resolve(overrides=cell.overrides)
    rerun = RerunTargets(save=str(cell.path.with_suffix(".rrd"))) if cell.rrd else None
    result = run_recorded(s, cell.path, rerun=rerun)
    row = dict(cell.label)
    row.update(status=result.status, reason=result.reason, wall_time=result.wall_time)
    row.update({k: result.metrics[k] for k in METRIC_KEYS})
    row["recording"] = cell.path.name
    return row


def lost_row(cell: Cell, reason: str) -> dict[str, Any]:
    """The row of a run whose worker died: no metrics, status 'lost'."""
    row = dict(cell.label)
    row.update(status="lost", reason=reason, wall_time=math.nan)
    row.update({k: math.nan for k in METRIC_KEYS})
    row["recording"] = cell.path.name
    return row


class GridInterrupted(Exception):
    """A signal stopped the grid; finished runs keep their recordings, no table is written."""


def _worker_init() -> None:
    install_stop_handlers()


def _check_stop() -> None:
    if StopRequest.signal_name:
        raise GridInterrupted(StopRequest.signal_name)


def _local(cells: list[Cell], jobs: int, worker: Worker) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, row) as runs finish, in `jobs` processes (in this process for jobs = 1)."""
    if jobs <= 1:
        for i, cell in enumerate(cells):
            yield i, worker(cell)
            _check_stop()
        return
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init)
    futures = {pool.submit(worker, cell): i for i, cell in enumerate(cells)}
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in done:
                yield futures[future], future.result()
            _check_stop()
    except GridInterrupted:
        for future in futures:
            future.cancel()
        for process in list(getattr(pool, "_processes", {}).values()):
            if process.is_alive():
                os.kill(process.pid, signal.SIGTERM)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(cells: list[Cell], scheduler: str, worker: Worker) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, row) as runs finish on a Dask cluster; a run whose workers keep dying is 'lost'."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise settings_mod.SettingsError(
            "--backend dask needs the cluster extra: pip install 'puma-contact[cluster]'"
        ) from None
    cluster = None
    if scheduler.startswith("local:"):
        cluster = LocalCluster(n_workers=int(scheduler.split(":", 1)[1]), threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = {client.submit(worker, cell, pure=False, retries=1): i for i, cell in enumerate(cells)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result()
            except Exception as exc:  # KilledWorker and the like: the run is lost, the grid goes on
                yield i, lost_row(cells[i], f"{type(exc).__name__}: {exc}".splitlines()[0])
            _check_stop()
    except GridInterrupted:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class ResultsLog:
    """A CSV that grows by one row per finished run (the client writes it, workers never)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.rows: dict[str, dict[str, Any]] = {}
        if path is not None and path.exists():
            with path.open(newline="") as f:
                for row in csv.DictReader(f):
                    self.rows[row["settings_hash"]] = row

    def done(self, cell: Cell, digest: str) -> bool:
        row = self.rows.get(digest)
        return row is not None and row["status"] == "completed" and _finished_mcap(cell.path)

    def append(self, row: dict[str, Any]) -> None:
        if self.path is None:
            return
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row), lineterminator="\n")
            if new:
                writer.writeheader()
            writer.writerow(row)
            f.flush()
            os.fsync(f.fileno())


MCAP_MAGIC = b"\x89MCAP0\r\n"  # an MCAP file starts and, once finished, ends with it


def _finished_mcap(path: Path) -> bool:
    """Whether the recording exists and was closed (a cut file lacks the closing magic)."""
    try:
        with path.open("rb") as f:
            f.seek(-len(MCAP_MAGIC), os.SEEK_END)
            return f.read() == MCAP_MAGIC
    except OSError:  # missing, or shorter than the magic
        return False


def _parse(value: str) -> Any:
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(value, value)


def run_grid(
    cells: list[Cell], jobs: int, progress: Callable[[int], None] | None = None, worker: Worker = run_cell,
    backend: str = "local", scheduler: str | None = None, results: Path | None = None, resume: bool = False,
) -> list[dict[str, Any]]:
    """Run every cell and return the rows in the cells' order.

    On SIGINT or SIGTERM the pending runs are cancelled, the running ones stop at their
    next control tick (closing their recordings) and GridInterrupted is raised.
    """
    log = ResultsLog(results)
    digests = [cell.settings_hash() for cell in cells]
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, (cell, digest) in enumerate(zip(cells, digests)):
        if resume and log.done(cell, digest):
            rows[i] = {k: _parse(v) if k not in cell.label else cell.label[k] for k, v in log.rows[digest].items()}
        else:
            todo.append(i)
    if progress and rows:
        progress(len(rows))
    pending = [cells[i] for i in todo]
    stream = _dask(pending, scheduler or "local:2", worker) if backend == "dask" else _local(pending, jobs, worker)
    for j, row in stream:
        i = todo[j]
        row["settings_hash"] = digests[i]
        rows[i] = row
        log.append(row)
        if progress:
            progress(len(rows))
    return [rows[i] for i in range(len(cells))]


def default_jobs() -> int:
    return os.cpu_count() or 1


def write_atomic(path: Path, text: str) -> None:
    """Write to a temporary name, then rename: a crash never leaves a half file at `path`."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def rows_to_csv(rows: Iterable[dict[str, Any]]) -> str:
    rows = list(rows)
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def fmt(value: Any, digits: int = 4) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.{digits}g}"
    return str(value)
