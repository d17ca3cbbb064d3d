"""The table of controller kinds (interfaces.KIND_TABLE, each row naming its module;
control/kinds.py) and the choices (interfaces.py): one declaration each, and every list
that names them, every field, section, default, sign and search range of a kind, and the
compiled dispatch are derived from it."""

from __future__ import annotations

import dataclasses
from importlib import import_module
from pathlib import Path
from typing import get_type_hints

import numpy as np
import pytest

from puma_contact import plugins
from puma_contact.control import CONTROLLERS, arhfpc, compiled, make_controller, smc, state
from puma_contact.control.kinds import KINDS
from puma_contact.control.parts.saturation import saturate
from puma_contact.control.state import (
    FORCE_CMD,
    INTEGRAL,
    KI,
    KP,
    ControllerParams,
    ControllerState,
    SharedParams,
    SharedState,
)
from puma_contact.interfaces import KIND_TABLE, TUNE_RANGE, ControllerKind, Measurement, names
from puma_contact.recording.signals import Layout
from puma_contact.settings import (
    CHOICES,
    NON_NEGATIVE,
    POSITIVE,
    SECTIONS,
    ControlSettings,
    resolve,
    resolve_sources,
    search_space,
)
from puma_contact.tasks.tasks import Reference


def test_every_kind_has_one_row_in_id_order():
    assert [row.kind for row in KINDS] == list(ControllerKind)
    assert [(kind.name, int(kind)) for kind in ControllerKind] == [(row.name, i) for i, row in enumerate(KIND_TABLE)]
    assert [m.__name__ for m in compiled.MODULES] == [row.module for row in KIND_TABLE]


def dispatched(function) -> list[tuple[int | None, object]]:
    """(kind id, function) that a generated dispatch calls, in the order it tests the ids,
    then (None, the function it calls for any other id)."""
    names_ = function.py_func.__globals__
    source = compiled.SOURCES[next(k for k in compiled.SOURCES if function.py_func.__name__ == f"kind_{k}")]
    ids = [int(line.split("==")[1].split(":")[0]) for line in source.splitlines() if "==" in line]
    assert [f"THIS_{kind}" for kind in ids] == [k for k in names_ if k.startswith("THIS_")]
    return [(kind, names_[f"THIS_{kind}"]) for kind in ids] + [(None, names_["END"])]


def test_the_dispatch_calls_each_kinds_functions_in_table_order():
    modules = list(enumerate(compiled.MODULES))
    assert dispatched(compiled.kind_law) == [(i, m.law) for i, m in modules] + [(None, compiled._no_law)]
    advance = [(i, m.advance) for i, m in modules if hasattr(m, "advance")]
    assert dispatched(compiled.kind_advance) == [*advance, (None, compiled._no_advance)]
    internals = [(i, m.write_internals) for i, m in modules if hasattr(m, "write_internals")]
    assert dispatched(compiled.kind_internals) == [*internals, (None, compiled._shared_internals)]
    assert [i for i, _ in internals] == [0, 2]  # ARHFPC's and SMC's; PD and backstepping record the shared ones
    assert all(hasattr(m, "write_internals") == hasattr(m, "INTERNALS") for _, m in modules)
    assert "ControllerKind" not in Path(compiled.__file__).read_text()  # no kind is named in the tick


def test_controller_params_are_the_shared_fields_then_each_kinds_own_in_table_order():
    own = [field for module in compiled.MODULES for field in module.Params._fields]
    assert ControllerParams._fields == SharedParams._fields + tuple(own)
    assert ControllerParams.__module__ == "puma_contact.control.state"


def test_controller_state_is_the_shared_fields_then_each_kinds_own_in_table_order():
    own = [field for module in compiled.MODULES if hasattr(module, "State") for field in module.State._fields]
    assert ControllerState._fields == SharedState._fields + tuple(own)
    assert "s" in own and "weights" in own  # SMC's and ARHFPC's states are their own, not shared
    assert not {"s", "weights", "alpha"} & set(SharedState._fields)


@pytest.mark.parametrize(("name", "nodes"), [("arhfpc", 5), ("pd", 0)])
def test_a_states_shape_is_its_annotation(name, nodes):
    """ARHFPC's network state is (joints, RBF nodes); a baseline has no nodes, so it is empty."""
    ctrl = make_controller(resolve(overrides={"controller": name, "arhfpc.rbf_nodes": 5}))
    assert isinstance(ctrl.state, ControllerState)
    assert ctrl.state.weights.shape == ctrl.state.weight_rate.shape == (3, nodes)
    assert ctrl.state.features.shape == (nodes,)
    assert ctrl.state.z.shape == (12,) and ctrl.state.x1_err.shape == (3,)
    assert ctrl.state.arhfpc_work.shape == (len(arhfpc.W), 3) and ctrl.state.smc_work.shape == (len(smc.W), 3)
    assert ctrl.state.flags.shape == (2,) and ctrl.state.force.shape == (7,)


