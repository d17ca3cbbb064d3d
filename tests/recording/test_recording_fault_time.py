"""Issue 25 item 5: the time a run whose recording could not be written reports. The sinks'
thread runs behind the loop, so the block that failed to write is not where the loop was; the
report once gave the failed block's first time ("at t=0.000 s" after 3 s simulated). It now
gives the last row on disk and how far the loop simulated. A real file-size rlimit
(`ulimit -f`), a real MCAP read back."""

from __future__ import annotations

import re
import resource

import pytest
from conftest import cli_process

from puma_contact.recording.readback import read_recording

EXIT_FAULT = 3


def _limit(size: int):
    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return preexec


@pytest.mark.parametrize(
    "size, rows",
    [(200 * 1024, 0), (1500 * 1024, 2000)],  # the header fits, no block does; two 1000-tick blocks fit
    ids=["no-block", "two-blocks"],
)
def test_a_write_failure_reports_the_last_row_on_disk_and_the_simulated_time(tmp_path, size, rows):
    target = tmp_path / "f.mcap"
    proc = cli_process(
        "run", "--duration", "5", "--set", "d_scale=0", "--out", str(target),
        cwd=tmp_path, preexec_fn=_limit(size), timeout=300,
    )  # fmt: skip
    assert proc.returncode == EXIT_FAULT, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    status = next(line for line in proc.stdout.splitlines() if line.startswith("status: "))
    simulated = float(re.search(r"^simulated ([\d.]+) s in", proc.stdout, re.M).group(1))
    recording = read_recording(target)  # what was flushed before the failure
    assert len(recording.rows) == rows
    if rows:
        last = float(recording.arrays()["t"][-1])
        expected = f"recorded to t={last:.3f} s, simulated to t={simulated:.3f} s)"
    else:
        expected = f"no row recorded, simulated to t={simulated:.3f} s)"
    assert status == f"status: fault (writing the recording failed (File too large): {expected}", status
