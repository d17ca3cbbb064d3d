"""The plate_sweep task asks joint 2 for about its whole 50 N m at full reach.

The static torque G2 + (J^T (0, 0, lambda_d))_2 there is 50.15 N m. That bounds what any
controller can do only a little: with joint 2 at exactly its limit the arm still presses
about 19.7 N, so the limit explains about 0.3 N of force error, not the larger errors of the
comparison (docs/results.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import resolve
from puma_contact.tasks.tasks import make_task, static_holding_torque


def test_holding_20_n_at_full_reach_needs_a_little_more_than_joint_2_can_give():
    s = resolve()
    task = make_task(s)
    far = static_holding_torque(task, NominalModel(), task.max_reach)
    near = static_holding_torque(task, NominalModel(), task.min_reach)
    limit = s["torque_limit"][1]
    assert far[1] > limit > near[1]
    assert 0.0 < far[1] - limit < 1.0  # by a little: 50.15 N m


def test_holding_torque_is_gravity_plus_the_push():
    s = resolve()
    task = make_task(s)
    nom = NominalModel()
    torque = static_holding_torque(task, nom, 0.45)
    q2, q3 = task.arm.inverse(0.45, task.height)
    nom.update(np.array([0.0, float(q2), float(q3)]), np.zeros(3))
    assert np.allclose(torque, nom.G + 20.0 * nom.jac[2])


def test_with_joint_2_at_its_limit_the_arm_still_presses_about_19_7_n():
    """At the far reach, joint 2 at exactly +50 N m holds G2 + lambda J_z2 = 50: the static
    force it can give is lambda = (50 - G2) / J_z2, about 19.7 N of the 20 N asked."""
    s = resolve()
    task, nom = make_task(s), NominalModel()
    q2, q3 = task.arm.inverse(task.max_reach, task.height)
    nom.update(np.array([0.0, float(q2), float(q3)]), np.zeros(3))
    force = (s["torque_limit"][1] - nom.G[1]) / nom.jac[2, 1]
    assert 19.3 < force < 20.0
    assert force == pytest.approx(20.0 - (static_holding_torque(task, nom, task.max_reach)[1] - 50.0) / nom.jac[2, 1])
