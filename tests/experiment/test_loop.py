"""The closed loop (EXPERIMENT.md section 4): saturation, the MuJoCo control callback,
zero-order hold between ticks, and determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from puma_contact.control import CONTROLLERS
from puma_contact.control.base import HybridController
from puma_contact.control.parts.saturation import auxiliary_saturation_system
from puma_contact.control.pd import pd_law
from puma_contact.experiment import runner
from puma_contact.experiment.loop import Experiment
from puma_contact.experiment.metrics import compute_metrics
from puma_contact.interfaces import RunFault, StopRequest
from puma_contact.recording.readback import read_recording
from puma_contact.robot.model import load_scene_model
from puma_contact.settings import fault_settings, plant_settings, resolve

PD_RUN = {"scenario": 1, "controller": "pd", "d_scale": 1.0, "duration": 0.5}


def pd_settings(**extra):
    return resolve(overrides={**PD_RUN, **extra})


@pytest.fixture(autouse=True)
def no_callback_left_behind():
    """Every test starts and must end without a process-global control callback."""
    assert mujoco.get_mjcb_control() is None
    yield
    assert mujoco.get_mjcb_control() is None


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One recorded 0.5 s PD run of scenario 1 at d_scale 1, rows kept."""
    path = tmp_path_factory.mktemp("loop") / "pd.mcap"
    result = runner.run_recorded(pd_settings(), path, keep_rows=True)
    return path, result


# --------------------------------------------------------------------------- saturation


def test_applied_torque_never_exceeds_the_limit(recorded):
    _, result = recorded
    assert result.status == "completed"
    a = result.arrays()
    limit = np.array([50.0, 50.0, 30.0])
    np.testing.assert_array_equal(result.settings["torque_limit"], limit)
    assert a["tau"].shape == (500, 3)
    assert (np.abs(a["tau"]) <= limit).all()
    # Meaningful: the PD's command does go beyond the limit, on every joint somewhere.
    assert (np.abs(a["tau_cmd"]) > limit).any(axis=0).all()
    np.testing.assert_array_equal(a["tau"], np.clip(a["tau_cmd"], -limit, limit))
    # Below the limit the command passes unchanged, at the limit it is held there.
    inside = np.abs(a["tau_cmd"]) <= limit
    np.testing.assert_array_equal(a["tau"][inside], a["tau_cmd"][inside])
    np.testing.assert_array_equal(np.abs(a["tau"][~inside]), np.broadcast_to(limit, a["tau"].shape)[~inside])


def test_recording_holds_exactly_the_kept_rows(recorded):
    path, result = recorded
    rec = read_recording(path)
    assert rec.complete
    assert rec.status["status"] == "completed"
    assert rec.status["ticks"] == result.ticks == 500
    assert rec.layout.groups == result.layout.groups
    np.testing.assert_array_equal(rec.rows, result.rows)


def test_saturation_follows_the_torque_limit_setting(tmp_path):
    limit = [20.0, 25.0, 10.0]
    result = runner.run_recorded(pd_settings(duration=0.2, torque_limit=limit), tmp_path / "l.mcap", keep_rows=True)
    a = result.arrays()
    assert (np.abs(a["tau"]) <= limit).all()
    assert np.isclose(np.abs(a["tau"]), limit).any(axis=0).all()


def test_actuator_force_is_the_last_applied_torque():
    exp = Experiment(pd_settings(duration=0.3))
    result = exp.simulate()
    d = exp.plant.data
    last = result.arrays()["tau"][-1]
    np.testing.assert_array_equal(d.ctrl[:3], last)
    np.testing.assert_array_equal(d.actuator_force[:3], last)
    # The actuator's ctrlrange is the same saturation limit (9).
    np.testing.assert_array_equal(exp.plant.model.actuator_ctrlrange[:3], [[-50, 50], [-50, 50], [-30, 30]])


class PythonPD(HybridController):
    """The PD law (61) written as a Python controller: it runs on the callback path."""

    name = "pd"

    def position_law(self, meas, ref):
        return pd_law(self.x1_err, self.x1_err_rate, 200.0, 150.0)


