"""The compiled fast path against the numpy implementation it replaced (tests/reference/).

The closed loop amplifies a one-ulp change to 6e-2 within 5 s, so a closed-loop identity
check cannot hold once the float order changes. Equivalence is checked where it can be:
- per tick: the compiled controller, fed the reference run's own per-tick inputs
  (measurement, reference and the previous applied torque, all read from its rows), gives
  its commanded torque and every internal to within the rounding that the two float orders
  may legitimately differ by (`tick_tolerance`: per signal, 2e-15 to 7e-9 over CASES);
- per physics step: the plant, from a state of the reference run with its torque, gives
  the reference plant's next state (and its disturbances) to 1e-10;
- closed loop: the first 0.2 s of every run agree to 1e-6 rad;
- and the checks fail when one gain or one disturbance coefficient changes by 1e-6.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from reference.loop import Experiment as ReferenceExperiment
from reference.plant import Plant as ReferencePlant

from puma_contact.control import make_controller
from puma_contact.control.parts.filters import filter_decay
from puma_contact.control.state import ControllerParams
from puma_contact.experiment.loop import Experiment
from puma_contact.plant.plant import FORCE, SLIP_TIME, TIME, Plant, PlantArrays
from puma_contact.settings import plant_settings, resolve

CONTROLLERS = ("arhfpc", "pd", "smc", "backstepping")
# Both tests of a case run in one pytest-xdist worker (--dist loadgroup), so that the case's
# reference run, the costly part, is made once and cached.
CASES = [
    pytest.param(c, s, t, marks=pytest.mark.xdist_group(f"reference-{c}-{s}-{t}"))
    for c in CONTROLLERS
    for s in (1, 3)
    for t in ("plate_sweep", "paper_joint")
]
TERMS = 8  # the longest sum a control law evaluates for one value: the eight terms of (63)
TICK_CEILING = 1e-7  # a tolerance above this could hide a 1e-6 change of a gain
STEP_TOLERANCE = 1e-10
# 2 s keep the phases the 5 s runs had: in every case the probe touches the plate at the start
# and loses it within 0.6 s (in 15 of the 16 it touches again, 2 to 57 times); ARHFPC is at a
# torque limit on every tick (as in 5 s), PD, SMC and backstepping enter the limits 3 to 22
# times; backstepping's plate_sweep runs end in their fault at 1.87-1.89 s. The numpy reference
# loop is most of the test's time, and it grows with the simulated time.
REFERENCE_DURATION = 2.0


def settings_of(controller: str, scenario: int, task: str, duration: float, **extra) -> dict:
    return resolve(scenario=scenario, overrides={"controller": controller, "task": task, "duration": duration, **extra})


@functools.cache
def reference_run(controller: str, scenario: int, task: str, duration: float = REFERENCE_DURATION):
    result = ReferenceExperiment(settings_of(controller, scenario, task, duration)).simulate()
    return result.layout, result.arrays(), result.rows


def replay_ticks(controller, arrays: dict, layout) -> tuple[np.ndarray, np.ndarray]:
    """Drive a fresh compiled controller with the recorded per-tick inputs; return its
    commanded torques and internals, tick by tick."""
    from puma_contact.interfaces import Measurement
    from puma_contact.tasks.tasks import Reference

    n = len(arrays["t"])
    tau_cmd = np.empty((n, 3))
    internals = np.empty((n, controller.internals_size))
    controller.reset()
    for k in range(n):
        meas = Measurement(
            float(arrays["t"][k]), arrays["q"][k].copy(), arrays["qd"][k].copy(), float(arrays["force"][k])
        )
        ref = Reference(
            arrays["q_d"][k].copy(),
            arrays["qd_d"][k].copy(),
            arrays["qdd_d"][k].copy(),
            arrays["tcp_d"][k].copy(),
            float(arrays["force_d"][k]),
        )
        tau_cmd[k] = controller.compute(meas, ref)
        controller.advance(arrays["tau"][k].copy())
        internals[k] = controller.internals()
    return tau_cmd, internals


def column_errors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per signal (column), the max over its ticks of |a - b| / max(|b|, 1e-3 of its range, 1e-3).

    Relative to the value itself, except where the value is small against its signal: a
    torque that sums terms of hundreds of N m cancelling to a few hundredths carries their
    rounding, and a signal that stays near zero, such as theta on a joint that never
    saturates, integrates the rounding of the torques it is fed (1e-14 per tick).
    """
    scale = np.maximum(np.maximum(np.abs(b), 1e-3 * np.abs(b).max(axis=0)), 1e-3)
    return (np.abs(a - b) / scale).max(axis=0)


