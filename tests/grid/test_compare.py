"""compare and sweep: the grid runs, its table comes from the recordings, figures exist."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import pytest
from conftest import cli

from puma_contact.experiment.metrics import compute_metrics
from puma_contact.grid.compare import GridOptions, run_compare, run_sweep
from puma_contact.recording.readback import read_recording
from puma_contact.settings import CHOICES, resolve

CONTROLLERS = list(CHOICES["controller"])
SCENARIOS = list(CHOICES["scenario"])


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    rows, table, figures = run_compare(CONTROLLERS, SCENARIOS, {"duration": 0.4}, folder, GridOptions(jobs=2), "test")
    return folder, rows, table, figures


def test_every_controller_in_every_scenario_completes(grid):
    """The CI smoke run: 4 controllers x 3 scenarios, short horizon, no fault."""
    _, rows, _, _ = grid
    assert {(r["controller"], r["scenario"]) for r in rows} == {(c, s) for c in CONTROLLERS for s in SCENARIOS}
    for r in rows:
        assert r["status"] == "completed", r
        assert math.isfinite(r["i_rse"]) and r["i_rse"] > 0


def test_table_cell_is_recomputed_from_its_recording(grid):
    folder, rows, _, _ = grid
    row = next(r for r in rows if r["controller"] == "arhfpc" and r["scenario"] == 2)
    rec = read_recording(folder / row["recording"])
    settings = resolve(overrides={"controller": "arhfpc", "scenario": 2, "duration": 0.4})
    again = compute_metrics(rec.rows, rec.layout, settings)
    assert again["i_rse"] == pytest.approx(row["i_rse"], rel=1e-12)
    with (folder / "table.csv").open() as f:
        cells = {(r["controller"], r["scenario"]): r for r in csv.DictReader(f)}
    assert float(cells[("arhfpc", "2")]["i_rse"]) == pytest.approx(again["i_rse"], rel=1e-12)


def test_scenarios_differ_where_they_should(grid):
    """PD uses no model: scenario 3 equals scenario 1; ARHFPC's model is scaled in scenario 3."""
    _, rows, _, _ = grid
    cell = {(r["controller"], r["scenario"]): r for r in rows}
    assert cell[("pd", 3)]["i_rse"] == cell[("pd", 1)]["i_rse"]
    assert cell[("arhfpc", 3)]["i_rse"] != cell[("arhfpc", 1)]["i_rse"]
    assert cell[("pd", 2)]["i_rse"] != cell[("pd", 1)]["i_rse"]


def test_table_and_figures_are_written(grid):
    folder, _, table, figures = grid
    assert (folder / "table.md").read_text() == table
    assert "I_RSE (68)" in table and "| arhfpc |" in table
    names = {p.name for p in figures}
    for s in SCENARIOS:
        for kind in ("tracking", "joint_errors", "control_effort", "force", "force_error", "d_estimate", "rbf_weights"):
            assert f"{kind}_s{s}.png" in names
    for p in figures:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(folder.glob(".*.tmp*"))


def test_sweep_writes_csv_and_figures(tmp_path):
    rows, figures = run_sweep("d_scale", [0.0, 0.5], ["pd", "smc"], {"duration": 0.3}, tmp_path, GridOptions(jobs=2))
    assert [(r["controller"], r["value"]) for r in rows] == [("pd", 0.0), ("smc", 0.0), ("pd", 0.5), ("smc", 0.5)]
    assert (tmp_path / "sweep_d_scale.csv").exists()
    assert all(p.exists() for p in figures) and len(figures) >= 5
    assert rows[0]["i_rse"] != rows[2]["i_rse"]


def test_no_figures_writes_the_tables_and_recordings_only(tmp_path):
    """--no-figures (GridOptions.figures): what the other grid tests that do not look at the
    figures use, so it must leave the rest of a grid's output as it is."""
    proc = cli(
        "compare", "--no-figures", "--controllers", "pd", "--scenarios", "1", "--duration", "0.2", "--jobs", "1",
        "--out", "c", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "0 figures and 1 recordings" in proc.stdout
    assert "--no-figures" not in (tmp_path / "c" / "table.md").read_text()  # how it ran, not what it computed
    written = sorted(p.name for p in (tmp_path / "c").iterdir() if not p.name.startswith("."))  # not the grid's lock
    assert written == ["results.csv", "s1_pd.mcap", "table.csv", "table.md"]
    assert "| pd |" in (tmp_path / "c" / "table.md").read_text()
    sweep = tmp_path / "s"
    rows, figures = run_sweep("d_scale", [0.0, 0.5], ["pd"], {"duration": 0.2}, sweep, GridOptions(figures=False))
    assert figures == [] and [r["status"] for r in rows] == ["completed", "completed"]
    assert sorted(p.suffix for p in sweep.iterdir() if not p.name.startswith(".")) == [".csv"] * 2 + [".mcap"] * 2


def test_compare_cli_rejects_unknown_controller(tmp_path):
    proc = cli("compare", "--controllers", "pd,foo", "--out", str(tmp_path / "c"))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "--controllers" in proc.stderr


def test_compare_can_save_an_rrd_per_run(tmp_path):
    import warnings

    from rerun.chunk import RrdReader

    folder = tmp_path / "c"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "puma_contact",
            "compare",
            "--no-figures",
            "--controllers",
            "pd,smc",
            "--scenarios",
            "1",
            "--duration",
            "0.3",
            "--rerun-save",
            "--out",
            str(folder),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    for name in ("s1_pd", "s1_smc"):
        assert (folder / f"{name}.mcap").exists()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            chunks = RrdReader(str(folder / f"{name}.rrd")).stream().to_chunks()
        assert sum(c.num_rows for c in chunks if c.entity_path == "/signals/joint1/error" and not c.is_static) == 300
