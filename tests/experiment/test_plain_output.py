"""The summary and the tables speak plainly (issue 26): shares in %, the hint keeps the run,
the note on a controller without a model, the actuated joints in `info`."""

from __future__ import annotations

from conftest import cli

from puma_contact.experiment.summary import without_disturbance
from puma_contact.grid.compare import DIAGNOSTICS, MODEL_FREE, PERCENT, compare_table, sweep_table
from puma_contact.settings import resolve


def _row(controller: str, scenario: int, share: float = 0.25) -> dict:
    row = {key: 1.5 for key, _ in DIAGNOSTICS}
    row.update(controller=controller, scenario=scenario, status="completed", reason="", contact_lost=False)
    row.update({key: share for key in PERCENT})
    return row


def test_shares_are_in_percent_in_the_compare_and_sweep_tables():
    table = compare_table([_row("pd", 1, 0.25)], "test")
    header = next(line for line in table.splitlines() if line.startswith("| controller | scenario |"))
    cells = next(line for line in table.splitlines() if line.startswith("| pd | 1 |"))
    values = dict(zip(header.split(" | "), cells.split(" | "), strict=True))
    assert values["saturated ticks [%]"] == "25" and values["ticks at a joint stop [%]"] == "25"
    sweep = sweep_table([dict(_row("pd", 1, 0.5), value=0.1)], "d_scale")
    assert "saturation_share [%]" in sweep and "| 50 |" in sweep


def test_the_model_free_note_comes_from_the_kinds_and_the_scenarios():
    assert MODEL_FREE == {"pd"}  # control/kinds.py: PD's law (61) reads no nominal model
    settings = {s: resolve(scenario=s) for s in (1, 2, 3)}
    rows = [_row(c, s) for c in ("arhfpc", "pd") for s in (1, 2, 3)]
    table = compare_table(rows, "test", settings=settings)
    note = next(line for line in table.splitlines() if line.startswith("Note: "))
    assert note.startswith("Note: pd uses no nominal model M0, C0, G0")
    assert "model error (7) of scenario 3" in note and "its scenario 3 rows equal its scenario 1 rows" in note
    # Without a model-free controller, or without a scenario with a model error: no note.
    assert "Note: " not in compare_table([r for r in rows if r["controller"] == "arhfpc"], "test", settings=settings)
    two = {s: settings[s] for s in (1, 2)}
    assert "Note: " not in compare_table([r for r in rows if r["scenario"] != 3], "test", settings=two)


def test_the_hint_keeps_the_config_scenario_controller_and_overrides():
    s = resolve(scenario=3, config="table", overrides={"controller": "pd", "duration": 5.0})
    hint = without_disturbance(s, {"controller": "pd", "scenario": 3, "config": "table", "duration": 5.0})
    assert hint == ("puma-contact run --config table --scenario 3 --controller pd --set duration=5 --set d_scale=0")
    # ARHFPC's is shown with its contact preset, unless the user chose a preset.
    assert without_disturbance(resolve()).endswith("--controller arhfpc --set d_scale=0 --set preset=contact")
    chosen = without_disturbance(resolve(overrides={"preset": "paper"}), {"preset": "paper"})
    assert chosen.endswith("--set preset=paper --set d_scale=0")


def test_info_says_which_joints_are_actuated():
    proc = cli("info")
    assert proc.returncode == 0, proc.stderr
    assert "robot: a PUMA 560; 3 of its 6 joints are actuated (joint1-joint3), its wrist (link4, link5, link6)" in (
        proc.stdout
    )
