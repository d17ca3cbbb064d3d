"""A grid's (or a tune's) output folder, and when a command may write there: its default
name, the checks made before any run starts (not a file, empty unless overwritten or
resumed), and the lock that keeps a second grid out while one runs. Messages name the
command line's options (`--out`, `--force`, `--resume`)."""

from __future__ import annotations

import time
from pathlib import Path

from puma_contact.recording.outputs import LOCK_NAME, FolderLock, check_path, make_folder
from puma_contact.settings import SettingsError


def default_folder(name: str) -> Path:
    """recordings/<name>_<local time>: a new folder per command."""
    return Path("recordings") / f"{name}_{time.strftime('%Y%m%d-%H%M%S')}"


def _checked(out: str | None, name: str) -> Path:
    folder = Path(out) if out is not None else default_folder(name)
    check_path("--out", folder)
    check_path("--out", folder / "x")
    if folder.exists() and not folder.is_dir():
        raise SettingsError(f"--out {folder}: is a file, expected a folder")
    return folder


def _holds_files(folder: Path) -> bool:
    return folder.exists() and any(p.name != LOCK_NAME for p in folder.iterdir())


def grid_folder(out: str | None, kind: str, force: bool, resume: bool) -> Path:
    """The grid's output folder, checked (not created: that waits until every check passed)."""
    folder = _checked(out, kind)
    if _holds_files(folder) and not (force or resume):
        raise SettingsError(f"--out {folder}: the folder is not empty (use --force to overwrite, --resume to go on)")
    return folder


def tune_folder(out: str | None, controller: str, resume: bool, study_file: str) -> Path:
    """A tune's output folder, checked: --resume needs its study, a new tune an empty folder."""
    folder = _checked(out, f"tune_{controller}")
    has_study = (folder / study_file).exists()
    if resume and not has_study:
        raise SettingsError(f"--resume: {folder} holds no tune study ({study_file})")
    if not resume and _holds_files(folder):
        what = f"holds a tune study ({study_file})" if has_study else "is not empty"
        raise SettingsError(f"--out {folder}: {what}; use --resume to continue it, or another folder")
    return folder


def open_folder(folder: Path) -> FolderLock:
    """Create the folder and lock it: a second grid (or --resume) on it exits 2."""
    make_folder("--out", folder)
    return FolderLock(folder)
