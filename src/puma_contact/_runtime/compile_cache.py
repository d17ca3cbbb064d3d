"""Where numba keeps the package's compiled code: a folder keyed by the hash of its sources.

numba checks only the file that defines a cached function, not the files its callees come
from: after an edit of, say, saturation.py, a cached loop would still run the old ADS. So
every cache location of the package's functions (NUMBA_CACHE_DIR, the install's
__pycache__, the per-user cache, else a temporary folder) is a subfolder named by the hash
of all the package's sources: code compiled from other sources is never found. A damaged
cache entry is discarded and compiled again, and a read-only install with an unwritable
HOME caches in a temporary folder, each with one line on stderr.

The hooks go into numba's caching module as numba imports it, so `import puma_contact`
itself stays free of numba.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.machinery
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

_PACKAGE = Path(__file__).resolve().parent.parent  # this file is in puma_contact/_runtime/
_CACHING = "numba.core.caching"
_TAG = "puma_contact-"  # a cache folder of ours: _TAG + the first 16 hex digits of the digest
PLUGIN_KEY = "__puma_contact_plugin_key__"  # a function's attribute: the key of the plugin code it runs
_said: set[str] = set()  # the notices printed in this process (each at most once)


def _module_file(name: str) -> Path | None:
    """The file of package module `name` (dotted, from the package root), if there is one."""
    base = _PACKAGE.joinpath(*name.split(".")[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


# An import statement starts a line: its text, with its parenthesised names. Parsing these
# alone, not the whole files, spares about 0.2 s of every run's start.
_IMPORT_TEXT = re.compile(rb"^[ \t]*(?:import|from)[ \t][^\n(]*(?:\([^)]*\))?[^\n]*", re.M)


def _import_statements(source: bytes) -> list[ast.stmt]:
    """The import statements of a module's source (the nodes that matter; others may come
    along). Text that only looks like one, such as a docstring's line, does not parse: then
    the whole file is parsed and walked, so that no import is ever missed."""
    try:
        return [node for text in _IMPORT_TEXT.findall(source) for node in ast.parse(text.strip()).body]
    except SyntaxError:
        return [node for node in ast.walk(ast.parse(source)) if isinstance(node, ast.stmt)]


def _imports(path: Path) -> set[Path]:
    """The package's files that `path` imports, anywhere in it (a function's own imports too)."""
    parts = ["puma_contact", *path.relative_to(_PACKAGE).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    here = parts if path.name == "__init__.py" else parts[:-1]
    found: set[Path] = set()
    for node in _import_statements(path.read_bytes()):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            start = ".".join(here[: len(here) - node.level + 1]) if node.level else ""
            module = ".".join(filter(None, (start, node.module or "")))
            names = [module] + [f"{module}.{alias.name}" for alias in node.names]
        for name in names:
            # a dotted import runs every package on its way: puma_contact.a.b runs a/__init__ too
            pieces = name.split(".")
            for i in range(2, len(pieces) + 1):
                if pieces[0] == "puma_contact" and (file := _module_file(".".join(pieces[:i]))):
                    found.add(file)
    return found


@functools.cache
def compiled_sources() -> list[Path]:
    """The files whose code compiled functions can reach: those that import numba, and what
    they import from the package, transitively. The command line, the grids and the
    recording's writers are outside it, so editing them keeps the compiled cache."""
    files = sorted(_PACKAGE.rglob("*.py"))
    todo = [f for f in files if re.search(rb"^\s*(import numba|from numba)", f.read_bytes(), re.M)]
    seen = set(todo)
    while todo:
        for file in _imports(todo.pop()) - seen:
            seen.add(file)
            todo.append(file)
    return sorted(seen)


@functools.cache
def source_digest() -> str:
    digest = hashlib.sha256()
    for path in compiled_sources():
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _notice(key: str, text: str) -> None:
    if key not in _said:
        _said.add(key)
        print(f"puma-contact: {text}", file=sys.stderr, flush=True)


def cache_roots() -> list[tuple[Path, bool]]:
    """(folder, is a temporary fallback) in the order numba itself prefers them."""
    from numba.core import config
    from numba.misc.appdirs import AppDirs

    cache_dir = getattr(config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
    roots = [Path(cache_dir)] if cache_dir else []
    roots += [_PACKAGE / "__pycache__", Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)]
    return [(root, False) for root in roots] + [
        (Path(tempfile.gettempdir()) / f"puma_contact-numba-{os.getuid()}", True)
    ]


