"""cli/parser.py: the help and the grid defaults name what settings.CHOICES and the table of
kinds declare, so a new choice or kind shows up in --help without an edit of the parser."""

from __future__ import annotations

import pytest

from puma_contact import settings
from puma_contact.cli.parser import build_parser
from puma_contact.plugins import BUILT_IN


def options(command: str) -> dict[str, object]:
    """The options of one command: flag -> argparse action."""
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return {flag: action for action in sub.choices[command]._actions for flag in action.option_strings}


@pytest.mark.parametrize("setting", ["scenario", "task", "hybrid"])
def test_the_run_help_lists_each_setting_s_choices(setting):
    shown = " | ".join(str(v) for v in settings.CHOICES[setting])
    assert options("run")[f"--{setting}"].help.startswith(f"{shown} (default: ")


def test_a_grid_runs_every_built_in_kind_and_scenario_by_default():
    compare = options("compare")
    assert compare["--controllers"].default.split(",") == list(BUILT_IN)
    assert compare["--scenarios"].default.split(",") == [str(s) for s in settings.CHOICES["scenario"]]
    assert options("sweep")["--controllers"].default.split(",") == list(BUILT_IN)


def test_a_grid_s_backends_and_figure_formats_come_from_grid():
    from puma_contact.grid import BACKENDS, FORMATS

    for command in ("compare", "sweep", "tune"):
        assert options(command)["--backend"].help.startswith(" | ".join(BACKENDS))
    assert options("compare")["--figure-format"].metavar == "|".join(FORMATS)
