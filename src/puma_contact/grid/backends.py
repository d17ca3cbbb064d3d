"""Grids of recorded runs (compare, sweep, smoke) on interchangeable backends.

Each cell is one run described by its overrides; a worker resolves the settings, runs and
records it, and returns its metrics row. Backends: `local`, a process pool (MuJoCo's control
callback is process-global, so runs are parallel in processes, never threads), and `dask`,
a Dask `distributed` cluster (`pip install puma-contact[cluster]`). Rows are appended to a
results CSV as they arrive, so an interrupted or partly failed grid keeps every finished run;
with `resume` a cell is not run again only if its row says completed and its recording is
complete and carries the same settings hash. Local workers die with the client (a parent
death signal and a watchdog on the parent pid).
"""

from __future__ import annotations

import csv
import ctypes
import dataclasses
import io
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, CancelledError, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from puma_contact import settings as settings_mod
from puma_contact.experiment.runner import run_recorded
from puma_contact.interfaces import EXIT_CODES, StopRequest, install_stop_handlers
from puma_contact.recording.outputs import write_new
from puma_contact.recording.readback import read_recording
from puma_contact.recording.recorder import settings_hash
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import SettingsError

METRIC_KEYS = (
    "i_rse",
    "i_rse_joint",
    "i_rse_force",
    "rms_e1",
    "rms_e2",
    "rms_e3",
    "force_rms",
    "force_max",
    "settling_time",
    "max_tau1",
    "max_tau2",
    "max_tau3",
    "saturation_share",
    "limit_share",
    "observer_rms",
    "contact_lost",
    "contact_lost_time",
    "tension_time",
    "sensor_model_rms",
    "plate_inertia_rms",
)
NO_RESULT = ("lost", "failed")  # row statuses without metrics: a dead worker, an unwritable recording
FINISHED = ("completed", "fault")  # row statuses of a run that ended by itself: --resume keeps them
DASK_CONNECT_TIMEOUT = "5s"
PR_SET_PDEATHSIG = 1
ORPHAN_GRACE = 3.0  # s an orphaned worker gets to close its recording before it exits
Worker = Callable[["Cell"], dict[str, Any]]


@dataclass(frozen=True)
class Cell:
    """One run of a grid: a label, its overrides and where its recording goes."""

    label: dict[str, Any]
    overrides: dict[str, Any]
    path: Path
    rrd: bool = False  # also save the run's Rerun stream beside its recording
    force: bool = False  # replace an existing recording (--force, or a resumed run's partial one)

    def settings_hash(self) -> str:
        """Hash of the resolved settings: the identity of a run for --resume."""
        return settings_hash(settings_mod.resolve(overrides=self.overrides))


def run_cell(cell: Cell) -> dict[str, Any]:
    """Worker: run one cell and return its row (label, status, metrics, recording)."""
    if StopRequest.signal_name:  # a queued run reached a worker after the grid was stopped
        raise GridInterrupted(StopRequest.signal_name)
    s = settings_mod.resolve(overrides=cell.overrides)
    rerun = RerunTargets(save=str(cell.path.with_suffix(".rrd"))) if cell.rrd else None
    result = run_recorded(s, cell.path, rerun=rerun, force=cell.force)
    if result.output_failed:  # not a result: the metrics of a fragment stay out of the tables
        return lost_row(cell, result.reason, status="failed")
    row = dict(cell.label)
    row.update(status=result.status, reason=result.reason, wall_time=result.wall_time)
    row.update({k: result.metrics[k] for k in METRIC_KEYS})
    row["recording"] = cell.path.name
    return row


def lost_row(cell: Cell, reason: str, status: str = "lost") -> dict[str, Any]:
    """The row of a run without a result: no metrics, status 'lost' (its worker died) or
    'failed' (its recording could not be written)."""
    row = dict(cell.label)
    row.update(status=status, reason=reason, wall_time=math.nan)
    row.update({k: math.nan for k in METRIC_KEYS})
    row["recording"] = cell.path.name
    return row


class GridInterrupted(Exception):
    """A signal stopped the grid; finished runs keep their recordings, no table is written."""


