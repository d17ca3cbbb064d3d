"""The nominal model's closed form (robot/closed_form.py) against MuJoCo's passes, its reference.

Both evaluate the same sums in different orders, so they may differ by rounding only. Bound:
each value is a sum of products whose every term is at most S in size (S from the model's
own data: a body's mass times the square of the arm's reach plus its inertia's trace, and
so on per quantity), each path rounds each term at most K times on its way (the rotations
of three joints composed, a cross product, the sums over joints and bodies: about 30 on
either side), so |closed form - RNE| <= K eps S with K = 64. Measured over STATES at
numpy 2.4, MuJoCo 4.0.1: the worst difference was 0.035 of that bound (printed by
`worst_ratio`); a change of any one of the closed form's constant arrays by 1e-9 of its size makes
the difference exceed the bound thousands of times.
"""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact.experiment.loop import Experiment
from puma_contact.interfaces import Nominal
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import resolve

K = 64
EPS = np.finfo(float).eps
STATES = 300
Q_LOW = np.deg2rad([-160.0, -45.0, -225.0])
Q_HIGH = np.deg2rad([160.0, 225.0, 45.0])
CASES = [dict(), dict(dM=0.2, dC=0.2, dG=0.2), dict(motor_inertia=False)]


def scales(nominal: NominalModel) -> dict[str, float]:
    """S per quantity: reach R bounds every |c_k - p_j| and |tcp - p_j|."""
    cf = nominal.arrays.closed_form
    reach = np.linalg.norm(cf.pos, axis=1).sum() + max(np.linalg.norm(cf.com, axis=1).max(), np.linalg.norm(cf.tcp))
    dynamic = float((cf.mass * reach**2).sum() + np.trace(cf.inertia, axis1=1, axis2=2).sum())
    return dict(
        M=dynamic + float(cf.armature.max()),
        G=float(np.linalg.norm(cf.gravity) * cf.mass.sum() * reach),
        C=dynamic,  # times (sum |q'| + sum |v|)^2, the angular rates' bound
        tcp=float(reach),
    )


def worst_ratio(reference: NominalModel, closed: NominalModel, seed: int = 0) -> float:
    """The largest |closed form - RNE| / (K eps S) over STATES random states."""
    s = scales(reference)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(STATES):
        q, qd, v = rng.uniform(Q_LOW, Q_HIGH), rng.uniform(-3.0, 3.0, 3), rng.uniform(-3.0, 3.0, 3)
        rate = (np.abs(qd).sum() + np.abs(v).sum()) ** 2
        pairs = []
        for model in (reference, closed):
            model.update(q, qd)
            pairs.append(
                (
                    model.M.copy(),
                    model.G.copy(),
                    model.tcp.copy(),
                    model.jac.copy(),
                    model.coriolis(v),
                    model.coriolis_qd(),
                )
            )
        bounds = (s["M"], s["G"], s["tcp"], s["tcp"], s["C"] * rate, s["C"] * rate)
        for a, b, bound in zip(*pairs, bounds, strict=True):
            worst = max(worst, float(np.abs(a - b).max()) / (K * EPS * bound))
    return worst


@pytest.mark.parametrize("case", CASES, ids=["nominal", "uncertain", "no_motor_inertia"])
def test_closed_form_equals_the_rne_to_rounding(case):
    ratio = worst_ratio(NominalModel(**case), NominalModel(**case, method="closed_form"))
    print(f"worst |closed form - RNE| / (K eps S): {ratio:.3g}")
    assert ratio < 1.0


@pytest.mark.parametrize("field", ["axis", "rot", "pos", "mass", "com", "inertia", "armature", "gravity", "tcp"])
def test_the_check_fails_when_a_constant_changes_by_1e_9(field):
    reference, closed = NominalModel(), NominalModel(method="closed_form")
    cf = closed.arrays.closed_form
    value = getattr(cf, field) * (1.0 + 1e-9)
    closed.arrays = closed.arrays._replace(closed_form=cf._replace(**{field: value}))
    ratio = worst_ratio(reference, closed)
    print(f"{field} * (1 + 1e-9): worst ratio {ratio:.3g}")
    assert ratio > 10.0


@pytest.mark.parametrize("controller", ["arhfpc", "smc", "backstepping"])
def test_the_setting_runs_the_loop_on_the_closed_form(controller):
    """`nominal = "closed_form"` reaches the compiled loop, and its first 0.2 s agree with the
    RNE's to 1e-6 rad (tests/experiment/test_fast_path.py's bound for a changed float order)."""
    runs = {}
    for method in ("rne", "closed_form"):
        experiment = Experiment(resolve(overrides={"controller": controller, "duration": 0.2, "nominal": method}))
        assert experiment.controller.nominal.arrays.method == Nominal[method]
        runs[method] = experiment.simulate().arrays()
    assert np.abs(runs["closed_form"]["q"] - runs["rne"]["q"]).max() < 1e-6
    assert np.abs(runs["closed_form"]["tau"] - runs["rne"]["tau"]).max() < 1e-6 * 50
    assert not np.array_equal(runs["closed_form"]["tau_cmd"], runs["rne"]["tau_cmd"])  # not the RNE again