def python_experiment(**extra) -> Experiment:
    exp = Experiment(pd_settings(**extra))
    exp.controller = PythonPD(exp.settings)
    return exp


@pytest.mark.parametrize("dt", [0.001, 0.0005, 0.00025])
def test_compiled_and_python_paths_give_identical_rows(dt):
    """The same law on both paths: the compiled loop steps the plant, holds the torque,
    saturates and writes rows exactly as the callback path does."""
    compiled = Experiment(pd_settings(duration=0.3, dt=dt)).simulate()
    python = python_experiment(duration=0.3, dt=dt).simulate()
    assert compiled.status == python.status == "completed"
    assert compiled.rows.tobytes() == python.rows.tobytes()


def test_controller_is_told_the_applied_torque():
    exp = python_experiment(duration=0.1)
    told = []
    original = exp.controller.advance

    def advance(applied):
        told.append(np.array(applied, copy=True))
        original(applied)

    exp.controller.advance = advance
    result = exp.simulate()
    np.testing.assert_array_equal(np.array(told), result.arrays()["tau"])


# --------------------------------------------------------------------------- the recorded columns


def friction_paper(v: np.ndarray, f: dict) -> np.ndarray:
    """F_f of paper (2), written out again."""
    return (
        f["phi1"] * (np.tanh(f["gamma1"] * v) - np.tanh(f["gamma2"] * v))
        + f["phi2"] * np.tanh(f["gamma3"] * v)
        + f["phi3"] * v
    )


@pytest.mark.parametrize("path", ["compiled", "python"])
def test_each_recorded_column_is_its_definition(path):
    """Row k+1 against the plant's state after tick k's physics step, read from MuJoCo
    directly: the force is the probe-plate contacts' normal force (mj_contactForce), the TCP
    the tcp site at the recorded q (mj_kinematics of a fresh MjData), the deflection the
    plate's lower face above x_e, force_model k_e times it, tau_d and F_f the paper's (66)
    and (2). At d_scale 0 (no slip), so the measured joints are MuJoCo's own."""
    extra = {"d_scale": 0.0, "duration": 0.2, "recording.block_ticks": 1}  # one tick per chunk
    exp = python_experiment(**extra) if path == "python" else Experiment(pd_settings(**extra))
    s, m, d = exp.settings, exp.plant.model, exp.plant.data
    probe, plate = m.site_bodyid[m.site("tcp").id], m.body("plate").id
    after = []  # the state after each tick, seen by progress() between one-tick chunks

    def progress(_ticks: int) -> None:
        normal, wrench = 0.0, np.zeros(6)
        for i in range(d.ncon):
            if {m.geom_bodyid[d.contact[i].geom1], m.geom_bodyid[d.contact[i].geom2]} == {probe, plate}:
                mujoco.mj_contactForce(m, d, i, wrench)
                normal += wrench[0]
        after.append((d.time, d.qpos.copy(), d.qvel[:3].copy(), normal))

    result = exp.simulate(progress=progress)
    assert result.status == "completed" and len(after) == result.ticks == 200
    a = {k: v[1:] for k, v in result.arrays().items()}  # rows 1.. follow the states after ticks 0..
    t, qpos, qvel, normal = (np.array(x) for x in zip(*after[:-1], strict=True))
    np.testing.assert_array_equal(a["t"], t)
    np.testing.assert_array_equal(a["q"], qpos[:, :3])
    np.testing.assert_array_equal(a["qd"], qvel)
    np.testing.assert_allclose(a["force"], np.maximum(normal, 0.0), rtol=1e-12, atol=1e-9)
    assert (normal > 0.1).all()  # pressed all along: the force column is not trivially 0
    fresh = mujoco.MjData(m)
    tcp, face = np.empty((len(t), 3)), np.empty(len(t))
    for k, full in enumerate(qpos):
        fresh.qpos[:] = full
        mujoco.mj_kinematics(m, fresh)
        tcp[k], face[k] = fresh.site("tcp").xpos, fresh.xpos[plate, 2]
    np.testing.assert_allclose(a["tcp"], tcp, rtol=0, atol=1e-12)
    assert np.abs(a["tcp"] - a["tcp_d"]).max() > 1e-5  # not the desired TCP either
    wall = s["wall"]
    assert wall["side"] == "above"  # the face is pushed up from x_e
    np.testing.assert_allclose(a["deflection"], face - wall["x_e"], rtol=0, atol=1e-12)
    assert a["deflection"].max() > 1e-3
    np.testing.assert_allclose(a["force_model"], wall["k_e"] * (face - wall["x_e"]), rtol=1e-12, atol=1e-9)
    assert np.abs(a["force_model"] - a["force"]).max() > 1e-3  # a different column from the sensor's
    amplitude = s["tau_d_amplitude"] * s["tau_d_scale"]
    tau_d = amplitude * np.column_stack([np.cos(4.5 * t), np.sin(3.5 * t), np.sin(4.5 * t)])
    assert s["disturbance_seed"] == 0 and amplitude > 0  # unshifted, and not zero
    np.testing.assert_allclose(a["tau_d"], tau_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["friction"], friction_paper(qvel, s["friction"]), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a["d"], 0.0)  # d_scale 0: no slip