def _folder(root: Path) -> Path:
    return root / f"{_TAG}{source_digest()[:16]}"


@functools.cache
def _prune_in_tree() -> None:
    """The install's own cache, once per process: drop the folders of other sources, and the
    flat files of numba's default locator (from before the folders)."""
    keep = _folder(_PACKAGE / "__pycache__")
    for old in keep.parent.glob(f"{_TAG}*"):
        if old != keep:
            shutil.rmtree(old, ignore_errors=True)
    for cached in _PACKAGE.rglob("__pycache__/*.nb[ic]"):
        cached.unlink(missing_ok=True)


def _patch(caching: ModuleType) -> None:
    """Put the source-keyed locator first, and make a damaged entry a recompile."""
    if any(cls.__name__ == "SourceKeyedLocator" for cls in caching.CacheImpl._locator_classes):
        return  # patched already

    class SourceKeyedLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):  # type: ignore[name-defined]
        def __init__(self, py_func: Any, py_file: str, root: Path | None) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self.uncached = root is None  # no folder could be written: nothing is cached
            self.notice = ""  # said at the first compile, so that --version stays quiet
            # The loop specialised for a compiled plugin (experiment/plugin_loop.py) and the
            # plugin's own functions (control/plugin_compiled.py) run code from outside the
            # package: a folder of their own, keyed by that code as well.
            plugin = getattr(py_func, PLUGIN_KEY, None)
            sub = Path("plugins", plugin) if plugin else Path(py_file).resolve().parent.relative_to(_PACKAGE)
            self._cache_path = str(_folder(root or Path(tempfile.gettempdir())) / sub)

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not (hasattr(py_func, PLUGIN_KEY) or Path(py_file).resolve().is_relative_to(_PACKAGE)):
                return None  # not ours: numba's own locators
            for root, temporary in cache_roots():
                self = cls(py_func, py_file, root)
                try:
                    self.ensure_cache_path()
                except OSError:
                    continue
                if root == _PACKAGE / "__pycache__":
                    _prune_in_tree()
                if temporary:
                    self.notice = f"no writable cache folder for compiled code; using {root}"
                return self
            self = cls(py_func, py_file, None)
            self.notice = "no writable cache folder for compiled code; compiling it in every run"
            return self

    original_load, original_save = caching.Cache.load_overload, caching.Cache.save_overload

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        locator = self._impl.locator
        if not isinstance(locator, SourceKeyedLocator):
            return original_load(self, sig, target_context)
        if locator.notice:
            _notice("cache folder", locator.notice)
        if locator.uncached:
            return None
        try:
            return original_load(self, sig, target_context)
        except Exception as exc:  # unpickling garbage raises nearly anything
            base = self._impl.filename_base
            for stale in Path(self._cache_path).glob(f"{base}.*"):
                stale.unlink(missing_ok=True)
            _notice(
                "damaged", f"discarded a damaged compile cache entry ({base}: {type(exc).__name__}); compiling again"
            )
            return None

    def save_overload(self: Any, sig: Any, data: Any) -> None:
        locator = self._impl.locator
        if not (isinstance(locator, SourceKeyedLocator) and locator.uncached):
            original_save(self, sig, data)

    caching.Cache.load_overload = load_overload
    caching.Cache.save_overload = save_overload
    caching.CacheImpl._locator_classes.insert(0, SourceKeyedLocator)


class _PatchOnImport:
    """Finds numba's caching module with the normal finders and patches it once executed (a
    meta path finder and loader by protocol: importlib.abc costs 20 ms at every start)."""

    def find_spec(self, name: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if name != _CACHING:
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        self._loader = spec.loader
        spec.loader = self  # type: ignore[assignment]  # a Loader by protocol
        return spec

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        _patch(module)


def install() -> None:
    """Patch numba's caching now if numba is loaded, else as soon as it is."""
    if _CACHING in sys.modules:
        _patch(sys.modules[_CACHING])
    elif not any(isinstance(f, _PatchOnImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _PatchOnImport())
