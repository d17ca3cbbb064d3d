"""The command line in real processes of their own, for tests that check what only a process
shows (a kill, a signal, two writers at once): start one, finish it within a time limit, and
read its one error line."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

EXIT_USAGE, EXIT_FAULT = 2, 3


def start(*args: str, cwd: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "puma_contact", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def finish(proc: subprocess.Popen, timeout: float = 120.0) -> subprocess.CompletedProcess:
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def all_at_once(commands: list[tuple[str, ...]], cwd: Path) -> list[subprocess.CompletedProcess]:
    procs = [start(*c, cwd=cwd) for c in commands]
    return [finish(p) for p in procs]


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single stderr line of a stopped or rejected command; progress lines are not errors."""
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("progress: ")]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def rejected(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == EXIT_USAGE, (proc.stdout, proc.stderr)
    line = one_error_line(proc)
    for needle in needles:
        assert needle in line, line


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)
