"""Issue 13, classes 4 and 5: a grid whose client is killed leaves no workers and its folder
locked while any live; a crashed worker is a lost run; every phase honours SIGINT/SIGTERM;
every run that ended has its row. Real processes, real signals."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest
from conftest import cli
from processes import EXIT_FAULT, finish, one_error_line, rejected, start, wait_for

from puma_contact.recording.readback import read_recording

GRID = (
    "compare",
    "--duration",
    "600",
    "--jobs",
    "2",
    "--controllers",
    "pd,smc",
    "--scenarios",
    "1",
    "--set",
    "d_scale=0",
)
# (long, steady runs that outlast the test)


def wait_recording(path: Path, timeout: float = 60.0) -> None:
    """Until the header and at least one block of ticks are on disk."""
    wait_for(lambda: path.exists() and path.stat().st_size > 1_500_000, timeout, f"{path} to grow")


def gone(proc: psutil.Process) -> bool:
    try:
        return proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def results(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _running_grid(cwd: Path, duration: str = "600") -> tuple:
    out = cwd / "g"
    proc = start(*GRID, "--duration", duration, "--out", str(out), cwd=cwd)  # the last --duration counts
    for name in ("s1_pd.mcap", "s1_smc.mcap"):
        wait_recording(out / name)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert len(workers) >= 2
    return proc, out, workers


# ==================================================================== 4. a killed client


def test_a_killed_client_takes_its_workers_along_and_the_folder_stays_locked_meanwhile(tmp_path):
    proc, out, workers = _running_grid(tmp_path)
    try:
        second = cli(*GRID, "--out", str(out), "--resume", cwd=tmp_path)
        rejected(second, str(out), "in use by another grid", f"pid {proc.pid}")
        proc.kill()
        proc.wait()
        wait_for(lambda: all(gone(w) for w in workers), 15, "the workers to exit")
    finally:
        for w in workers:
            if not gone(w):
                w.kill()
    # They stopped at the parent's death and closed their recordings.
    for name in ("s1_pd.mcap", "s1_smc.mcap"):
        rec = read_recording(out / name)
        assert rec.complete and rec.status["status"] == "interrupted", (name, rec.status)
        assert len(rec.rows) < 600_000
    from puma_contact.recording.outputs import FolderLock

    FolderLock(out)  # with every worker gone the lock is free


def test_a_crashed_worker_is_a_lost_run_not_a_traceback(tmp_path):
    # 120 s: the runs outlast the kill (it comes at their first blocks, 2-3 s of simulated time),
    # and the compare still works out its ideal trackers over the whole duration before its table.
    proc, out, workers = _running_grid(tmp_path, duration="120")
    workers[0].kill()
    done = finish(proc)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == EXIT_FAULT, (done.stdout, done.stderr)
    rows = results(out)
    assert {r["status"] for r in rows} == {"lost"} and len(rows) == 2
    assert "lost" in (out / "table.md").read_text()


# ==================================================================== 5. signals at every phase


def test_a_signal_in_the_figure_and_table_phase_stops_the_command(tmp_path):
    out = tmp_path / "g"
    proc = start(
        "compare",
        "--duration",
        "0.3",
        "--jobs",
        "2",
        "--controllers",
        "pd,smc",
        "--scenarios",
        "1,2,3",
        "--out",
        str(out),
        cwd=tmp_path,
    )
    try:
        wait_for(lambda: (out / "results.csv").exists() and len(results(out)) == 6, 120, "all six runs")
        proc.send_signal(signal.SIGTERM)
    finally:
        done = finish(proc)
    assert done.returncode == 143, (done.stdout, done.stderr)
    assert "stopped by SIGTERM" in one_error_line(done)
    assert not (out / "table.md").exists() and not (out / "table.csv").exists()
    assert [p.name for p in out.iterdir() if ".tmp" in p.name] == []


def test_every_run_that_ended_has_its_row_after_a_stop(tmp_path):
    proc, out, _ = _running_grid(tmp_path)
    proc.send_signal(signal.SIGINT)
    done = finish(proc)
    assert done.returncode == 130, (done.stdout, done.stderr)
    rows = {r["recording"]: r for r in results(out)}
    for path in out.glob("*.mcap"):
        rec = read_recording(path)
        assert rec.complete, path
        assert rows[path.name]["status"] == rec.status["status"] == "interrupted"


# Python imports sitecustomize during its start, before any of the program's code: this one
# makes the process signal itself when the import of one module begins, so that the signal
# lands at that exact point of loading the command line, on a loaded machine too.
SIGNAL_AT_IMPORT = """
import os, signal, sys
class _SignalAt:
    def find_spec(self, name, path=None, target=None):
        if name == os.environ["SIGNAL_AT"]:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), int(os.environ["SIGNAL_NUMBER"]))
        return None
