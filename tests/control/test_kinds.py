"""The table of controller kinds (control/kinds.py) and the choices (interfaces.py): one
declaration each, and every list that names them is derived from it."""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact import plugins
from puma_contact.control import CONTROLLERS, make_controller
from puma_contact.control.kinds import KINDS
from puma_contact.control.parts.saturation import saturate
from puma_contact.control.state import FORCE_CMD, INTEGRAL, KI, KP
from puma_contact.interfaces import ControllerKind, Measurement, names
from puma_contact.recording.signals import Layout
from puma_contact.settings import CHOICES, resolve
from puma_contact.tasks.tasks import Reference


def test_every_kind_has_one_row_in_id_order():
    assert [row.kind for row in KINDS] == list(ControllerKind)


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
