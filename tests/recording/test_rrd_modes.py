"""Every .rrd the command line writes gets the mode an .mcap gets, 0666 & ~umask (issue 25,
item 14): run --rerun-save, replay --save (written under a temporary name and renamed) and
compare --rerun-save, with --force too."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import cli

UMASK = 0o002  # not the usual 022, so that a fixed 0644 would fail as well as mkstemp's 0600


@pytest.fixture
def umask():
    old = os.umask(UMASK)
    yield 0o666 & ~UMASK
    os.umask(old)


def _mode(path: Path) -> str:
    return oct(path.stat().st_mode & 0o777)


def test_run_and_replay_rrd_files_have_the_mcap_mode(tmp_path, umask):
    r = cli("run", "--duration", "0.2", "--out", "a.mcap", "--rerun-save", "a.rrd", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for force in ((), ("--force",)):
        r = cli("replay", "a.mcap", "--save", "b.rrd", *force, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert _mode(tmp_path / "b.rrd") == oct(umask)
    assert {p.name: _mode(p) for p in tmp_path.iterdir()} == {n: oct(umask) for n in ("a.mcap", "a.rrd", "b.rrd")}


def test_compare_rrd_files_have_the_mcap_mode(tmp_path, umask):
    r = cli(
        "compare", "--no-figures", "--controllers", "pd", "--scenarios", "1", "--duration", "0.2", "--jobs", "1",
        "--rerun-save", "--out", str(tmp_path / "g"),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    files = [p for p in (tmp_path / "g").rglob("*") if p.suffix in (".mcap", ".rrd")]
    assert {p.suffix for p in files} == {".mcap", ".rrd"}
    assert {_mode(p) for p in files} == {oct(umask)}
