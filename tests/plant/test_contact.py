"""The measured force against the wall's own spring force, with the mismatched slip on.

The sensor reads the probe-plate contact; the wall's own model is k_e times the plate's
deflection (force_model). The plate has mass, so the two differ by its inertial force, and
where the probe really leaves the plate the sensor reads 0 while the plate springs back.
Everything else is an artefact: before the slip was motion, a jump of the joint positions
after every step opened the contact for single ticks (3.55 N RMS off k_e * deflection and
57 zero readings in 3000 ticks for PD on the table at d_scale 0.01).

These tests compute from the recorded arrays only (no metric of the package), so that they
run unchanged on older code.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import puma_contact
from puma_contact.robot.model import load_scene_model
from puma_contact.settings import WallSettings

SIDES = ("above", "below")
TRANSIENT = 2.0  # s: metrics.transient
PRESSED = 5.0  # N of k_e * deflection: the plate is clearly pressed
DURATION = 3.0


def run(side: str, controller: str, d_scale: float):
    result = puma_contact.run({"wall.side": side}, controller=controller, duration=DURATION, d_scale=d_scale)
    return result, result.arrays()


def sensor_off_spring(a: dict) -> tuple[float, int]:
    """(RMS of force - k_e * deflection, ticks reading 0 N while k_e * deflection > 5 N), after the transient."""
    late = a["t"] >= TRANSIENT
    off = a["force"][late] - a["force_model"][late]
    zero = int(np.sum((a["force"][late] <= 0.0) & (a["force_model"][late] > PRESSED)))
    return float(np.sqrt(np.mean(off**2))), zero


def plate_inertia(a: dict, mass: float, period: float) -> np.ndarray:
    """m times the plate's acceleration over the step each row's sensor reading is of (rows 2..)."""
    x = a["deflection"]
    return mass * (x[2:] - 2.0 * x[1:-1] + x[:-2]) / period**2


@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize("controller", ["pd", "arhfpc", "backstepping"])
@pytest.mark.parametrize("d_scale", [0.01, 0.1])
def test_the_sensor_reads_the_plates_spring_force_under_the_slip(side, controller, d_scale):
    result, a = run(side, controller, d_scale)
    assert result.status == "completed"
    rms, zero = sensor_off_spring(a)
    assert zero == 0, f"{zero} ticks read 0 N while the plate is pressed by more than {PRESSED} N"
    assert rms <= 0.5, f"RMS(force - k_e * deflection) = {rms:.3f} N"
    assert a["force_model"][a["t"] >= TRANSIENT].mean() > 10.0  # the plate is pressed: not vacuous


@pytest.mark.parametrize("side", SIDES)
def test_smcs_switching_shakes_the_plate_on_the_table_with_or_without_the_slip(side):
    """SMC's ks2 sgn(s) excites the undamped 0.2 kg plate: on the table its inertial force
    separates the sensor from k_e * deflection by about 2 N RMS already at d_scale 0, and the
    slip adds nothing to it; above, it stays within 0.5 N."""
    mass, period = float(load_scene_model().body("plate").subtreemass[0]), 0.001
    offs = {}
    for d_scale in (0.0, 0.1):
        result, a = run(side, "smc", d_scale)
        assert result.status == "completed"
        rms, zero = sensor_off_spring(a)
        assert zero == 0
        inertia = plate_inertia(a, mass, period)[a["t"][2:] >= TRANSIENT]
        offs[d_scale] = rms
        # What separates them is the plate's inertia: the two RMS agree to 0.05 N.
        assert abs(rms - float(np.sqrt(np.mean(inertia**2)))) <= 0.05
    if side == "above":
        assert max(offs.values()) <= 0.5
    else:
        assert offs[0.0] > 1.0
        assert offs[0.1] <= offs[0.0] + 0.1  # the slip does not add to it


@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize("controller", ["pd", "smc", "backstepping", "arhfpc"])
def test_the_sensor_is_the_plates_spring_plus_its_inertia_at_full_slip(side, controller):
    """While the probe presses the plate, the contact force is the plate's spring force at
    the step's start plus its mass times its acceleration over the step, to 1e-6 N: the
    sensor measures the plate and nothing else, at any d_scale."""
    result, a = run(side, controller, 1.0)
    mass = float(load_scene_model().body("plate").subtreemass[0])
    k_e = result.settings["wall"]["k_e"]
    balance = a["force"][2:] - k_e * a["deflection"][1:-1] - plate_inertia(a, mass, 0.001)
    pressed = (a["force"][2:] > 0.0) & (a["deflection"][1:-1] > 0.0)
    if not pressed.any():
        pytest.skip(f"{controller} never presses the plate at d_scale 1 on the {side} side")
    assert np.abs(balance[pressed]).max() < 1e-6


def tip_gaps(settings: dict, a: dict) -> np.ndarray:
    """The distance from the probe's tip sphere to the plate's face along the wall normal, m
    (positive: the tip is off the plate), per row, from the recorded q and deflection."""
    m = load_scene_model()
    d = mujoco.MjData(m)
    tip = m.geom("probe_tip").id
    wall = WallSettings.of(settings["wall"])
    gaps = np.empty(len(a["t"]))
    for k, (q, deflection) in enumerate(zip(a["q"], a["deflection"], strict=True)):
        d.qpos[:3] = q
        mujoco.mj_kinematics(m, d)
        face = wall.x_e + wall.into * deflection
        gaps[k] = wall.into * (face - d.geom_xpos[tip, 2]) - m.geom_size[tip, 0]
    return gaps


def test_a_zero_reading_while_the_plate_is_pressed_is_a_real_separation():
    """At d_scale 1 backstepping on the table reads 0 N on tens of ticks while k_e *
    deflection exceeds 5 N. Each such stretch is one where the tip has left the plate's face,
    as the geometry shows (the plate, 0.2 kg on 100 N/m, cannot follow the probe's pull): a
    reading is of the step that ends at its row, whose contact MuJoCo finds at the step's start
    (the row before), so the tip is off the face at some row from the one before the stretch."""
    result, a = run("below", "backstepping", 1.0)
    gaps = tip_gaps(result.settings, a)
    late = a["t"] >= TRANSIENT
    zero = np.flatnonzero(late & (a["force"] <= 0.0) & (a["force_model"] > PRESSED))
    assert len(zero) >= 10  # not vacuous
    stretches = np.split(zero, np.flatnonzero(np.diff(zero) > 1) + 1)
    for stretch in stretches:
        around = gaps[stretch[0] - 1 : stretch[-1] + 1]
        assert around.max() > 0.0, f"no separation in the stretch at t = {a['t'][stretch[0]]:.3f} s"
    # A reading of more than 5 N is of a step that started with the tip in the plate.
    reading = np.flatnonzero(late & (a["force"] > PRESSED))
    assert gaps[reading - 1].max() < 0.0
