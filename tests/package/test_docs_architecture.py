"""docs/architecture.md quotes the code: each fenced block whose first line is `# PATH` must
appear, word for word and line for line, in that file of the repository."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^( *)```(?:python|toml)\n(.*?)^\1```$", re.M | re.S)


def quotes(text: str) -> list[tuple[str, str]]:
    """(path, quoted lines) of each fenced block that names its file on its first line."""
    found = []
    for match in FENCE.finditer(text):
        block = textwrap.dedent(match.group(2))
        first, _, body = block.partition("\n")
        if first.startswith("# ") and "/" in first:
            found.append((first[2:].strip(), body))
    return found


def is_excerpt(body: str, source: str) -> bool:
    """Whether the lines of `body` are consecutive lines of `source` (indentation kept)."""
    want, have = body.rstrip("\n").split("\n"), source.split("\n")
    return any(have[i : i + len(want)] == want for i in range(len(have) - len(want) + 1))


QUOTES = quotes((ROOT / "docs" / "architecture.md").read_text())


def test_the_worked_example_quotes_every_place_a_kind_is_declared():
    """A kind is its module and its row (issue 23): the example quotes the whole module."""
    assert {path for path, _ in QUOTES} >= {
        "src/puma_contact/interfaces.py",
        "src/puma_contact/control/pd.py",
        "src/puma_contact/control/compiled.py",
    }
    module = [body for path, body in QUOTES if path == "src/puma_contact/control/pd.py"]
    assert module == [(ROOT / "src/puma_contact/control/pd.py").read_text()]


@pytest.mark.parametrize(("path", "body"), QUOTES, ids=[p for p, _ in QUOTES])
def test_a_quote_is_in_its_file(path, body):
    assert is_excerpt(body, (ROOT / path).read_text()), f"{path} no longer holds:\n{body}"


def test_a_changed_line_is_no_excerpt():
    source = "a = 1\nb = 2\nc = 3\n"
    assert is_excerpt("b = 2\nc = 3\n", source)
    assert not is_excerpt("b = 2\nc = 4\n", source)
    assert not is_excerpt("a = 1\nc = 3\n", source)