sys.meta_path.insert(0, _SignalAt())
"""
INT, TERM = (signal.SIGINT, 130), (signal.SIGTERM, 143)
# The first import of the package's own code (both signals), the CLI module, then the heavy
# libraries (one signal each, taking turns).
LOADING_AT = [
    ("puma_contact._runtime.compile_cache", *INT),
    ("puma_contact._runtime.compile_cache", *TERM),
    ("puma_contact.cli", *TERM),
    ("numpy", *INT),
    ("mujoco", *TERM),
    ("numba", *INT),
]


@pytest.mark.parametrize("module, sig, code", LOADING_AT)
def test_a_signal_while_the_program_loads_is_its_exit_code_and_no_traceback(tmp_path, module, sig, code):
    (tmp_path / "sitecustomize.py").write_text(SIGNAL_AT_IMPORT)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "SIGNAL_AT": module, "SIGNAL_NUMBER": str(int(sig))}
    done = finish(start("run", "--duration", "5", "--out", "x.mcap", cwd=tmp_path, env=env))
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == code, (done.stdout, done.stderr)
    assert f"stopped by {sig.name} before anything started" in done.stderr
    assert not (tmp_path / "x.mcap").exists()


def caught(pid: int) -> int:
    """The mask of the signals the process has handlers for (SigCgt in /proc/<pid>/status)."""
    status = Path(f"/proc/{pid}/status").read_text()
    return int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)


def mapped(pid: int, name: str) -> bool:
    """Whether a shared library whose path contains `name` is loaded: an import under way."""
    return name in Path(f"/proc/{pid}/maps").read_text()


# States of loading that a sender outside can see: the package's first statement took SIGTERM
# (Python itself catches only SIGINT); the imports have mapped MuJoCo's library.
LOADING = {
    "handlers": lambda pid: caught(pid) & (1 << (signal.SIGTERM - 1)),
    "mujoco": lambda pid: mapped(pid, "libmujoco"),
}


@pytest.mark.parametrize("phase, sig, code", [("handlers", *INT), ("mujoco", *TERM)])
def test_a_signal_from_outside_while_the_program_loads_is_its_exit_code(tmp_path, phase, sig, code):
    proc = start("run", "--duration", "5", "--out", "x.mcap", cwd=tmp_path)
    try:
        wait_for(lambda: proc.poll() is not None or LOADING[phase](proc.pid), 60, f"the {phase} phase")
        proc.send_signal(sig)
    finally:
        done = finish(proc)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == code, (done.stdout, done.stderr)
    assert f"stopped by {sig.name}" in done.stderr + done.stdout


def test_a_library_importer_keeps_its_own_handlers_and_gets_the_signal(tmp_path):
    (tmp_path / "sitecustomize.py").write_text(SIGNAL_AT_IMPORT)
    env = {
        **os.environ,
        "PYTHONPATH": str(tmp_path),
        "SIGNAL_AT": "puma_contact._runtime.compile_cache",
        "SIGNAL_NUMBER": "15",
    }
    code = "import signal; signal.signal(signal.SIGTERM, lambda *_: print('mine')); import puma_contact; print('on')"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["mine", "on"], (done.stdout, done.stderr)
