"""Issue 25 item 14: `--rerun-serve` grew by about 1 MB RSS per simulated second, the gRPC
server keeping the whole stream for viewers that join late (Rerun's default bound is 1 GiB).
The bound is `--rerun-serve-memory` (256 MiB by default). Here it is set small, and the real
`rerun` binary joins late on loopback: it gets only the newest part of the stream."""

from __future__ import annotations

import numpy as np
import pytest
from rerun_helpers import Rrd, communicate_or_dump, dumping_run, free_port, join_as_viewer, wait_for_port

EXIT_USAGE = 2
MS = 1_000_000  # ns


@pytest.fixture
def work(tmp_path):
    return tmp_path


def test_a_late_viewer_gets_only_what_the_memory_bound_keeps(work):
    port, client_port = free_port(), free_port()
    # 20 s at 4 physics steps a tick: the stream outgrows 2 MiB (about 0.5 MB per simulated
    # second) well before the viewer joins, at 60 %, and the run has seconds left for it to.
    args = ["run", "--duration", "20", "--dt", "0.00025", "--set", "d_scale=0", "--out", "M.mcap"]
    run = dumping_run(*args, "--rerun-serve", str(port), "--rerun-serve-memory", "2", cwd=work)
    client = None
    try:
        wait_for_port(port, run, timeout=120)
        for line in run.stderr:  # bounded: the run ends, and stderr with it
            if line.startswith("progress: 60 %"):
                break
        late = work / "late.rrd"
        client = join_as_viewer(port, late, client_port)
        out, err = communicate_or_dump(run, timeout=240)
        assert run.returncode == 0 and "status: completed" in out, err[-2000:]
        client.communicate(timeout=60)  # it stops when the stream disconnects
        assert client.returncode == 0
    finally:
        for p in (run, client):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()
    t, _ = Rrd(late).scalars("/signals/joint2/error")
    # The newest part, to the end; without the bound the server kept it all, from t = 0.
    assert t[0] > 4_000 * MS, t[0]  # 2 MiB kept at the join (12 s): about the last 4 s
    np.testing.assert_array_equal(t, np.arange(t[0] // MS, 20_000) * MS)  # from there, every tick
    print(f"the late viewer got t = {t[0] / 1e9:.3f} to 19.999 s, {late.stat().st_size} bytes")


def test_the_memory_bound_is_a_whole_number_of_mib_and_needs_rerun_serve(work):
    from conftest import cli_process

    for extra, needle in [
        (["--rerun-serve", str(free_port()), "--rerun-serve-memory", "0"], "--rerun-serve-memory 0: a whole number"),
        (["--rerun-serve-memory", "4"], "--rerun-serve-memory: only with --rerun-serve"),
    ]:
        proc = cli_process("run", "--duration", "0.1", *extra, cwd=work)
        assert proc.returncode == EXIT_USAGE, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr, proc.stderr
        assert list(work.iterdir()) == []
