"""puma_contact.plant.walls.compliant_wall on small models of its own (no PUMA): the contact force
is k * deflection at rest, the damped plate is the oscillator of its mass, k and c, and under
a moving probe the force is the plate's spring plus its inertia."""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import cli

from puma_contact.plant.walls import WallError, compliant_wall

H = 0.001  # s: the time step of every model here
DOC = Path(__file__).resolve().parents[2] / "docs" / "compliant-contact.md"
PROBE = """<body name="probe" pos="{pos}" zaxis="{axis}" gravcomp="1">
  <joint name="probe" type="slide" axis="0 0 1" damping="{probe_damping}"/>
  <geom name="tip" type="sphere" size="0.02" mass="{probe_mass}"/>
</body>"""


def model(wall: str, bodies: str = "", gravity: str = "0 0 -9.81") -> mujoco.MjModel:
    """A world with `bodies` and the wall's file included."""
    xml = f"""<mujoco><option timestep="{H}" gravity="{gravity}" integrator="implicitfast"/>
      <worldbody>{bodies}</worldbody><include file="wall.xml"/></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml, {"wall.xml": wall.encode()})


def sensor_force(m: mujoco.MjModel, d: mujoco.MjData, name: str = "wall_contacts") -> float:
    """The summed normal force of the found contacts, N (the sensor's slots: found, force x3)."""
    s = m.sensor(name)
    data = d.sensordata[s.adr[0] : s.adr[0] + s.dim[0]].reshape(-1, 4)
    return float(data[data[:, 0] > 0, 1].sum())


def contact_force(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    """The same from `mj_contactForce`, summed over the contacts."""
    out, total = np.zeros(6), 0.0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, out)
        total += out[0]
    return total


def press(normal, at, k: float, force: float, seconds: float = 3.0):
    """A 0.5 kg probe on a slide joint along -normal, pushed into the wall with `force`;
    (model, data, deflection, sensor force) at the end."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    start = np.asarray(at, float) + 0.03 * n  # tip 1 cm off the face
    probe = PROBE.format(pos=" ".join(map(str, start)), axis=" ".join(map(str, -n)), probe_damping=0, probe_mass=0.5)
    m = model(compliant_wall(k, damping_ratio=1.0, normal=normal, at=at, probe_geom="tip"), probe)
    d = mujoco.MjData(m)
    d.qfrc_applied[m.joint("probe").dofadr[0]] = force
    mujoco.mj_step(m, d, nstep=int(seconds / H))
    return m, d, float(d.qpos[m.joint("wall_z").qposadr[0]]), sensor_force(m, d)


@pytest.mark.parametrize("k", [100.0, 1000.0, 10000.0])
def test_a_probe_pressing_with_a_known_force_deflects_the_wall_by_force_over_k(k):
    force = 20.0
    m, d, deflection, measured = press((0, 0, -1), (0, 0, 1.0), k, force)
    assert deflection > 0.0
    assert measured == pytest.approx(force, rel=0.01)
    assert measured == pytest.approx(k * deflection, rel=0.01)
    assert contact_force(m, d) == pytest.approx(measured, rel=1e-9)  # the two readings agree


def test_a_dropped_free_body_comes_to_rest_on_its_weight():
    k, mass = 2000.0, 1.0
    ball = f"""<body name="ball" pos="0.1 -0.2 0.5"><freejoint/>
      <geom name="ball" type="sphere" size="0.05" mass="{mass}"/></body>"""
    m = model(compliant_wall(k, damping_ratio=1.0, normal=(0, 0, 1), at=0.2, probe_geom="ball"), ball)
    d = mujoco.MjData(m)
    peak = 0.0
    for _ in range(4000):
        mujoco.mj_step(m, d)
        peak = max(peak, sensor_force(m, d))
    deflection = float(d.qpos[m.joint("wall_z").qposadr[0]])
    weight = mass * 9.81
    assert peak > 2.0 * weight  # it fell and hit the wall
    assert sensor_force(m, d) == pytest.approx(weight, rel=0.01)
    assert k * deflection == pytest.approx(weight, rel=0.01)
    assert d.xpos[m.body("wall").id][2] == pytest.approx(0.2 - deflection)  # pushed down along its axis


def test_a_wall_tilted_by_30_degrees_pushes_back_along_its_normal():
    tilt = math.radians(30.0)
    normal = (math.sin(tilt), 0.0, -math.cos(tilt))
    at = (0.3, 0.1, 1.0)
    k, force = 500.0, 15.0
    m, d, deflection, measured = press(normal, at, k, force)
    assert measured == pytest.approx(force, rel=0.01)
    assert measured == pytest.approx(k * deflection, rel=0.01)
    # The contact's normal (its frame's first row, from the probe to the plate) is -normal,
    # and the plate moved by the deflection along -normal.
    assert d.ncon == 1
    np.testing.assert_allclose(d.contact[0].frame[:3], -np.asarray(normal), atol=1e-9)
    np.testing.assert_allclose(d.xpos[m.body("wall").id], np.asarray(at) - deflection * np.asarray(normal), atol=1e-12)


def free_oscillation(wall: str, push: float, seconds: float = 2.0) -> np.ndarray:
    """The plate's deflection, m, per step after a velocity kick of `push` m/s, no probe."""
    m = model(wall)
    d = mujoco.MjData(m)
    d.qvel[0] = push
    x = np.empty(int(seconds / H))
    for i in range(len(x)):
        mujoco.mj_step(m, d)
        x[i] = d.qpos[0]
    return x


def frequency_and_decay(x: np.ndarray) -> tuple[float, float]:
    """(damped angular frequency, rad/s, from the upward zero crossings; decay rate, 1/s,
    from the successive positive peaks' logarithmic decrement)."""
    t = np.arange(1, len(x) + 1) * H
    up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    crossings = t[up] - x[up + 1] * H / (x[up + 1] - x[up])  # linear interpolation
    period = float(np.mean(np.diff(crossings)))
    peaks = [x[a:b].max() for a, b in itertools.pairwise(up)]
    decay = float(np.mean(np.diff(np.log(peaks)))) / -period
    return 2.0 * math.pi / period, decay


@pytest.mark.parametrize(("damping", "damping_ratio"), [(3.0, None), (None, 0.05), (None, 0.2)])
def test_the_damped_plate_is_the_oscillator_of_its_mass_k_and_c(damping, damping_ratio):
    k, mass = 400.0, 0.25
    wall = compliant_wall(k, damping=damping, damping_ratio=damping_ratio, mass=mass, one_sided=False)
    c = damping if damping is not None else damping_ratio * 2.0 * math.sqrt(k * mass)
    omega, decay = frequency_and_decay(free_oscillation(wall, push=0.05))
    sigma = c / (2.0 * mass)
    assert decay == pytest.approx(sigma, rel=0.05)
    assert omega == pytest.approx(math.sqrt(k / mass - sigma**2), rel=0.05)


def test_the_one_sided_plate_stays_on_its_stop_when_pulled_out():
    x = free_oscillation(compliant_wall(400.0, damping_ratio=0.0, mass=0.25), push=-0.05)
    assert x.min() > -1e-3  # the stop at rest holds it (a soft stop: under a millimetre)
    assert abs(x[-1]) < 1e-4


def test_under_a_probe_moving_at_constant_velocity_the_force_is_the_spring_plus_the_plates_inertia():
    """A mocap probe (infinitely massive, moved at 0.05 m/s into the plate): per step, the
    contact force is k times the deflection at the step's start plus the plate's mass times
    its acceleration over the step, and once the plate moves with the probe it is k * deflection."""
    k, mass, speed = 1000.0, 0.2, 0.05
    probe = '<body name="probe" mocap="true" pos="0 0 0.97"><geom name="tip" type="sphere" size="0.02"/></body>'
    m = model(compliant_wall(k, damping_ratio=0.0, mass=mass, at=1.0, probe_geom="tip"), probe)
    d = mujoco.MjData(m)
    steps = 3000
    x, f = np.zeros(steps + 1), np.zeros(steps)
    for i in range(steps):
        d.mocap_pos[0, 2] = 0.97 + speed * i * H
        mujoco.mj_step(m, d)
        f[i], x[i + 1] = sensor_force(m, d), d.qpos[0]
    # Row i: the step from x[i] to x[i + 1]; the acceleration over it needs x[i - 1] too.
    inertia = mass * (x[2:] - 2.0 * x[1:-1] + x[:-2]) / H**2
    balance = f[1:] - k * x[1:-1] - inertia
    pressed = f[1:] > 0.0
    assert pressed.sum() > 2000  # the probe reached the plate and pushed it
    assert np.abs(balance[pressed]).max() < 1e-6
    late = np.arange(1, steps) * H > 1.5
    np.testing.assert_allclose(f[1:][late], k * x[1:-1][late], rtol=0.01)
    assert f[-1] > 30.0  # not vacuous: the plate is pushed in by several centimetres


def test_the_fragment_is_text_with_the_named_parts():
    text = compliant_wall(100.0, damping_ratio=0.0, name="plate", probe_geom="probe_tip")
    for part in (
        'body name="plate"',
        'joint name="plate_z"',
        'pair name="probe_plate"',
        'contact name="plate_contacts"',
    ):
        assert part in text
    assert "<pair" not in compliant_wall(100.0, damping=0.0)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"k": 0.0, "damping": 0.0}, "k"),
        ({"k": float("nan"), "damping": 0.0}, "k"),
        ({"k": 100.0}, "damping"),
        ({"k": 100.0, "damping": 1.0, "damping_ratio": 0.1}, "damping"),
        ({"k": 100.0, "damping": -1.0}, "damping"),
        ({"k": 100.0, "damping_ratio": -0.1}, "damping_ratio"),
        ({"k": 100.0, "damping": 0.0, "mass": 0.0}, "mass"),
        ({"k": 100.0, "damping": 0.0, "travel": -1.0}, "travel"),
        ({"k": 100.0, "damping": 0.0, "normal": (0, 0, 0)}, "normal"),
        ({"k": 100.0, "damping": 0.0, "normal": (0, 1)}, "normal"),
        ({"k": 100.0, "damping": 0.0, "at": (0, 1)}, "at"),
        ({"k": 100.0, "damping": 0.0, "size": (1, 1, 0)}, "size"),
        ({"k": 100.0, "damping": 0.0, "name": 'a"b'}, "name"),
        ({"k": 100.0, "damping": 0.0, "probe_geom": "a b"}, "probe_geom"),
        ({"k": 100.0, "damping": 0.0, "probe_geom": 5}, "probe_geom"),
        ({"k": 100.0, "damping": 0.0, "timeconst": 0.0}, "timeconst"),
    ],
)
def test_bad_arguments_are_named(kwargs, parameter):
    with pytest.raises(WallError) as caught:
        compliant_wall(**kwargs)
    assert caught.value.parameter == parameter
    assert str(caught.value).startswith(f"{parameter}: ")


