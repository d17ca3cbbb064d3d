"""Where the package's data files live: the MJCF assets and the experiment TOML files.

An installed wheel carries them inside the package (see pyproject.toml); a source checkout
has them at the repository root. The installed copy wins.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent  # puma_contact/
_REPO = _PACKAGE.parent.parent


def _data_dir(name: str) -> Path:
    for base in (_PACKAGE, _REPO):
        if (base / name).is_dir():
            return base / name
    raise FileNotFoundError(f"data folder {name!r} not found in {_PACKAGE} or {_REPO}")


def assets_dir() -> Path:
    return _data_dir("assets")


def experiments_dir() -> Path:
    return _data_dir("experiments")
