"""The run metrics (EXPERIMENT.md section 9) on small hand-made rows, answers worked out by hand.

The rows are 0.5 s apart (control_period 0.5 in the metrics' settings), so a handful of rows
spans both sides of metrics.transient = 2 s, metrics.contact_grace = 1 s and
metrics.settle_hold = 1 s. Errors are uneven, so a mean and an RMS differ, and some commanded
torques exceed the limits [50, 50, 30] N m, so commanded and applied torques differ.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from puma_contact.experiment.metrics import MetricsAccumulator, compute_metrics, force_window_note
from puma_contact.recording.signals import BASE_GROUPS, Layout
from puma_contact.settings import metrics_settings, resolve

LAYOUT = Layout(BASE_GROUPS + (("d_hat", 3),))
PERIOD = 0.5  # s between the hand-made rows
LIMIT = np.array([50.0, 50.0, 30.0])

#        t    joint error e (rad)   force (N, desired 20)   tau_cmd (N m)      at_limit  d - d^
TABLE = [
    (0.0, (0.0, 9.0, 12.0), 0.0, (10.0, -80.0, 5.0), 0, (3.0, 0.0, 0.0)),
    (0.5, (0.3, 0.0, 0.4), 21.2, (50.0, 0.0, -30.0), 0, (0.0, 0.0, 0.0)),
    (1.0, (15.0, 0.0, 0.0), 0.0, (-60.0, 20.0, 0.0), 2, (0.0, 0.0, 0.0)),
    (1.5, (0.0, 0.0, 0.0), 24.0, (0.0, 0.0, 31.0), 0, (0.0, 0.0, 0.0)),
    (2.0, (0.0, 4.0, 0.0), 17.0, (1.0, 1.0, 1.0), 0, (0.0, 0.0, 4.0)),
    (2.5, (0.0, 0.0, 1.2), 20.5, (1.0, 1.0, 1.0), 0, (0.0, 0.0, 0.0)),
    (3.0, (0.6, 0.0, 0.0), 19.2, (1.0, 1.0, 1.0), 1, (0.0, 0.0, 0.0)),
    (3.5, (0.0, 0.0, 0.0), 21.0, (1.0, 1.0, 1.0), 0, (0.0, 0.0, 0.0)),
]


def metric_settings(**metrics: float) -> dict:
    s = resolve()
    s["control_period"] = PERIOD
    s["metrics"] = dict(s["metrics"], **metrics)
    return s


def make_rows(table: list[tuple]) -> np.ndarray:
    rows = np.zeros((len(table), LAYOUT.width))
    q_d = np.array([0.1, -0.2, 0.3])  # a nonzero desired pose: the error is q - q_d
    for row, (t, e, force, tau_cmd, at_limit, obs_err) in zip(rows, table, strict=True):
        row[LAYOUT["t"]] = t
        row[LAYOUT["q_d"]] = q_d
        row[LAYOUT["q"]] = q_d + np.array(e)
        row[LAYOUT["force"]] = force
        row[LAYOUT["force_d"]] = 20.0
        row[LAYOUT["tau_cmd"]] = tau_cmd
        row[LAYOUT["tau"]] = np.clip(tau_cmd, -LIMIT, LIMIT)
        row[LAYOUT["at_limit"]] = at_limit
        row[LAYOUT["d"]] = np.array([1.0, 2.0, 3.0]) + np.array(obs_err)
        row[LAYOUT["d_hat"]] = [1.0, 2.0, 3.0]
    return rows


def force_rows(forces: list[float]) -> np.ndarray:
    """Rows 0.5 s apart with only a force (desired 20 N)."""
    return make_rows(
        [(PERIOD * k, (0.0, 0.0, 0.0), f, (0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0)) for k, f in enumerate(forces)]
    )


@pytest.fixture  # per test, not per module: mutmut picks each mutant's tests by which ones call the code
def metrics() -> dict:
    return compute_metrics(make_rows(TABLE), LAYOUT, metric_settings())


def test_i_rse_68_and_its_two_parts(metrics):
    # Per row sqrt(|e|^2 + lambda~^2): |e| = 15, 0.5, 15, 0, 4, 1.2, 0.6, 0 and
    # lambda~ = -20, 1.2, -20, 4, -3, 0.5, -0.8, 1 give 25, 1.3, 25, 4, 5, 1.3, 1, 1.
    assert metrics["i_rse"] == pytest.approx((25 + 1.3 + 25 + 4 + 5 + 1.3 + 1 + 1) / 8, rel=1e-12)
    assert metrics["i_rse_joint"] == pytest.approx((15 + 0.5 + 15 + 0 + 4 + 1.2 + 0.6 + 0) / 8, rel=1e-12)
    assert metrics["i_rse_force"] == pytest.approx((20 + 1.2 + 20 + 4 + 3 + 0.5 + 0.8 + 1) / 8, rel=1e-12)


def test_joint_error_rms_per_joint(metrics):
    assert metrics["rms_e1"] == pytest.approx(math.sqrt((0.3**2 + 15**2 + 0.6**2) / 8), rel=1e-12)
    assert metrics["rms_e2"] == pytest.approx(math.sqrt((9**2 + 4**2) / 8), rel=1e-12)
    assert metrics["rms_e3"] == pytest.approx(math.sqrt((12**2 + 0.4**2 + 1.2**2) / 8), rel=1e-12)


def test_force_rms_and_max_only_from_the_transient_on(metrics):
    # From t = 2.0 s (included): lambda~ = -3, 0.5, -0.8, 1.0; the -20 N rows before are left out.
    assert metrics["force_rms"] == pytest.approx(math.sqrt((9 + 0.25 + 0.64 + 1) / 4), rel=1e-12)  # 1.65
    assert metrics["force_max"] == pytest.approx(3.0, rel=1e-12)


def test_saturation_share_and_max_tau_use_the_commanded_torque(metrics):
    # Beyond the limit: row 0 (j2 80 > 50), row 2 (j1 60 > 50), row 3 (j3 31 > 30);
    # row 1 sits exactly at +-50 / -30 and is not beyond it.
    assert metrics["saturation_share"] == pytest.approx(3 / 8)
    assert [metrics[f"max_tau{i}"] for i in (1, 2, 3)] == [60.0, 80.0, 31.0]


def test_joint_stop_share_counts_ticks(metrics):
    assert metrics["limit_share"] == pytest.approx(2 / 8)  # two ticks, one of them with 2 joints


def test_contact_loss_counts_after_the_grace_time(metrics):
    # force <= 0 at t = 0 (inside the 1 s grace) and at t = 1.0 (counted): one tick of 0.5 s.
    assert metrics["contact_lost"] is True
    assert metrics["contact_lost_time"] == pytest.approx(0.5)


def test_a_small_positive_force_is_contact():
    # After the 1 s grace: 0 N at 1.0 s and 2.0 s is lost contact, 0.5 N at 1.5 s is not.
    m = compute_metrics(force_rows([20.0, 20.0, 0.0, 0.5, 0.0]), LAYOUT, metric_settings())
    assert m["contact_lost"] is True and m["contact_lost_time"] == pytest.approx(1.0)
    assert compute_metrics(force_rows([0.0, 0.0, 0.5, 20.0]), LAYOUT, metric_settings())["contact_lost"] is False


def test_one_row_after_the_transient():
    # A single tick at t = 2 s: every mean is that tick's value.
    rows = make_rows([(2.0, (0.0, 0.3, 0.4), 21.2, (60.0, 0.0, 0.0), 1, (0.0, 0.6, 0.0))])
    m = compute_metrics(rows, LAYOUT, metric_settings())
    assert m["i_rse"] == pytest.approx(1.3, rel=1e-12)
    assert m["force_rms"] == pytest.approx(1.2, rel=1e-12) and m["force_max"] == pytest.approx(1.2, rel=1e-12)
    assert m["rms_e2"] == pytest.approx(0.3, rel=1e-12) and m["saturation_share"] == 1.0
    assert m["limit_share"] == 1.0 and m["observer_rms"] == pytest.approx(0.6 / math.sqrt(3), rel=1e-12)


def test_force_max_below_one_newton():
    # Every error after the transient is under 1 N: the max is the largest of them, 0.5 N.
    m = compute_metrics(force_rows([0.0, 20.0, 20.0, 20.0, 20.3, 19.5, 20.2]), LAYOUT, metric_settings())
    assert m["force_max"] == pytest.approx(0.5, rel=1e-12)
    assert m["force_rms"] == pytest.approx(math.sqrt((0.3**2 + 0.5**2 + 0.2**2) / 3), rel=1e-9)


def test_without_an_observer_its_rms_is_nan():
    layout = Layout(BASE_GROUPS)
    rows = make_rows(TABLE)[:, : layout.width]
    assert math.isnan(compute_metrics(rows, layout, metric_settings())["observer_rms"])


def test_observer_rms(metrics):
    assert metrics["observer_rms"] == pytest.approx(math.sqrt((3**2 + 4**2) / (3 * 8)), rel=1e-12)


def test_settled_from_the_first_tick_of_the_final_stretch_in_band(metrics):
    # lambda~ leaves +-1 N last at t = 2.0 (-3 N); 2.5-3.5 s is in the band (|1.0| included), 1.5 s >= 1 s.
    assert metrics["settling_time"] == pytest.approx(2.5)


def test_blocks_give_the_same_metrics_as_the_whole_run(metrics):
    acc = MetricsAccumulator(LAYOUT, metrics_settings(metric_settings()))
    rows = make_rows(TABLE)
    for block in (rows[:3], rows[3:5], rows[5:5], rows[5:]):  # the late rows span two blocks
        acc.update(block)
    assert acc.result() == metrics


@pytest.mark.parametrize(
    ("forces", "blocks", "expected"),
    [
        # never outside the band: settled from the first tick
        ([20.5, 19.5, 20.0, 20.0], [4], 0.0),
        # in, out at 0.5 s, back in from 1.0 s for 1.5 s
        ([20.0, 25.0, 20.0, 20.0, 20.0], [5], 1.0),
        # the same with the crossing at a block boundary
        ([20.0, 25.0, 20.0, 20.0, 20.0], [2, 3], 1.0),
        # a stretch of 1 s in the band that spans two blocks (0.5 s in each)
        ([25.0, 20.0, 20.0], [2, 1], 0.5),
        # back in the band exactly settle_hold = 1 s before the end (two ticks of 0.5 s)
        ([25.0, 25.0, 20.0, 20.0], [4], 1.0),
        # the band is entered only in the final 0.5 s: not settled
        ([25.0, 25.0, 25.0, 20.0], [4], math.nan),
        # the final tick is outside: not settled
        ([20.0, 20.0, 20.0, 22.0], [4], math.nan),
        # the band is left in a later block after a long stretch inside: not settled
        ([20.0, 20.0, 20.0, 20.0, 15.0, 20.0], [4, 2], math.nan),
    ],
)
def test_settling_time_cases(forces, blocks, expected):
    rows = force_rows(forces)
    acc = MetricsAccumulator(LAYOUT, metrics_settings(metric_settings()))
    start = 0
    for size in blocks:
        acc.update(rows[start : start + size])
        start += size
    got = acc.result()["settling_time"]
    assert (math.isnan(got) and math.isnan(expected)) or got == pytest.approx(expected), got


def test_settle_hold_is_a_setting():
    rows = force_rows([25.0, 25.0, 25.0, 20.0])  # 0.5 s in the band at the end
    assert compute_metrics(rows, LAYOUT, metric_settings(settle_hold=0.5))["settling_time"] == pytest.approx(1.5)
    assert math.isnan(compute_metrics(rows, LAYOUT, metric_settings(settle_hold=0.6))["settling_time"])


def test_no_rows_after_the_transient_gives_nan_force_metrics_and_a_note():
    m = compute_metrics(force_rows([20.0, 22.0, 18.0, 20.0]), LAYOUT, metric_settings())  # up to 1.5 s
    assert math.isnan(m["force_rms"]) and math.isnan(m["force_max"])
    assert "metrics.transient = 2 s" in force_window_note(resolve(overrides={"duration": 2.0}))
    assert force_window_note(resolve(overrides={"duration": 2.001})) is None
