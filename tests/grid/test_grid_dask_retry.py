"""Issue 25 item 9: on Dask, a run that raised was retried (`retries=1`), the retry met the
first attempt's recording, and 'OutputError: ... exists' replaced the real error as the
row's reason. A real LocalCluster on loopback, a real plugin in its worker processes."""

from __future__ import annotations

import csv
import os

import pytest
from conftest import cli_process

from puma_contact.recording.readback import read_recording

# The first reset (when the controller is built) passes; the run's own reset, after its
# recording was claimed, raises. Each attempt leaves a line in ATTEMPTS, whichever process.
_PLUGIN = """
import os
from puma_contact.control.base import HybridController


class RaisesInTheRun(HybridController):
    def position_law(self, meas, ref):
        return -100.0 * self.x1_err - 10.0 * self.x1_err_rate

    def reset(self):
        self._resets = getattr(self, "_resets", 0) + 1
        if self._resets > 1:
            with open(os.environ["ATTEMPTS"], "a") as f:
                f.write("attempt\\n")
            raise RuntimeError("boom in the run")
        super().reset()
"""


def test_a_run_that_raises_on_dask_keeps_its_first_error_and_its_recording(tmp_path):
    pytest.importorskip("dask.distributed")
    site = tmp_path / "site"
    info = site / "raising_plugin-0.1.0.dist-info"
    info.mkdir(parents=True)
    (site / "raising_plugin.py").write_text(_PLUGIN)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: raising-plugin\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(
        "[puma_contact.controllers]\nraises_in_run = raising_plugin:RaisesInTheRun\n"
    )
    attempts, out = tmp_path / "attempts", tmp_path / "grid"
    env = dict(
        os.environ, ATTEMPTS=str(attempts), PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])
    )
    args = ["compare", "--controllers", "raises_in_run", "--scenarios", "1", "--duration", "0.2"]
    args += ["--backend", "dask", "--scheduler", "local:1", "--out", str(out)]
    proc = cli_process(*args, cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    with (out / "results.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["status"] == "lost" and row["reason"] == "RuntimeError: boom in the run", row
    assert attempts.read_text() == "attempt\n"  # one attempt: nothing retried onto its recording
    status = read_recording(out / row["recording"]).status  # the first attempt's, closed by it
    assert status is not None and status["status"] == "error", status