def tick_tolerance(fast, arrays: dict, layout, rows: np.ndarray, got: np.ndarray) -> np.ndarray:
    """How far each signal of the compiled path may legitimately be from the reference: TERMS
    times the spread that rounding-sized input changes cause in it, measured on this very case.

    Derivation: the two paths evaluate the same laws in different float orders (numba fuses
    and reorders sums and products; numpy evaluates `M @ x` and the vector terms of a law one
    by one). Reordering a sum of n terms changes it by at most n - 1 roundings, each at most
    one ulp of a partial sum, so each value may differ by up to n ulp-sized changes of its
    terms, and each such change then propagates (through J^-1 near a singular pose, large
    gains, the integrators of the following ticks) exactly as a one-ulp change of an input
    does. The probe replays the compiled controller with every recorded input of every tick
    multiplied by (1 + k eps), k drawn from {-1, 0, 1}, and takes each signal's worst relative
    change (`column_errors`) against the unperturbed replay: that is the case's amplification
    of one ulp, per signal. Bound: TERMS (n of the longest sum) times it, and at least TERMS
    ulps. Per signal, because the amplification differs by orders of magnitude between them
    (a torque near a singular pose against an integrator's state), and one global bound would
    hide a small gain's effect on a quiet signal. Measured on all 16 cases (5 s runs) with numpy 2.4 and
    numba 0.68, the worst real difference was 1.18 times the probe's spread (backstepping,
    scenario 3, paper_joint, the first joint's torque: J is near-singular there and
    x1~ = J^-1 S1 J (q - q_d) amplifies rounding 1e5-fold; 1.09 for ARHFPC, paper_joint), so
    the bound keeps a margin of about 7 over what was seen.
    """
    rng = np.random.default_rng(0)
    eps = np.finfo(float).eps
    nudged = {
        key: np.asarray(value, dtype=float) * (1.0 + eps * rng.integers(-1, 2, size=np.shape(value)))
        if key in ("q", "qd", "force", "q_d", "qd_d", "qdd_d", "tcp_d", "tau")
        else value
        for key, value in arrays.items()
    }
    tau, internals = replay_ticks(fast, nudged, layout)
    probe, _ = compared(fast, layout, rows, tau, internals)
    tolerance = TERMS * np.maximum(column_errors(probe, got), np.finfo(float).eps)
    assert tolerance.max() < TICK_CEILING, tolerance  # the check keeps the power to see a 1e-6 change
    return tolerance


def internals_of(groups, values: np.ndarray, names) -> np.ndarray:
    """The columns of the named internal groups, from rows of internals in `groups` order."""
    starts, start = {}, 0
    for name, size in groups:
        starts[name] = (start, start + size)
        start += size
    return np.hstack([values[:, slice(*starts[n])] for n in names])


def compared(fast, layout, rows: np.ndarray, tau: np.ndarray, internals: np.ndarray):
    """(fast, reference) arrays of the commanded torque and of every internal both record
    (the compiled ARHFPC also records its network output and largest basis value)."""
    recorded = dict(layout.groups)
    names = [n for n, _ in fast.internal_groups if n in recorded]
    split = layout.split(rows)
    reference = np.column_stack([split[n] for n in names])
    return np.hstack([tau, internals_of(fast.internal_groups, internals, names)]), np.hstack(
        [split["tau_cmd"], reference]
    )