def _worker_init(parent: int) -> None:
    install_stop_handlers()
    try:  # Linux: SIGTERM when the client dies, and the run in progress closes its recording
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # elsewhere the watchdog alone
    if os.getppid() != parent:  # the client died before the death signal was set
        os._exit(EXIT_CODES["SIGTERM"])
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    """An orphaned worker stops its run, then exits even if it hangs on the dead client's pipe."""
    while os.getppid() == parent:
        time.sleep(0.5)
    StopRequest.request("SIGTERM")
    time.sleep(ORPHAN_GRACE)
    os._exit(EXIT_CODES["SIGTERM"])


def check_stop() -> None:
    """Raise GridInterrupted once SIGINT or SIGTERM was received."""
    if StopRequest.signal_name:
        raise GridInterrupted(StopRequest.signal_name)


def _outcome(cell: Cell, future) -> dict[str, Any] | None:
    """A finished future's row; a run whose worker crashed is 'lost'; None if it never ran."""
    try:
        return future.result()
    except (GridInterrupted, CancelledError):
        return None
    except Exception as exc:
        return lost_row(cell, f"{type(exc).__name__}: {exc}".splitlines()[0])


def map_in_processes(fn: Callable[..., Any], items: list[tuple], jobs: int) -> list[Any]:
    """[fn(*item) for item in items], in up to `jobs` worker processes (here for jobs = 1);
    a SIGINT or SIGTERM stops the workers and raises GridInterrupted."""
    if jobs <= 1 or len(items) <= 1:
        results = []
        for item in items:
            check_stop()
            results.append(fn(*item))
        return results
    pool = worker_pool(min(jobs, len(items)))
    futures = [pool.submit(fn, *item) for item in items]
    try:
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            check_stop()
    except GridInterrupted:
        stop_workers(pool)
        raise
    pool.shutdown(wait=True)
    return [future.result() for future in futures]


def worker_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(),))


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM the pool's live workers (a run in progress closes its recording), then wait."""
    for process in list(getattr(pool, "_processes", {}).values()):
        if process.is_alive():
            os.kill(process.pid, signal.SIGTERM)
    pool.shutdown(wait=True, cancel_futures=True)


