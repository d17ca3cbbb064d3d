"""Output files that two writers can never share, and the lock of a grid's folder.

A file is claimed with O_EXCL (a second writer gets FileExistsError at once, not after its
run), or written under a temporary name in the same folder and linked into place: unlike a
rename, a link fails when the target exists. `replace=True` (the --force options) renames
instead, which swaps the file atomically: a reader never sees half of it.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import tempfile
from pathlib import Path
from typing import BinaryIO

from puma_contact.settings import SettingsError

LOCK_NAME = ".puma-contact.lock"
_UMASK = os.umask(0)  # the umask at import: the fallback where /proc does not tell it
os.umask(_UMASK)


def umask() -> int:
    """The process's umask now, read without setting it (setting it, even for a moment,
    would give a file another thread creates meanwhile the wrong mode)."""
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1], 8) for line in f if line.startswith("Umask:"))
    except (OSError, StopIteration, ValueError, IndexError):
        return _UMASK


class OutputError(SettingsError):
    """An output cannot be created where it was asked for (exit 2, one line)."""


def describe(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def check_path(option: str, path: Path) -> None:
    """A path that can name a new file: not empty, not a folder, every part short enough."""
    if str(path) in ("", "."):
        raise OutputError(f"{option} {str(path)!r}: give a file name")
    folder = existing_ancestor(path.parent)
    limit = os.pathconf(folder, "PC_NAME_MAX")
    # The temporary names beside the file add up to 24 characters.
    for part in path.parts:
        if len(os.fsencode(part)) > limit - 24:
            raise OutputError(f"{option} {path}: the name {part[:20]}... is longer than {limit - 24} bytes")


def existing_ancestor(folder: Path) -> Path:
    """The nearest folder at or above `folder` that exists (where space and rights are checked)."""
    folder = Path(os.path.abspath(folder))
    while not folder.exists():
        folder = folder.parent
    return folder


def check_new_file(option: str, path: Path, force: bool) -> None:
    """Before a run: the file may be created (its folder exists or can be made) and is not taken."""
    check_path(option, path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder, expected a file name")
    if path.exists() and not force:
        raise OutputError(f"{option} {path}: the file exists (use --force to overwrite)")
    base = existing_ancestor(path.parent)
    if not base.is_dir():
        raise OutputError(f"{option} {path}: cannot create the folder ({base} is not a folder)")
    if not os.access(base, os.W_OK):
        raise OutputError(f"{option} {path}: the folder {base} is not writable")


def free_bytes(folder: Path) -> int:
    return shutil.disk_usage(existing_ancestor(folder)).free


def make_folder(option: str, folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {folder}: cannot create the folder ({describe(exc)})") from None


def temporary_file(path: Path, suffix: str) -> tuple[int, Path]:
    """A new temporary file beside `path` (fd, name), with the mode open() would give it
    (0666 & ~umask), not mkstemp's 0600: it is renamed into place as `path`."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.fchmod(fd, 0o666 & ~umask())
    return fd, Path(tmp)


def open_exclusive(option: str, path: Path, force: bool) -> BinaryIO:
    """Open a new file for writing that no other writer holds.

    Without force an existing file is an OutputError, also when another writer created it a
    moment ago. With force a fresh file is swapped in by rename, so a reader of the old one
    keeps all of it."""
    try:
        if not force:
            return open(path, "xb")
        fd, tmp = temporary_file(path, ".new")
        os.replace(tmp, path)
        return os.fdopen(fd, "wb")
    except FileExistsError:
        raise OutputError(f"{option} {path}: the file exists (another writer?; use --force to overwrite)") from None
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot create the file ({describe(exc)})") from None


def temporary_beside(path: Path, suffix: str) -> Path:
    """An empty file with a unique name in path's folder, with open()'s permissions, for a
    writer that gives it its name at the end (link_into_place)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.fchmod(fd, 0o666 & ~_UMASK)
    os.close(fd)
    return Path(tmp)


def write_new(path: Path, data: bytes, replace: bool = False) -> None:
    """Write a whole file under a temporary name, then link it into place (rename with replace).

    A crash never leaves a half file at `path`; without replace an existing file is an
    OutputError and is left as it is."""
    fd, tmp = temporary_file(path, ".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            link_into_place(tmp, path, replace)
        except FileExistsError:
            raise OutputError(f"{path}: the file exists (another writer?; use --force to overwrite)") from None
    finally:
        tmp.unlink(missing_ok=True)


def link_into_place(tmp: Path, path: Path, replace: bool) -> None:
    """Give a finished temporary file its name: renamed over `path` with replace, else linked
    (FileExistsError if `path` exists; the caller removes `tmp`)."""
    if replace:
        os.replace(tmp, path)
    else:
        os.link(tmp, path)


class FolderLock:
    """An exclusive lock on a grid's output folder, held until `close` (a `with` block's end)
    or the end of the process.

    flock locks belong to the open file, which worker processes inherit: the folder stays
    locked while any of them lives, also when the main process was killed."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK_NAME
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"--out {folder}: cannot write into the folder ({describe(exc)})") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise OutputError(f"--out {folder}: the folder is in use by another grid (pid {holder})") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def close(self) -> None:
        """Unlock (once): a command that ran in a process that goes on, such as a notebook's."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
