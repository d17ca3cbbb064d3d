"""Helpers for test_rerun.py: the CLI in a subprocess, the real `rerun` binary as a headless
gRPC server, and .rrd files read back with rerun's own RrdReader."""

from __future__ import annotations

import collections
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun_cli
from conftest import cli_process
from rerun.chunk import RrdReader

# The real viewer/server binary (the `rerun` in the venv's bin is a Python shim that does not
# pass signals on to it).
RERUN_EXE = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
LOCALHOST = "127.0.0.1"


def cli_args(*args: str) -> list[str]:
    return [sys.executable, "-m", "puma_contact", *args]


# A run's process dumps every thread's stack on SIGABRT (faulthandler), so that a run that
# does not end within its bound shows where it was.
DUMPING_ENV = {**os.environ, "PYTHONFAULTHANDLER": "1"}


def communicate_or_dump(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    """proc.communicate(timeout), but a process still running then is aborted and the test
    fails with its threads' stacks (proc must have been started with DUMPING_ENV)."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        _, err = proc.communicate(timeout=30)
        raise AssertionError(f"still running after {timeout} s; its threads:\n{str(err)[-6000:]}") from None


def dumping_run(*args: str, cwd: Path) -> subprocess.Popen:
    """`puma-contact ARGS` as a process of its own, with text pipes and DUMPING_ENV."""
    return subprocess.Popen(
        cli_args(*args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=DUMPING_ENV
    )


def join_as_viewer(port: int, save: Path, client_port: int) -> subprocess.Popen:
    """The real `rerun` binary joining the stream served on `port` as a client, saving what it
    gets to `save`; it stops when the stream disconnects."""
    return subprocess.Popen(
        [RERUN_EXE, f"rerun+http://{LOCALHOST}:{port}/proxy", "--save", str(save)]
        + ["--bind", LOCALHOST, "--port", str(client_port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


cli = cli_process  # Rerun's SDK keeps process-wide state (its recordings and threads): a process per command


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return s.getsockname()[1]


def wait_for_port(port: int, proc: subprocess.Popen | None = None, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"process exited with {proc.returncode} before listening on {port}")
        try:
            socket.create_connection((LOCALHOST, port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.02)
    raise TimeoutError(f"nothing listens on {LOCALHOST}:{port} after {timeout} s")


def wait_until_stable(path: Path, quiet: float = 0.3, timeout: float = 10.0) -> None:
    """Until the file exists and its size has not changed for `quiet` seconds."""
    deadline = time.monotonic() + timeout
    last, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        size = path.stat().st_size if path.exists() else -1
        if size != last:
            last, since = size, time.monotonic()
        elif size > 0 and time.monotonic() - since >= quiet:
            return
        time.sleep(0.02)
    raise TimeoutError(f"{path} still changing after {timeout} s")


class HeadlessServer:
    """`rerun --serve-grpc --bind 127.0.0.1 --port P --save FILE` (the real binary).

    The server never writes the RRD footer: read its file with RrdReader(...).stream()."""

    def __init__(self, save: Path) -> None:
        self.save = Path(save)
        self.port = free_port()
        self.url = f"rerun+http://{LOCALHOST}:{self.port}/proxy"
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> HeadlessServer:
        self.proc = subprocess.Popen(
            [RERUN_EXE, "--serve-grpc", "--bind", LOCALHOST, "--port", str(self.port), "--save", str(self.save)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            wait_for_port(self.port, self.proc)
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate()

    def __exit__(self, *exc) -> None:
        self.stop()


class Rrd:
    """All chunks of one recording store of an .rrd file (footerless files too)."""

    def __init__(self, path: Path, recording_id: str | None = None) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # RerunWarning: no footer (files saved by a server)
            reader = RrdReader(str(path))
            self.recordings = reader.recordings()
            self.blueprints = reader.blueprints()
            store = None
            if recording_id is not None:
                store = next(e for e in self.recordings if e.recording_id == recording_id)
            self.store = store or self.recordings[0]
            self.chunks = reader.stream(store=self.store).to_chunks()

    def rows(self) -> dict[str, list[int]]:
        """entity path -> [temporal rows, static rows]."""
        out: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
        for c in self.chunks:
            out[c.entity_path][1 if c.is_static else 0] += c.num_rows
        return dict(out)

    def columns(self, entity: str, static: bool = False) -> set[str]:
        names: set[str] = set()
        for c in self.chunks:
            if c.entity_path == entity and c.is_static == static:
                names.update(c.to_record_batch().schema.names)
        return names

    def static_values(self, entity: str) -> dict[str, list]:
        out: dict[str, list] = {}
        for c in self.chunks:
            if c.entity_path == entity and c.is_static:
                for k, v in c.to_record_batch().to_pydict().items():
                    if ":" in k:
                        out[k] = v
        return out

    def series(self, entity: str, component: str = "Scalars:scalars", timeline: str = "sim_time"):
        """(times in ns as int64, list of per-row values), sorted by time."""
        ts, vs = [], []
        for c in self.chunks:
            if c.entity_path != entity or c.is_static:
                continue
            rb = c.to_record_batch()
            if component not in rb.schema.names or timeline not in rb.schema.names:
                continue
            ts.append(rb.column(timeline).cast(pa.int64()).to_numpy())
            vs.extend(rb.column(component).to_pylist())
        if not ts:
            return np.zeros(0, dtype=np.int64), []
        t = np.concatenate(ts)
        order = np.argsort(t, kind="stable")
        return t[order], [vs[i] for i in order]

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in ns, (n, k) float array) of a Scalars entity."""
        t, v = self.series(entity)
        return t, np.array(v, dtype=float).reshape(len(t), -1)

    def array(self, entity: str, component: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in ns, stacked float array) of a fixed-shape component."""
        t, v = self.series(entity, component)
        return t, np.array(v, dtype=float)