@pytest.mark.parametrize("record", ["Params", "State"])
def test_a_field_two_kinds_declare_is_refused(monkeypatch, record):
    smc = KIND_TABLE[2]
    monkeypatch.setattr(state, "KIND_TABLE", (smc, smc._replace(name="smc_again")))
    taken = {"Params": "ks1, ks2", "State": "s, smc_work"}[record]
    with pytest.raises(TypeError, match=rf"puma_contact\.control\.smc\.{record}: the fields {taken} are another"):
        state._record.__wrapped__(f"Controller{record}")


def test_a_kind_without_params_is_refused_and_one_without_a_state_has_none(monkeypatch):
    """Every kind declares `Params`; `State` only a kind with states of its own (PD has none)."""
    pd = KIND_TABLE[1]
    assert not hasattr(import_module(pd.module), "State")
    monkeypatch.setattr(state, "KIND_TABLE", (pd, pd._replace(name="bare", module="puma_contact.control.parts.hybrid")))
    with pytest.raises(AttributeError, match="Params"):
        state._record.__wrapped__("ControllerParams")
    assert state._record.__wrapped__("ControllerState")[0]._fields == SharedState._fields


@pytest.mark.parametrize("row", KIND_TABLE, ids=lambda row: row.name)
def test_a_kinds_section_defaults_signs_and_search_range_are_its_row(row):
    settings, sources = resolve_sources(overrides={"controller": row.name})
    section = SECTIONS[row.name]
    assert get_type_hints(ControlSettings)[row.name] is section
    assert [(f.name, f.type) for f in dataclasses.fields(section)] == [(g.key, g.hint) for g in row.gains]
    for gain in row.gains:
        key = f"{row.name}.{gain.key}"
        assert (key in POSITIVE, key in NON_NEGATIVE) == (gain.sign == "> 0", gain.sign == ">= 0"), key
        if gain.default is None:
            assert sources[key] == "preset", key
        else:
            default = list(gain.default) if isinstance(gain.default, tuple) else gain.default
            assert (settings[row.name][gain.key], sources[key]) == (default, "default"), key
    tuned = [f"{row.name}.{g.key}" for g in row.gains if g.tune] + list(row.tune_also)
    assert [(r.key, r.low, r.high) for r in search_space(settings, {})] == [(key, *TUNE_RANGE) for key in tuned]


def test_the_controller_lists_are_the_table():
    expected = tuple(row.name for row in KINDS)
    assert tuple(CONTROLLERS) == expected
    assert CHOICES["controller"] == expected
    assert plugins.BUILT_IN == expected
    for row in KINDS:
        assert CONTROLLERS[row.name] is row.cls
        assert row.cls.name == row.name and row.cls.kind == row.kind
        assert row.cls.internal_groups == row.internals


@pytest.mark.parametrize("row", KINDS, ids=lambda row: row.name)
def test_the_internals_land_where_the_kind_declares_them(row):
    """The generated offsets: each group of the internals row holds the state it names."""
    ctrl = make_controller(resolve(overrides={"controller": row.name, "task": "paper_joint"}))
    q, qd = np.array([0.1, -0.6, 0.4]), np.array([0.02, -0.01, 0.03])
    ref = Reference(q + 0.001, qd - 0.005, np.array([0.5, -0.2, 0.1]), np.zeros(3), 30.0)
    for k in range(5):
        tau = ctrl.compute(Measurement(0.001 * k, q + 0.001 * k, qd, 25.0 + k), ref)
        ctrl.advance(saturate(tau, np.full(3, 5.0)))  # low limits: the ADS theta moves
    groups = Layout(row.internals).split(ctrl.internals()[None, :])
    st = ctrl.state
    state_of = {
        "x1_err": lambda: st.x1_err,
        "x1_err_rate": lambda: st.x1_err_rate,
        "x2_err": lambda: st.x2_err,
        "v": lambda: st.v,
        "d_hat": lambda: st.d_hat,
        "theta": lambda: st.theta,
        "s": lambda: st.s,
        "network": lambda: st.network,
        "force_cmd": lambda: st.force[FORCE_CMD],
        "force_integral": lambda: st.force[INTEGRAL],
        "kp": lambda: st.force[KP],
        "ki": lambda: st.force[KI],
        "w_norm": lambda: np.linalg.norm(st.weights, axis=1),
        "tau_a": lambda: ctrl.params.ka * st.theta,
        "basis_max": lambda: st.features.max(),
    }
    assert set(groups) <= set(state_of)
    for name, values in groups.items():
        np.testing.assert_allclose(values[0], state_of[name](), rtol=1e-12, err_msg=name)
        # A value of its own, not an untouched zero (the basis underflows to 0 while the
        # filter's v' is large in the first ticks, and so does the network's output).
        assert np.all(values != 0.0) or name in ("network", "basis_max"), name


def test_choice_names_are_the_setting_values():
    assert names(ControllerKind) == ("arhfpc", "pd", "smc", "backstepping")
    assert CHOICES["arhfpc.observer"] == ("mdo", "standard")
    assert CHOICES["force_pi.anti_windup"] == ("none", "clamp", "conditional")