@pytest.mark.parametrize("controller,scenario,task", CASES)
def test_compiled_controller_matches_the_reference_on_every_tick(controller, scenario, task):
    layout, arrays, rows = reference_run(controller, scenario, task)
    fast = make_controller(settings_of(controller, scenario, task, REFERENCE_DURATION))
    tau_cmd, internals = replay_ticks(fast, arrays, layout)
    assert len(arrays["t"]) >= 1800  # 2 s, or until a fault ended the reference run (backstepping: ~1.9 s)
    got, expected = compared(fast, layout, rows, tau_cmd, internals)
    assert got.shape[1] >= 3 + 8
    assert np.all(column_errors(got, expected) < tick_tolerance(fast, arrays, layout, rows, got))


@pytest.mark.parametrize("controller,scenario,task", CASES)
def test_closed_loop_agrees_with_the_reference_for_0_2_s(controller, scenario, task):
    _, reference, _ = reference_run(controller, scenario, task)
    fast = Experiment(settings_of(controller, scenario, task, 0.2)).simulate().arrays()
    assert len(fast["t"]) == 200
    np.testing.assert_array_equal(fast["t"], reference["t"][:200])
    assert np.abs(fast["q"] - reference["q"][:200]).max() < 1e-6
    assert np.abs(fast["tau"] - reference["tau"][:200]).max() < 1e-6 * 50


# ----------------------------------------------------------------- the check can fail

GAINS = (
    "kp0",
    "ki0",
    "error_scale",
    "rate_scale",
    "dkp_step",
    "dki_step",
    "pd_kp",
    "pd_kd",
    "ks1",
    "ks2",
    "kb1",
    "kb2",
    "k0",
    "k1",
    "k2",
    "ka",
    "t0",
    "observer_gain",
    "rbf_width",
    "adaptation_gain",
    "leakage",
)
USED_BY = {
    "arhfpc": (
        "kp0",
        "ki0",
        "error_scale",
        "rate_scale",
        "dkp_step",
        "dki_step",
        "k0",
        "k1",
        "k2",
        "ka",
        "t0",
        "observer_gain",
        "rbf_width",
        "adaptation_gain",
        "leakage",
    ),
    "pd": ("kp0", "ki0", "pd_kp", "pd_kd"),
    "smc": ("kp0", "ki0", "ks1", "ks2"),
    "backstepping": ("kp0", "ki0", "kb1", "kb2"),
}


def perturbed(params: ControllerParams, name: str, joint: int) -> ControllerParams:
    value = getattr(params, name)
    if isinstance(value, np.ndarray):
        value = value.copy()
        value[joint] *= 1.0 + 1e-6
    else:
        value = value * (1.0 + 1e-6)
    changes = {name: value}
    if name == "t0":
        changes["decay"] = filter_decay(value, params.period)
    return params._replace(**changes)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_tick_check_fails_when_any_gain_changes_by_1e_6(controller):
    # Four runs of 1 s, so that every gain acts in at least one of them: at d_scale 0 the
    # network's basis is not vanishingly small; at d_scale 1 every joint saturates; at 0.1
    # the saturation excess is small enough that theta leaves the omega sphere, where K0 acts;
    # with joint 3's limit at 15 N m its theta does too (at 30 N m it stays below 2e-3, where
    # a change of 1e-6 of K0 is lost in rounding).
    runs = []
    for d_scale, extra in ((0.0, {}), (0.1, {}), (1.0, {}), (0.1, {"torque_limit": [50.0, 50.0, 15.0]})):
        s = settings_of(controller, 1, "plate_sweep", 1.0, d_scale=d_scale, **extra)
        result = ReferenceExperiment(s).simulate()
        fast = make_controller(s)
        tau, internals = replay_ticks(fast, result.arrays(), result.layout)
        got, expected = compared(fast, result.layout, result.rows, tau, internals)
        tolerance = tick_tolerance(fast, result.arrays(), result.layout, result.rows, got)
        assert np.all(column_errors(got, expected) < tolerance)
        runs.append((fast, result, expected, tolerance))
    for name in USED_BY[controller]:
        joints = range(3) if isinstance(getattr(runs[0][0].params, name), np.ndarray) else range(1)
        for joint in joints:
            margins = []  # each run's difference over its own tolerance: the change shows in one
            for fast, result, expected, tolerance in runs:
                original = fast.params
                fast.params = perturbed(original, name, joint)
                tau, internals = replay_ticks(fast, result.arrays(), result.layout)
                got, _ = compared(fast, result.layout, result.rows, tau, internals)
                margins.append(float((column_errors(got, expected) / tolerance).max()))
                fast.params = original
                if margins[-1] > 1.0:
                    break  # seen: the other runs cannot change the verdict
            assert max(margins) > 1.0, (name, joint, margins)