def test_the_ads_is_told_the_saturation_excess_of_each_tick():
    """ARHFPC on the compiled path, saturated on most ticks: theta after every tick is the
    ADS (26) stepped from the previous tick's theta with Delta tau = tau - tau_cmd, both as
    recorded, and this tick's x2~ (replayed tick by tick with the ADS function itself)."""
    exp = Experiment(pd_settings(controller="arhfpc", duration=0.3))
    result = exp.simulate()
    assert result.status == "completed"
    a, par = result.arrays(), exp.controller.params
    excess = a["tau"] - a["tau_cmd"]
    assert (np.abs(excess) > 1.0).any(axis=1).mean() > 0.5  # saturation is active
    theta = np.zeros(3)
    for k in range(result.ticks):
        theta = auxiliary_saturation_system(theta, a["x2_err"][k], excess[k], par.k0, par.omega, par.period)
        np.testing.assert_allclose(a["theta"][k], theta, rtol=1e-12, atol=1e-12, err_msg=f"tick {k}")
    # Driven by the excess: |theta| is held on the sphere |theta| = omega (0 if never told).
    assert np.linalg.norm(a["theta"], axis=1).max() == pytest.approx(par.omega, rel=1e-9)


# --------------------------------------------------------------------------- the callback


def test_callback_is_removed_after_a_run():
    exp = python_experiment(duration=0.05)
    seen = []
    original = exp.controller.compute

    def compute(meas, ref):
        seen.append(mujoco.get_mjcb_control())
        return original(meas, ref)

    exp.controller.compute = compute
    exp.simulate()
    # Inside the run the controller was driven by an installed callback...
    assert len(seen) == 50 and all(cb is not None for cb in seen)
    # ...and none is left after it.
    assert mujoco.get_mjcb_control() is None


def test_compiled_path_installs_no_callback():
    exp = Experiment(pd_settings(duration=0.05))
    seen = []
    exp.simulate(sinks=(lambda rows: seen.append(mujoco.get_mjcb_control()),))
    assert seen == [None]


def _raising_after(exp: Experiment, n: int, exc: BaseException):
    calls = {"n": 0}
    original = exp.controller.compute

    def compute(meas, ref):
        calls["n"] += 1
        if calls["n"] > n:
            raise exc
        return original(meas, ref)

    exp.controller.compute = compute
    return calls


def test_callback_is_removed_after_an_error_in_the_controller():
    exp = python_experiment(duration=0.5)
    calls = _raising_after(exp, 7, RuntimeError("controller exploded"))
    result = exp.simulate()  # a controller's error while running is a fault of the run (exit 3)
    assert result.status == "fault" and "RuntimeError: controller exploded" in result.reason
    assert calls["n"] == 8  # the run stopped at the raising tick
    assert mujoco.get_mjcb_control() is None
    # A fresh model and data step without any Python callback touching them.
    m = load_scene_model()
    d = mujoco.MjData(m)
    for _ in range(5):
        mujoco.mj_step(m, d)
    np.testing.assert_array_equal(d.ctrl, 0.0)
    assert calls["n"] == 8
    # And the old experiment's plant, stepped by hand, does not tick its controller either.
    exp.plant.step()
    assert calls["n"] == 8


