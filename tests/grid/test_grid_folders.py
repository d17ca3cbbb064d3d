"""grid/folders.py: where a grid or a tune writes, checked before any run starts; through the
command line, bad folders exit 2 with one line and leave nothing behind."""

from __future__ import annotations

import pytest
from conftest import cli

from puma_contact.grid.folders import grid_folder, open_folder, tune_folder
from puma_contact.recording.outputs import LOCK_NAME
from puma_contact.settings import SettingsError


def test_a_grid_folder_with_files_needs_force_or_resume(tmp_path):
    (tmp_path / "old.mcap").write_text("")
    with pytest.raises(SettingsError, match="the folder is not empty"):
        grid_folder(str(tmp_path), "compare", force=False, resume=False)
    assert grid_folder(str(tmp_path), "compare", force=True, resume=False) == tmp_path
    assert grid_folder(str(tmp_path), "compare", force=False, resume=True) == tmp_path


def test_a_lock_alone_leaves_a_folder_empty_and_a_file_is_no_folder(tmp_path):
    (tmp_path / LOCK_NAME).write_text("")
    assert grid_folder(str(tmp_path), "sweep", force=False, resume=False) == tmp_path
    with pytest.raises(SettingsError, match="is a file, expected a folder"):
        grid_folder(str(tmp_path / LOCK_NAME), "sweep", force=False, resume=False)


def test_the_default_folder_is_new_under_recordings(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    folder = grid_folder(None, "compare", force=False, resume=False)
    assert folder.parent.name == "recordings" and folder.name.startswith("compare_")
    assert not folder.exists()  # checked, not created


def test_a_tune_resumes_only_its_study_and_starts_only_in_an_empty_folder(tmp_path):
    with pytest.raises(SettingsError, match="holds no tune study"):
        tune_folder(str(tmp_path), "pd", resume=True, study_file="study.db")
    (tmp_path / "study.db").write_text("")
    assert tune_folder(str(tmp_path), "pd", resume=True, study_file="study.db") == tmp_path
    with pytest.raises(SettingsError, match=r"holds a tune study \(study.db\); use --resume"):
        tune_folder(str(tmp_path), "pd", resume=False, study_file="study.db")


def test_an_open_folder_is_locked_against_a_second_grid(tmp_path):
    folder = tmp_path / "grid"
    with open_folder(folder):
        assert (folder / LOCK_NAME).exists()
        with pytest.raises(SettingsError, match="in use by another grid"):
            open_folder(folder)


def test_compare_into_a_full_folder_exits_2_with_one_line(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    proc = cli("compare", "--controllers", "pd", "--scenarios", "1", "--out", tmp_path, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"puma-contact: error: --out {tmp_path}: the folder is not empty (use --force to overwrite, --resume to go on)"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]