# ----------------------------------------------------------------- the plant, step by step

STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def plant_steps(overrides: dict, steps: int = 1500, every: int = 7):
    """(state before, torque, force before, next qpos/qvel/time, truth, force) of a reference
    plant driven by the reference PD controller."""
    from reference.controllers import make_controller as make_reference_controller
    from reference.saturation import saturate

    from puma_contact.tasks.tasks import make_task

    s = resolve(overrides={"controller": "pd", **overrides})
    plant, task, ctrl = ReferencePlant(s), make_task(s), make_reference_controller(s)
    plant.reset(task.initial_q())
    ctrl.reset()
    m, d = plant.model, plant.data
    size = mujoco.mj_stateSize(m, STATE)
    samples = []
    for k in range(steps):
        meas = plant.measure()
        tau = saturate(ctrl.compute(meas, task.reference(meas.t)), plant.torque_limit)
        plant.actuate(tau)
        ctrl.advance(tau)
        before = np.empty(size)
        mujoco.mj_getState(m, d, before, STATE)
        force_before, slip_before = plant.wall_force(), plant._slip_rate.copy()
        plant.step()
        if k % every == 0:
            after = (d.qpos.copy(), d.qvel.copy(), d.time, plant.truth.copy(), plant.wall_force())
            samples.append((before, force_before, slip_before, *after))
    return s, samples


def fast_step(plant: Plant, before: np.ndarray, force_before: float, slip_before: np.ndarray) -> None:
    m, d = plant.model, plant.data
    mujoco.mj_setState(m, d, before, STATE)
    scalars = plant.arrays.scalars
    scalars[TIME], scalars[FORCE], scalars[SLIP_TIME] = d.time, force_before, -1.0
    plant.arrays.slip_rate[:] = slip_before  # the slip rate in the state's joint velocity
    plant.step()


def step_errors(plant: Plant, samples) -> float:
    worst = 0.0
    for before, force_before, slip_before, qpos, qvel, time, truth, force in samples:
        fast_step(plant, before, force_before, slip_before)
        d = plant.data
        assert d.time == time
        for got, want in ((d.qpos, qpos), (d.qvel, qvel), (plant.truth, truth), (plant.wall_force(), force)):
            scale = max(np.abs(want).max(), 1.0)
            worst = max(worst, float(np.abs(np.asarray(got) - want).max() / scale))
    return worst


PLANT_CASES = [{}, {"tau_d_amplitude": 5.0}, {"disturbance_seed": 3}, {"d_scale": 0.3, "dt": 0.0005}]


@pytest.mark.parametrize("overrides", PLANT_CASES)
def test_plant_step_matches_the_reference_step(overrides):
    s, samples = plant_steps(overrides)
    assert any(force > 0 for *_, force in samples)  # the contact is in the samples
    assert step_errors(Plant(plant_settings(s)), samples) < STEP_TOLERANCE


DISTURBANCE_COEFFICIENTS = ("friction", "tau_d_amplitude", "d_scale")


@pytest.mark.parametrize("field", DISTURBANCE_COEFFICIENTS)
def test_the_step_check_fails_when_a_disturbance_coefficient_changes_by_1e_6(field):
    s, samples = plant_steps({}, steps=300, every=10)
    plant = Plant(plant_settings(s))
    value = getattr(plant.arrays, field)
    indices = range(value.size) if isinstance(value, np.ndarray) else range(1)
    for i in indices:
        if isinstance(value, np.ndarray):
            changed = value.copy()
            changed[i] *= 1.0 + 1e-6
        else:
            changed = value * (1.0 + 1e-6)
        plant.arrays = PlantArrays(**{**plant.arrays._asdict(), field: changed})
        assert step_errors(plant, samples) > STEP_TOLERANCE, (field, i)
        plant.arrays = PlantArrays(**{**plant.arrays._asdict(), field: value})