def test_callback_is_removed_after_an_error_in_a_recorded_run(tmp_path, monkeypatch):
    calls = {"n": 0}

    def position_law(self, meas, ref):
        calls["n"] += 1
        if calls["n"] > 120:
            raise ValueError("bad law")
        return pd_law(self.x1_err, self.x1_err_rate, 200.0, 150.0)

    monkeypatch.setattr(PythonPD, "position_law", position_law)
    monkeypatch.setitem(CONTROLLERS, "pd", PythonPD)
    path = tmp_path / "err.mcap"
    result = runner.run_recorded(pd_settings(), path)
    assert result.status == "fault" and "ValueError: bad law" in result.reason
    assert mujoco.get_mjcb_control() is None
    rec = read_recording(path)  # the file was closed properly
    assert rec.complete
    assert rec.status["status"] == "fault" and "bad law" in rec.status["traceback"]
    assert len(rec.rows) == 120  # the ticks before the error were flushed
    assert rec.status["ticks"] == 120  # and the final status counts them
    np.testing.assert_allclose(rec.rows[:, 0], np.arange(120) * 1e-3, atol=1e-12)


def test_non_finite_torque_is_a_fault_and_removes_the_callback():
    exp = python_experiment(duration=0.5)
    original = exp.controller.compute
    calls = {"n": 0}

    def compute(meas, ref):
        calls["n"] += 1
        tau = original(meas, ref)
        return tau * np.nan if calls["n"] > 30 else tau

    exp.controller.compute = compute
    result = exp.simulate()
    assert result.status == "fault"
    assert "non-finite" in result.reason
    assert result.ticks == 30 and len(result.rows) == 30
    assert mujoco.get_mjcb_control() is None


def test_non_finite_torque_is_a_fault_on_the_compiled_path():
    exp = Experiment(pd_settings(duration=0.5))
    exp.controller.params = exp.controller.params._replace(pd_kd=np.nan)
    result = exp.simulate()
    assert result.status == "fault"
    assert result.reason == "non-finite state or torque at t=0.000 s"
    assert result.ticks == 0


def test_keyboard_interrupt_ends_the_run_as_interrupted():
    exp = python_experiment(duration=0.5)
    _raising_after(exp, 40, KeyboardInterrupt())
    result = exp.simulate()
    assert result.status == "interrupted"
    assert result.ticks == 40
    assert mujoco.get_mjcb_control() is None


def test_a_stop_request_ends_the_compiled_run_at_the_next_chunk():
    exp = Experiment(pd_settings(duration=0.5, **{"recording.block_ticks": 150}))
    try:
        # progress is called in the loop's thread after each block (sinks run in their own)
        result = exp.simulate(progress=lambda ticks: StopRequest.request("SIGTERM"))
    finally:
        StopRequest.signal_name = None
    assert result.status == "interrupted"
    assert result.reason.startswith("SIGTERM at t=0.150")
    assert result.ticks == 150


def test_the_sinks_thread_gets_every_block_in_order_as_a_copy():
    exp = Experiment(pd_settings(duration=0.5, **{"recording.block_ticks": 120}))
    got = []
    result = exp.simulate(sinks=(got.append,))
    assert [len(b) for b in got] == [120, 120, 120, 120, 20]
    # the loop's buffer is reused: each block must be a copy, with its own ticks
    np.testing.assert_allclose(np.concatenate(got)[:, exp.layout["t"]][:, 0], np.arange(500) * 1e-3, atol=1e-9)
    np.testing.assert_array_equal(np.concatenate(got), result.rows)


def test_a_sink_that_fails_ends_the_run_as_a_fault_one_block_later():
    exp = Experiment(pd_settings(duration=0.5, **{"recording.block_ticks": 100}))
    calls = []

    def full_disk(rows):
        calls.append(len(rows))
        if len(calls) == 2:
            raise RunFault("writing the recording failed at t=0.100 s (no space left)")

    result = exp.simulate(sinks=(full_disk,))
    assert result.status == "fault"
    assert result.reason == "writing the recording failed at t=0.100 s (no space left)"
    assert 200 <= result.ticks < 500  # raised at a block after the failed one, not at the end