def test_the_command_prints_the_functions_fragment():
    proc = cli("wall-mjcf", "--k", "100", "--damping-ratio", "0", "--normal", "0,0,-1", "--at", "1.0", "--probe", "tip")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == compliant_wall(100.0, damping_ratio=0.0, normal=(0, 0, -1), at=1.0, probe_geom="tip")
    assert proc.stdout in DOC.read_text()  # docs/compliant-contact.md quotes it


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (("--k", "-1", "--damping", "0"), "--k"),
        (("--k", "100"), "--damping"),
        (("--k", "100", "--damping", "0", "--normal", "0,0,0"), "--normal"),
        (("--k", "100", "--damping", "0", "--at", "x"), "--at"),
        (("--k", "100", "--damping", "0", "--probe", "a<b"), "--probe"),
        (("--k", "100", "--damping-ratio", "-2"), "--damping-ratio"),
    ],
)
def test_the_command_reports_bad_input_in_one_line(args, option):
    proc = cli("wall-mjcf", *args)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.startswith(f"puma-contact: error: {option}")
    assert proc.stderr.count("\n") == 1


def test_the_docs_example_runs_and_reads_k_times_the_deflection():
    """examples/compliant_wall.py, quoted in docs/compliant-contact.md."""
    example = Path(__file__).resolve().parents[2] / "examples" / "compliant_wall.py"
    proc = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    numbers = [float(v) for v in re.findall(r"-?\d+\.\d+", proc.stdout)]
    deflection_mm, spring, sensor, inside_um = numbers
    assert sensor == pytest.approx(10.0, rel=0.01)  # the push
    assert spring == pytest.approx(sensor, rel=0.01)
    assert deflection_mm == pytest.approx(10.0 / 500.0 * 1e3, rel=0.01)
    assert 0.0 < inside_um < 1000.0  # the stiff contact's own penetration is small