def _local(cells: list[Cell], jobs: int, worker: Worker) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, row) as runs finish, in `jobs` processes (in this process for jobs = 1)."""
    if jobs <= 1:
        for i, cell in enumerate(cells):
            yield i, worker(cell)
            check_stop()
        return
    pool = worker_pool(jobs)
    futures = {pool.submit(worker, cell): i for i, cell in enumerate(cells)}
    reported = set()
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in done:
                reported.add(future)
                row = _outcome(cells[futures[future]], future)
                if row is not None:
                    yield futures[future], row
            check_stop()
    except GridInterrupted:
        for future in futures:
            future.cancel()
        stop_workers(pool)
        # Runs that finished (or stopped at the signal) after the last look still get their rows.
        for future, i in futures.items():
            row = _outcome(cells[i], future) if future not in reported and future.done() else None
            if row is not None:
                yield i, row
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(cells: list[Cell], scheduler: str, worker: Worker) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, row) as runs finish on a Dask cluster; a run whose workers keep dying is 'lost'."""
    from dask.distributed import as_completed

    client, cluster = dask_client(scheduler)
    try:
        # No retries: a retry would meet the first attempt's recording and hide its error.
        futures = {client.submit(worker, cell, pure=False): i for i, cell in enumerate(cells)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result()
            except Exception as exc:  # KilledWorker and the like: the run is lost, the grid goes on
                yield i, lost_row(cells[i], f"{type(exc).__name__}: {exc}".splitlines()[0])
            check_stop()
    except GridInterrupted:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dask_client(scheduler: str) -> tuple[Any, Any]:
    """(client, cluster) for --scheduler: `local:N` starts N worker processes here (the
    cluster, else None); an address connects to a running scheduler."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise settings_mod.SettingsError(
            "--backend dask needs the cluster extra: pip install 'puma-contact[cluster]'"
        ) from None
    if scheduler.startswith("local:"):
        cluster = LocalCluster(
            n_workers=int(scheduler.split(":", 1)[1]),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=DASK_CONNECT_TIMEOUT), None
    except (OSError, TimeoutError) as exc:
        raise SettingsError(f"--scheduler {scheduler}: cannot connect ({str(exc).splitlines()[0]})") from None


class ResultsLog:
    """A CSV that grows by one row per finished run (the client writes it, workers never).

    Each row is written and fsynced as its run arrives. A torn last line (a killed client)
    has too few fields and is dropped when the file is read; a resumed grid rewrites the
    file with the trusted rows only, so no new row ever glues onto a torn one."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.rows: dict[str, dict[str, Any]] = {}
        if path is None or not path.exists():
            return
        text = path.read_text(errors="replace")
        reader = csv.DictReader(io.StringIO(text))
        if text and "settings_hash" not in (reader.fieldnames or ()):
            raise SettingsError(
                f"{path}: not a results file of puma-contact (no settings_hash column); "
                "move it away or use --force without --resume"
            )
        for row in reader:
            if None not in row and None not in row.values():  # a row with too few or many fields
                self.rows[row["settings_hash"]] = row

    def trusted(self, cell: Cell, digest: str) -> bool:
        """The row says completed or fault (a fault is a result) and the recording is complete,
        ended so, of these settings."""
        row = self.rows.get(digest)
        if row is None or row["status"] not in FINISHED:
            return False
        return _recording_identity(cell.path) == (row["status"], digest)

    def restart(self, keep: list[dict[str, Any]]) -> None:
        """Rewrite the file with only `keep` (rows of other or replaced runs go)."""
        if self.path is None:
            return
        if keep:
            write_new(self.path, rows_to_csv(keep).encode(), replace=True)
        else:
            self.path.unlink(missing_ok=True)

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


def _recording_identity(path: Path) -> tuple[str, str] | None:
    """(final status, settings hash) of a complete recording; None if missing, cut or damaged."""
    if not path.exists():
        return None
    try:
        rec = read_recording(path)
    except SettingsError:
        return None
    if not rec.complete:
        return None
    stored = rec.metadata["run"].get("settings_hash")
    if stored is None:  # a recording from before the hash was stored: hash its settings
        stored = settings_hash(settings_mod.unflatten(rec.settings))
    if rec.status is None:
        return None
    return rec.status["status"], stored


def _parse(value: str) -> Any:
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(value, value)


def run_grid(
    cells: list[Cell],
    jobs: int,
    progress: Callable[[int], None] | None = None,
    worker: Worker = run_cell,
    backend: str = "local",
    scheduler: str | None = None,
    results: Path | None = None,
    resume: bool = False,
) -> list[dict[str, Any]]:
    """Run every cell and return the rows in the cells' order.

    On SIGINT or SIGTERM the pending runs are cancelled, the running ones stop at their
    next control tick (closing their recordings) and GridInterrupted is raised.
    """
    cells = list(cells)
    log = ResultsLog(results if resume else None)
    digests = [cell.settings_hash() for cell in cells]
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, (cell, digest) in enumerate(zip(cells, digests, strict=False)):
        if resume and log.trusted(cell, digest):
            rows[i] = {k: _parse(v) if k not in cell.label else cell.label[k] for k, v in log.rows[digest].items()}
            continue
        if cell.path.exists() and not cell.force:
            identity = _recording_identity(cell.path)
            if identity is not None and identity[1] != digest:
                raise SettingsError(
                    f"{cell.path} holds a finished run of other settings (use --force to replace it, or another --out)"
                )
            cells[i] = dataclasses.replace(
                cell, force=True
            )  # a cut, stopped or unlisted run of these settings: run again
        todo.append(i)
    log.path = results
    log.restart([log.rows[digests[i]] for i in sorted(rows)])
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


def write_atomic(path: Path, text: str, replace: bool = True) -> None:
    """Write to a unique temporary name, then rename (or link, without replace): a crash never
    leaves a half file at `path`, and two writers never share a temporary file."""
    write_new(path, text.encode(), replace=replace)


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