def test_the_metrics_count_every_block_also_after_a_sink_failed():
    exp = Experiment(pd_settings(duration=0.5, **{"recording.block_ticks": 100}))

    def full_disk(rows):
        if len(rows) and rows[0, exp.layout["t"]][0] >= 0.1 - 1e-9:
            raise RunFault("writing the recording failed at t=0.100 s")

    result = exp.simulate(sinks=(full_disk,))
    assert result.status == "fault" and result.ticks >= 200
    # the same metrics as over all the kept rows, to rounding (the blocks sum in another order)
    whole = compute_metrics(result.rows, exp.layout, exp.settings)
    assert result.metrics.keys() == whole.keys()
    for name, value in result.metrics.items():
        np.testing.assert_allclose(value, whole[name], rtol=1e-12, err_msg=name)


def test_the_references_computed_ahead_are_the_tasks_own_at_the_ticks_times():
    # 150-tick blocks: chunks of 150 ticks, whose references the sinks' thread computes
    exp = Experiment(resolve(overrides={"controller": "pd", "duration": 0.5, "recording.block_ticks": 150}))
    result = exp.simulate()
    a = result.arrays()
    ref = exp.task.reference_block(a["t"])
    np.testing.assert_array_equal(a["q_d"], ref.q)
    np.testing.assert_array_equal(a["qdd_d"], ref.qdd)
    np.testing.assert_array_equal(a["tcp_d"], ref.tcp)


def test_a_sink_that_fails_at_the_last_block_still_makes_the_run_a_fault():
    exp = Experiment(pd_settings(duration=0.3, **{"recording.block_ticks": 100}))

    def full_disk(rows):
        if rows[0, exp.layout["t"]][0] >= 0.2 - 1e-9:
            raise RunFault("writing the recording failed at t=0.200 s")

    result = exp.simulate(sinks=(full_disk,))
    assert (result.status, result.ticks) == ("fault", 300)


def test_a_sink_bug_is_raised_from_simulate():
    exp = Experiment(pd_settings(duration=0.3, **{"recording.block_ticks": 100}))

    def broken(rows):
        raise ValueError("a bug in a sink")

    with pytest.raises(ValueError, match="a bug in a sink"):
        exp.simulate(sinks=(broken,))


# --------------------------------------------------------------------------- zero-order hold


@pytest.mark.parametrize("dt, substeps", [(0.001, 1), (0.0005, 2), (0.00025, 4)])
def test_zero_order_hold_between_ticks(dt, substeps):
    duration, period = 0.2, 0.001
    exp = python_experiment(duration=duration, dt=dt, control_period=period)
    assert exp.plant.model.opt.timestep == dt
    ticks = []
    original_compute = exp.controller.compute

    def compute(meas, ref):
        ticks.append(meas.t)
        return original_compute(meas, ref)

    exp.controller.compute = compute
    applied = []
    original_step = exp.plant.step

    def step():
        original_step()
        applied.append(exp.plant.data.actuator_force[:3].copy())

    exp.plant.step = step
    result = exp.simulate()
    n = round(duration / period)
    assert result.ticks == n and len(result.rows) == n
    assert len(ticks) == n  # compute once per tick, not once per physics step
    assert len(applied) == n * substeps
    assert exp.plant.time == pytest.approx(duration, abs=1e-9)
    np.testing.assert_allclose(ticks, np.arange(n) * period, atol=1e-12)
    np.testing.assert_allclose(result.rows[:, 0], np.arange(n) * period, atol=1e-12)
    # Every physics step of tick k applies tick k's torque.
    tau = result.arrays()["tau"]
    held = np.array(applied).reshape(n, substeps, 3)
    np.testing.assert_array_equal(held, np.repeat(tau[:, None, :], substeps, axis=1))
    assert np.abs(np.diff(tau, axis=0)).max() > 0  # the torque does change from tick to tick


def test_control_period_longer_than_dt_in_records():
    """control_period 2 ms at dt 1 ms: 500 Hz rows, stamped every 2 ms."""
    result = Experiment(pd_settings(duration=0.2, control_period=0.002)).simulate()
    assert result.ticks == 100
    np.testing.assert_allclose(result.rows[:, 0], np.arange(100) * 0.002, atol=1e-12)


