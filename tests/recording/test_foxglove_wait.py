"""Issue 26: `run --foxglove-serve-wait` starts the run when the first Foxglove client has
subscribed, so that a client sees it from its first tick. A real client on loopback."""

from __future__ import annotations

import asyncio
import signal
import subprocess
import sys
from pathlib import Path

from test_foxglove_live import _listen, free_port

from puma_contact.cli import FOXGLOVE_PORT, _rerun_targets, build_parser
from puma_contact.recording.readback import read_recording


def _start(folder: Path, port: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "puma_contact", "run", "--controller", "pd", "--duration", "2",
         "--foxglove-serve", str(port), "--foxglove-serve-wait", "--out", "f.mcap"],
        cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _waiting_line(proc: subprocess.Popen) -> str:
    """The first line on stderr (the run prints nothing there before it)."""
    assert proc.stderr is not None
    return proc.stderr.readline()


def test_the_run_starts_when_the_first_client_subscribes(tmp_path):
    port = free_port()
    proc = _start(tmp_path, port)
    try:
        line = _waiting_line(proc)
        assert line == f"waiting for a Foxglove client at ws://127.0.0.1:{port} (Ctrl-C to stop)\n"
        assert len(read_recording(tmp_path / "f.mcap").rows) == 0  # nothing has run yet
        _channels, got = asyncio.run(_listen(f"ws://127.0.0.1:{port}", seconds=120))
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert f"serving live to Foxglove at ws://127.0.0.1:{port}" in out
    recorded = read_recording(tmp_path / "f.mcap").messages["/joint_states"]
    assert len(recorded) == 2000
    assert got["/joint_states"] == recorded  # every tick from the first, as recorded


def test_a_stop_while_waiting_ends_the_run_at_its_start(tmp_path):
    port = free_port()
    proc = _start(tmp_path, port)
    try:
        assert _waiting_line(proc).startswith("waiting for a Foxglove client")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "status: interrupted" in out
    assert len(read_recording(tmp_path / "f.mcap").rows) == 0


def test_the_wait_alone_serves_on_foxglove_s_default_port():
    targets = _rerun_targets(build_parser().parse_args(["run", "--foxglove-serve-wait"]))
    assert (targets.foxglove_port, targets.foxglove_wait) == (FOXGLOVE_PORT, True) == (8765, True)
