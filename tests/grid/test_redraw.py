"""`compare --resume` on a finished folder redraws its tables and figures without running
anything again, faulted runs included (a fault is a result): how a folder made by an older
version gets the new format (issue 26)."""

from __future__ import annotations

import subprocess
from pathlib import Path

from conftest import cli

ARGS = ("compare", "--controllers", "pd,backstepping", "--scenarios", "1", "--duration", "2.2")
ARGS += ("--set", "preset=contact", "--jobs", "2")


def compare(folder: Path, *more: str) -> subprocess.CompletedProcess:
    proc = cli(*ARGS, "--out", str(folder), *more)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_resume_on_a_finished_folder_redraws_without_running(tmp_path):
    folder = tmp_path / "c"
    compare(folder)
    status = (folder / "table.csv").read_text()
    assert ",fault," in status  # backstepping pushes the plate to its stop at t = 1.89 s
    recordings = {p.name: p.stat().st_mtime_ns for p in folder.glob("*.mcap")}
    (folder / "table.md").write_text("an older version's table\n")
    (folder / "force_s1.png").unlink()
    again = compare(folder, "--resume")
    assert "resume: 2 of 2 runs already done" in again.stdout, again.stdout
    assert {p.name: p.stat().st_mtime_ns for p in folder.glob("*.mcap")} == recordings  # nothing ran again
    table = (folder / "table.md").read_text()
    assert table.startswith("Command: `puma-contact compare --controllers pd,backstepping --scenarios 1 --duration 2.2")
    assert "--resume" not in table and "--out" not in table and "--jobs" not in table
    assert (folder / "force_s1.png").exists()
