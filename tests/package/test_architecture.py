"""The layers of the package (docs/architecture.md): every import points down, and no cycles.

Each module's imports of puma_contact are read from its source (also those inside
functions), so a lazy import cannot hide an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import puma_contact

PACKAGE = Path(puma_contact.__file__).resolve().parent
# Bottom to top; a part may import its own layer's modules only within itself.
LAYERS = {
    "_runtime": 0,
    "interfaces": 0,
    "plugins": 1,
    "robot": 1,
    "settings": 2,
    "plant": 3,
    "tasks": 3,
    "control": 4,
    "recording": 4,
    "experiment": 5,
    "grid": 6,
    "api": 7,
    "cli": 7,
    "__main__": 8,
}


def part_of(module: str) -> str:
    """The part (subpackage or top-level module) of a dotted puma_contact module name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    names = list(rel.parts)
    if names[-1] == "__init__":
        names.pop()
    return ".".join(names)


def imports(path: Path) -> set[str]:
    """The puma_contact modules (or names in them) that a source file imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("puma_contact")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("puma_contact"):
            if node.module == "puma_contact":  # `from puma_contact import x`: x is a part, or a name of the root
                found |= {f"puma_contact.{a.name}" if a.name in LAYERS else "puma_contact" for a in node.names}
            else:
                found.add(node.module)
    return found


def edges() -> list[tuple[str, str, str]]:
    """(importing module, its part, imported part) for every import between parts."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = module_name(path)
        mine = part_of(module)
        if mine == "__init__":
            continue  # the root: the version and the facade of docs/api.md, loaded lazily
        for target in imports(path):
            theirs = part_of(target)
            if theirs != mine and theirs != "__init__":
                out.append((module, mine, theirs))
    return out


def test_every_part_has_a_layer():
    parts = {part_of(module_name(p)) for p in PACKAGE.rglob("*.py")} - {"__init__"}
    assert parts == set(LAYERS), parts ^ set(LAYERS)


def test_at_most_four_modules_stand_at_the_top():
    """The rest live in parts (issue 23): the top holds the API, the settings and what every layer shares."""
    top = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__"))
    assert len(top) <= 4, top


def test_imports_point_down():
    upward = [(m, a, b) for m, a, b in edges() if LAYERS[b] >= LAYERS[a]]
    assert not upward, upward


@pytest.mark.parametrize("part", ["control", "recording", "plant", "tasks", "robot"])
def test_the_lower_parts_never_import_the_top(part):
    bad = [(m, b) for m, a, b in edges() if a == part and b in ("grid", "cli", "experiment", "api")]
    assert not bad, bad


def test_control_never_imports_the_recorders_or_the_plant():
    bad = [(m, b) for m, a, b in edges() if a == "control" and b in ("recording", "plant")]
    assert not bad, bad


def test_nothing_but_the_entry_point_imports_the_cli():
    importers = {m for m, _, b in edges() if b == "cli"}
    assert importers <= {"puma_contact.__main__"}, importers


def test_no_cycles_between_parts():
    graph: dict[str, set[str]] = {}
    for _, a, b in edges():
        graph.setdefault(a, set()).add(b)

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        for nxt in graph.get(start, ()):
            if nxt == goal or (nxt not in seen and reaches(nxt, goal, seen | {nxt})):
                return True
        return False

    cyclic = sorted(a for a in graph if reaches(a, a, {a}))
    assert not cyclic, cyclic


def module_imports(path: Path, modules: set[str]) -> set[str]:
    """The package modules a source file imports: `from a.b import c` names a.b.c if c is a module."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom) and node.module in modules:
            found |= {
                f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module for a in node.names
            }
    return found


def cycles_inside_parts(package: Path) -> list[list[str]]:
    """Each import circle among the modules of one part (a package's `__init__` included), once."""
    files = {module_name_in(package, p): p for p in sorted(package.rglob("*.py"))}
    graph = {
        m: {t for t in module_imports(p, set(files)) if t != m and part_of(t) == part_of(m) != "__init__"}
        for m, p in files.items()
    }
    found: list[list[str]] = []

    def walk(path: list[str]) -> None:
        for nxt in sorted(graph[path[-1]]):
            if nxt == path[0]:
                found.append(path)
            elif nxt not in path and nxt > path[0]:  # each circle once: from its smallest module
                walk([*path, nxt])

    for start in sorted(graph):
        walk([start])
    return found


def module_name_in(package: Path, path: Path) -> str:
    rel = path.relative_to(package.parent).with_suffix("")
    names = list(rel.parts)
    if names[-1] == "__init__":
        names.pop()
    return ".".join(names)


def test_no_cycles_inside_a_part():
    # The last one, recording/foxglove <-> recorder, opened when the topics moved to signals.py.
    assert cycles_inside_parts(PACKAGE) == []


def test_the_cycle_check_sees_a_circle_inside_a_part(tmp_path):
    """A circle of three modules of one part, one of its imports inside a function."""
    part = tmp_path / "puma_contact" / "recording"
    part.mkdir(parents=True)
    (tmp_path / "puma_contact" / "__init__.py").write_text("")
    (part / "__init__.py").write_text("")
    (part / "a.py").write_text("from puma_contact.recording import b\n")
    (part / "b.py").write_text("from puma_contact.recording.c import x\n")
    (part / "c.py").write_text("def f():\n    from puma_contact.recording.a import y\n")
    (part / "d.py").write_text("import puma_contact.recording.a\n")
    assert cycles_inside_parts(tmp_path / "puma_contact") == [
        ["puma_contact.recording.a", "puma_contact.recording.b", "puma_contact.recording.c"]
    ]


def test_the_checks_see_an_upward_import(tmp_path, monkeypatch):
    """The reader finds imports inside functions, so the rules above can fail."""
    source = tmp_path / "mod.py"
    source.write_text("def f():\n    from puma_contact.grid.compare import run_compare\n    import puma_contact.cli\n")
    assert imports(source) == {"puma_contact.grid.compare", "puma_contact.cli"}
