"""Keep numba's on-disk cache of the compiled loop in step with the source.

numba checks only the timestamp of the file that defines a cached function, not of the
files its callees come from: after an edit of, say, saturation.py, the cached loop would
still run the old ADS. So the package keeps a hash of all its sources beside the cache and
drops the cached machine code when the hash changes. A fresh install has no cache at all.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_MARKER = _PACKAGE / "__pycache__" / "numba-sources.sha256"


def source_digest() -> str:
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_cache() -> None:
    """Delete numba's cached code under the package if any source changed since it was made."""
    try:
        digest = source_digest()
        if _MARKER.exists() and _MARKER.read_text() == digest:
            return
        for cached in _PACKAGE.rglob("__pycache__/*.nb[ic]"):
            cached.unlink(missing_ok=True)
        _MARKER.parent.mkdir(exist_ok=True)
        _MARKER.write_text(digest)
    except OSError:
        pass  # a read-only install: numba then caches elsewhere, or compiles each run
