"""Issue 25, items 13 and 14: experiment files and --set values that once gave a traceback or
were read as something else. Each case is one line naming the setting and exit 2."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import cli

EXIT_USAGE = 2


def rejected(proc, *needles: str) -> str:
    assert proc.returncode == EXIT_USAGE, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("puma-contact: error: "), proc.stderr[-2000:]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


CONTENTS = {
    # 5000 nested arrays and 2000 nested inline tables: tomllib and flatten recurse once per level
    "arrays": ("duration = " + "[" * 5000 + "]" * 5000 + "\n", "too deeply"),
    "tables": ("x = " + "{a = " * 2000 + "1" + "}" * 2000 + "\n", "too deeply"),
    "utf16": ("\ufeffduration = 1\n".encode("utf-16-le"), "not UTF-8"),  # starts with \xff\xfe
}


@pytest.mark.parametrize("name", CONTENTS)
def test_a_config_file_that_cannot_be_read_is_one_line(tmp_path, name):
    content, needle = CONTENTS[name]
    path = tmp_path / f"{name}.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    rejected(cli("settings", "--config", str(path), cwd=tmp_path), str(path), needle)


def test_a_config_that_is_no_regular_file_says_what_it_is(tmp_path):
    os.mkfifo(tmp_path / "fifo.toml")
    (tmp_path / "folder.toml").mkdir()
    for path, kind in (
        (tmp_path / "folder.toml", "a folder"),
        (tmp_path / "fifo.toml", "a FIFO"),  # reading one would wait for a writer forever
        (Path("/dev/zero"), "a device"),  # reading it would never end
        (Path("/dev/null"), "a device"),
    ):
        line = rejected(cli("settings", "--config", str(path), cwd=tmp_path), kind)
        assert "no such file" not in line


@pytest.mark.parametrize("raw", ["0x10", "1_0", "0o7", "0b1"])
def test_a_number_on_the_command_line_is_plain_decimal(tmp_path, raw):
    rejected(cli("settings", "--set", f"d_scale={raw}", cwd=tmp_path), f"d_scale={raw}", "decimal")