def test_a_negative_solref_stiffness_is_an_acceleration_per_metre_not_n_per_m():
    """Why the plate: with solref="-1000 -50" a 1 kg and a 4 kg ball sink equally deep into a
    plane, so the force per metre of penetration grows with the mass (docs/compliant-contact.md)."""
    depths = {}
    for mass in (1.0, 4.0):
        xml = f"""<mujoco><option timestep="{H}"/><worldbody><geom type="plane" size="1 1 0.1"/>
          <body pos="0 0 0.1"><freejoint/><geom type="sphere" size="0.1" mass="{mass}" solref="-1000 -50"/></body>
          </worldbody></mujoco>"""
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, nstep=3000)
        depths[mass] = -d.contact[0].dist
    assert depths[4.0] == pytest.approx(depths[1.0], rel=1e-3)
    assert 0.5e-3 < depths[1.0] < 0.8e-3  # 0.637 mm with MuJoCo 4.0.1


@pytest.mark.parametrize(("omega_h", "stable"), [(1.9, True), (2.1, False)])
def test_the_time_step_must_resolve_the_plate(omega_h, stable):
    """The plate's spring is integrated explicitly: its free oscillation stays bounded for
    h sqrt(k / mass) < 2 and blows up above."""
    mass = 0.2
    k = mass * (omega_h / H) ** 2
    m = model(compliant_wall(k, damping_ratio=0.0, mass=mass, one_sided=False))
    d = mujoco.MjData(m)
    d.qvel[0] = 0.01
    peak = 0.0
    for _ in range(1000):
        mujoco.mj_step(m, d)
        peak = max(peak, abs(d.qpos[0]))
    assert (peak < 1e-3) == stable, peak


def test_the_projects_scene_holds_the_functions_plate():
    """assets/scene.xml's plate body, contact pair and sensor are compliant_wall's lines for the
    scene's values (the plant sets x_e, k_e and the damping at run time)."""
    from puma_contact.plant.plant import PLATE_TRAVEL
    from puma_contact.robot.resources import assets_dir

    scene = (assets_dir() / "scene.xml").read_text()
    lines = compliant_wall(
        100.0,
        damping_ratio=0.0,
        mass=0.2,
        travel=PLATE_TRAVEL,
        at=1.0,
        size=(1.5, 1.5, 0.005),
        name="plate",
        probe_geom="probe_tip",
    ).splitlines()
    start = lines.index("  <worldbody>") + 1
    body = "\n".join(lines[start : lines.index("  </worldbody>")])
    pair = next(line for line in lines if "<pair " in line)
    sensor = next(line for line in lines if "<contact name=" in line)
    for part in (body, pair, sensor):
        assert part in scene, part
