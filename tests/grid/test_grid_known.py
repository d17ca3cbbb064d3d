"""The grid with known answers: --resume reruns a deleted or cut recording; --repeat's spread is
statistics.stdev; the tables are recomputed here from results.csv, not by the code that wrote them."""

from __future__ import annotations

import csv
import math
import statistics
import subprocess
from pathlib import Path

import pytest
from conftest import cli

# Diagnostics column header -> results.csv key (as this test expects the table).
DIAGNOSTIC_COLUMNS = {
    "I_RSE": "i_rse",
    "I_RSE joint part [rad]": "i_rse_joint",
    "I_RSE force part [N]": "i_rse_force",
    "RMS e1 [rad]": "rms_e1",
    "RMS e2 [rad]": "rms_e2",
    "RMS e3 [rad]": "rms_e3",
    "saturated ticks [%]": "saturation_share",
    "ticks at a joint stop [%]": "limit_share",
    "RMS d - d^ [rad/s]": "observer_rms",
    "time lost [s]": "contact_lost_time",
}


def compare(folder: Path, *args: str) -> subprocess.CompletedProcess:
    proc = cli("compare", "--out", str(folder), *args)
    assert proc.returncode == 0, proc.stderr
    return proc


def results(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open() as f:
        return list(csv.DictReader(f))


def markdown_tables(text: str) -> list[list[dict[str, str]]]:
    """Every Markdown table in the text, as rows of header -> cell."""
    tables, lines = [], text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in lines[i].strip("|").split("|")]
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(dict(zip(header, (c.strip() for c in lines[i].strip("|").split("|")), strict=True)))
                i += 1
            tables.append(rows)
        else:
            i += 1
    return tables


def mean_spread(values: list[float]) -> str:
    """The table's entry for repeats: the mean to 4 and the sample standard deviation to 2 digits."""
    if any(math.isnan(v) for v in values):
        return "n/a"  # no spread is shown beside a value that is not there
    return f"{statistics.mean(values):.4g} ± {statistics.stdev(values):.2g}"


def test_resume_reruns_a_deleted_and_a_cut_recording_only(tmp_path):
    folder = tmp_path / "grid"
    args = (
        "--controllers",
        "pd,smc,backstepping",
        "--scenarios",
        "1",
        "--duration",
        "0.2",
        "--jobs",
        "1",
        "--no-figures",
    )
    compare(folder, *args)
    first = results(folder)
    assert [r["controller"] for r in first] == ["pd", "smc", "backstepping"]
    (folder / "s1_pd.mcap").unlink()
    cut = folder / "s1_smc.mcap"
    data = cut.read_bytes()
    cut.write_bytes(data[:-40])  # inside the summary section, after the /run/status message
    kept = (folder / "s1_backstepping.mcap").stat().st_mtime_ns
    compare(folder, *args, "--resume")
    again = results(folder)
    assert [r["controller"] for r in again] == ["backstepping", "pd", "smc"]  # the trusted row, then the reruns
    assert (folder / "s1_pd.mcap").exists()
    assert cut.read_bytes()[-8:] == b"\x89MCAP0\r\n" and len(cut.read_bytes()) == len(data)
    assert (folder / "s1_backstepping.mcap").stat().st_mtime_ns == kept
    assert again[1]["i_rse"] == first[0]["i_rse"] and again[2]["i_rse"] == first[1]["i_rse"]  # the same runs again


@pytest.fixture(scope="module")
def repeated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("repeat") / "grid"
    compare(
        folder, "--controllers", "pd,smc", "--scenarios", "1,2", "--duration", "0.3", "--repeat", "3", "--jobs", "2"
    )
    return folder, results(folder)


def test_repeats_use_seeds_1_to_3_and_differ(repeated):
    _, rows = repeated
    assert len(rows) == 12
    pd1 = [r for r in rows if r["controller"] == "pd" and r["scenario"] == "1"]
    assert sorted(r["repeat"] for r in pd1) == ["0", "1", "2"]
    assert len({r["i_rse"] for r in pd1}) == 3  # seeded phases give three different runs


def test_i_rse_table_is_mean_and_sample_stdev_of_results_csv(repeated):
    folder, rows = repeated
    i_rse_table = markdown_tables((folder / "table.md").read_text())[0]
    assert [r["controller"] for r in i_rse_table] == ["pd", "smc", "ideal tracker"]
    for line in i_rse_table[:2]:
        for scenario in ("1", "2"):
            values = [
                float(r["i_rse"]) for r in rows if r["controller"] == line["controller"] and r["scenario"] == scenario
            ]
            assert line[f"scenario {scenario}"] == mean_spread(values)
            # the population deviation would differ at 2 digits
            assert f"{statistics.pstdev(values):.2g}" != f"{statistics.stdev(values):.2g}"


def test_diagnostics_table_is_recomputed_from_results_csv(repeated):
    folder, rows = repeated
    diagnostics = markdown_tables((folder / "table.md").read_text())[1]
    assert len(diagnostics) == 6  # 2 controllers and the ideal tracker, 2 scenarios
    for line in diagnostics:
        if line["controller"] == "ideal tracker":
            continue
        group = [r for r in rows if r["controller"] == line["controller"] and r["scenario"] == line["scenario"]]
        assert len(group) == 3
        for header, key in DIAGNOSTIC_COLUMNS.items():
            scale = 100.0 if header.endswith("[%]") else 1.0  # shares are in % in the table
            assert line[header] == mean_spread([scale * float(r[key]) for r in group]), (header, line)
