"""The typed sections of settings.py: every gain table a section of its own (one per
controller kind, derived from interfaces.ControllerKind), all of a run's built once."""

from __future__ import annotations

import dataclasses
from typing import get_origin, get_type_hints

import pytest

from puma_contact.experiment.loop import Experiment
from puma_contact.interfaces import ControllerKind, names
from puma_contact.settings import GAIN_TABLES, ControlSettings, control_settings, resolve, section

SECTIONS = get_type_hints(ControlSettings)


def test_control_settings_types_force_pi_and_one_table_per_controller_kind():
    tables = {name for name, hint in SECTIONS.items() if dataclasses.is_dataclass(hint)}
    assert GAIN_TABLES == ("force_pi", *names(ControllerKind))
    assert tables == set(GAIN_TABLES)
    assert not [name for name, hint in SECTIONS.items() if hint is dict or get_origin(hint) is dict]


@pytest.mark.parametrize("table", GAIN_TABLES)
def test_each_section_has_a_field_per_key_of_its_table(table):
    settings = resolve()
    built = getattr(control_settings(settings), table)
    assert [f.name for f in dataclasses.fields(built)] == list(settings[table])
    for key, value in settings[table].items():
        assert getattr(built, key) == (tuple(value) if isinstance(value, list) else value)


def test_a_section_is_frozen_and_refuses_a_table_of_other_keys():
    with pytest.raises(dataclasses.FrozenInstanceError):
        control_settings(resolve()).pd.kp = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="PdSettings"):
        section(SECTIONS["pd"], {"kp": 1.0})


def test_an_experiment_hands_each_part_the_sections_it_built():
    exp = Experiment(resolve(overrides={"controller": "pd", "pd.kp": 123.0, "recording.view_rate": 200.0}))
    assert exp.sections.control.pd.kp == 123.0 and exp.controller.params.pd_kp == 123.0
    assert exp.sections.recording.view_every == 5
    assert exp.plant.torque_limit.tolist() == list(exp.sections.plant.torque_limit)
