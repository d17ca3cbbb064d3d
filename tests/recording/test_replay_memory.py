"""Issue 25 item 14: `replay` read the whole recording into memory (its messages, then its
rows) before logging it: a 104 MB recording peaked at 2.3x its size in RSS, a 2.49 GB one at
6.2 GB. It now reads chunk by chunk. Real recordings, a real replay process, its peak RSS
from the kernel (wait4's ru_maxrss)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import cli

from puma_contact.recording.readback import read_recording, stream_recording

MIB = 2**20


def _recording(folder, seconds: int):
    path = folder / f"r{seconds}.mcap"
    proc = cli("run", "--controller", "pd", "--duration", str(seconds), "--set", "d_scale=0", "--out", str(path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay-memory")
    return _recording(folder, 10), _recording(folder, 150)  # about 7 and 100 MB


def _replay_peak(path) -> int:
    """Peak RSS in bytes of `puma-contact replay PATH --save ...` (Linux: ru_maxrss in KiB)."""
    out = path.with_suffix(".rrd")
    proc = subprocess.Popen(
        [sys.executable, "-m", "puma_contact", "replay", str(path), "--save", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode == 0 and out.stat().st_size > 0
    return usage.ru_maxrss * 1024


def test_replay_memory_does_not_grow_with_the_recording(recordings):
    small, big = recordings
    growth = _replay_peak(big) - _replay_peak(small)
    extra = big.stat().st_size - small.stat().st_size
    # Read whole, the rows alone (70 float64 a tick) are about 1.5x the file: the old replay
    # grew by 2.5x the extra size. Chunk by chunk it grows by a few MiB, far below a quarter.
    print(f"peak RSS growth {growth / MIB:.1f} MiB for {extra / MIB:.1f} MiB more recording")
    assert growth < extra / 4, (growth / MIB, extra / MIB)


def test_the_streamed_rows_are_the_rows(recordings):
    small, _ = recordings
    whole, streamed = read_recording(small), stream_recording(small)
    import numpy as np

    blocks = list(streamed.blocks())
    assert len(blocks) > 1 and all(len(b) <= 1000 for b in blocks)
    np.testing.assert_array_equal(np.concatenate(blocks), whole.rows)
    assert (streamed.ticks, streamed.t_last) == (len(whole.rows), whole.rows[-1, whole.layout["t"]][0])
    assert (streamed.status, streamed.complete, streamed.metadata) == (whole.status, whole.complete, whole.metadata)
