"""Issue 14: the Python API (docs/api.md) for real: runs, recordings, grids, the docs' example."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import puma_contact
from puma_contact.settings import SettingsError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DOCS = EXAMPLES.parent / "docs"


def test_run_returns_the_result_and_writes_only_when_asked(tmp_path):
    r = puma_contact.run({"wall.k_e": 300.0}, controller="pd", duration=0.3)
    assert r.status == "completed" and r.settings["wall"]["k_e"] == 300.0 and r.ticks == 300
    a = r.arrays()
    assert a["t"].shape == (300,) and a["q"].shape == (300, 3)
    assert not list(tmp_path.iterdir())
    recorded = puma_contact.run({"wall.k_e": 300.0}, controller="pd", duration=0.3, out=tmp_path / "r.mcap")
    rec = puma_contact.read_recording(tmp_path / "r.mcap")
    assert rec.complete and rec.settings["wall.k_e"] == 300.0
    # The same settings give the same run, in memory and read back from the file.
    assert np.array_equal(rec.arrays()["force"], a["force"]) and np.array_equal(recorded.arrays()["tau"], a["tau"])
    with pytest.raises(SettingsError, match=r"--out|exists"):
        puma_contact.run(controller="pd", duration=0.3, out=tmp_path / "r.mcap")


def test_bad_setting_raises_a_settings_error_naming_it():
    with pytest.raises(SettingsError, match=r"unknown setting 'wall\.ke' \(did you mean wall\.k_e\?\)"):
        puma_contact.run({"wall.ke": 3.0})


def test_grid_from_python(tmp_path):
    rows, figures = puma_contact.run_sweep(
        "d_scale", [0.0], ["pd"], {"duration": 0.3}, tmp_path, puma_contact.GridOptions(jobs=1)
    )
    assert rows[0]["status"] == "completed" and figures


def test_the_docs_give_grid_options_as_the_class_declares_them():
    """docs/api.md's GridOptions row: every field with its default, in order."""
    import dataclasses

    fields = ", ".join(
        f"{f.name}={f.default!r}".replace("'", '"') for f in dataclasses.fields(puma_contact.GridOptions)
    )
    assert f"| `GridOptions({fields})` |" in (DOCS / "api.md").read_text()


def test_docs_example_plots_two_settings(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "force_two_settings.py"), "0.5", "f.png"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