# --------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("controller", ["pd", "arhfpc"])
def test_same_settings_give_bit_identical_rows(controller):
    s = pd_settings(controller=controller, duration=0.3)
    a = Experiment(s).simulate()
    b = Experiment(s).simulate()
    assert a.rows.shape == b.rows.shape == (300, a.layout.width)
    assert a.rows.tobytes() == b.rows.tobytes()
    assert a.metrics.keys() == b.metrics.keys()
    for key in a.metrics:
        va, vb = a.metrics[key], b.metrics[key]
        assert (va == vb) or (va != va and vb != vb), key  # equal, or both NaN


def test_same_experiment_simulated_twice_is_identical():
    """simulate() resets plant and controller: a second call repeats the first exactly."""
    exp = Experiment(pd_settings(duration=0.2))
    first = exp.simulate().rows
    second = exp.simulate().rows
    assert first.tobytes() == second.tobytes()


def test_recorded_and_unrecorded_runs_agree(recorded):
    _, result = recorded
    plain = Experiment(pd_settings()).simulate()
    assert plain.rows.tobytes() == result.rows.tobytes()


def test_contact_loss_fault_fires_after_exactly_the_allowed_time():
    """max_contact_loss = 0.05 s at 1 kHz: 50 ticks without contact pass, the 51st is a fault."""
    from puma_contact.experiment.faults import CONTACT_LOST, NO_FAULT, check_faults, fault_checks
    from puma_contact.plant.plant import Plant
    from puma_contact.tasks.tasks import make_task

    s = pd_settings()
    s["faults"]["max_contact_loss"] = 0.05
    plant = Plant(plant_settings(s))
    plant.reset(make_task(s).initial_q())
    checks = fault_checks(fault_settings(s), plant)
    t0 = s["metrics"]["contact_grace"]
    for k in range(50):
        assert check_faults(checks, t0 + k * 1e-3, 0.0)[0] == NO_FAULT
    assert check_faults(checks, t0 + 0.05, 0.0)[0] == CONTACT_LOST


def test_the_one_row_writer_puts_each_group_where_the_layout_says():
    """write_row (both paths' writer) at the columns built from the layout: every base
    group reads back as the value given for it, and the internals' columns are untouched."""
    from puma_contact.experiment.ticks import write_row
    from puma_contact.recording.signals import BASE_GROUPS, Layout, columns

    layout = Layout(BASE_GROUPS + (("x1_err", 3), ("force_cmd", 1)))
    sizes = layout.sizes()
    given = {name: np.arange(size, dtype=float) + 10.0 * k + 1.0 for k, (name, size) in enumerate(BASE_GROUPS)}
    row = np.full(layout.width, np.nan)
    truth = np.concatenate([given["d"], given["tau_d"], given["friction"]])
    scalar = {name: float(v[0]) for name, v in given.items() if sizes[name] == 1}
    write_row(
        row,
        columns(layout),
        scalar["t"],
        *(given[n] for n in ("q", "qd", "q_d", "qd_d", "qdd_d", "tau_cmd", "tau")),
        scalar["force"],
        scalar["force_model"],
        scalar["force_d"],
        scalar["deflection"],
        given["tcp"],
        given["tcp_d"],
        truth,
        int(scalar["at_limit"]),
    )
    got = layout.split(row[None, :])
    for name, _ in BASE_GROUPS:
        np.testing.assert_array_equal(np.atleast_1d(got[name][0]), given[name], err_msg=name)
    assert np.isnan(row[layout["x1_err"].start :]).all()
    assert columns(layout).internals == layout["x1_err"].start


def test_one_compiled_loop_serves_every_number_of_physics_steps_per_tick():
    """The references reach the loop as contiguous arrays at any dt: a strided tick clock (a
    view of every second physics step) was another numba type, and the first run at 2 or 4
    steps per tick compiled the whole loop again (about a minute)."""
    for dt in (0.001, 0.0005, 0.00025):
        exp = Experiment(resolve(overrides={"duration": 0.01, "dt": dt}))
        assert exp.simulate().status == "completed"
    assert len(exp._run_ticks.signatures) == 1, exp._run_ticks.signatures
