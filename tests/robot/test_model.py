"""The MJCF PUMA 560 and NominalModel against an independent standard-DH reference.

The reference (tests/dh_reference.py) is written from the DH table of
shared/design/EXPERIMENT.md section 1 with the SOURCE inertias. The MJCF carries two
documented inertia fixes (link 1 (0, 0.35, 0) -> (0.175, 0.35, 0.175), link 3 Izz 0.0125 ->
0.020) and a 1e-6 kg link 1. Against the source values M may differ by the link-3 fix
(<= 0.0076 kg m^2); against the reference fed with the MJCF's fixed values everything must
agree to rounding.
"""

from __future__ import annotations

import dh_reference as ref
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from puma_contact.robot.model import load_robot_model, load_scene_model
from puma_contact.robot.nominal import NominalModel

N_CONFIGS = 60
SEED = 20240560

Q_LOW = np.deg2rad([-160.0, -45.0, -225.0])
Q_HIGH = np.deg2rad([160.0, 225.0, 45.0])

# The MJCF's documented modifications of the source table, for the "fixed" reference.
FIXED_INERTIA = ref.INERTIA_DIAG.copy()
FIXED_INERTIA[0] = [0.175, 0.35, 0.175]
FIXED_INERTIA[2, 2] = 0.020
FIXED_MASS = ref.MASS.copy()
FIXED_MASS[0] = 1e-6
FIXED = dict(mass=FIXED_MASS, inertia_diag=FIXED_INERTIA)

M_FIX_BOUND = 0.01  # documented link-3 fix, over the whole workspace
M_FIX_BOUND_Q0 = 0.0076


def random_configs(n: int = N_CONFIGS, seed: int = SEED) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(Q_LOW, Q_HIGH, size=(n, 3))


CONFIGS = random_configs()


@pytest.fixture(scope="module")
def nominal() -> NominalModel:
    return NominalModel()


@pytest.fixture(scope="module")
def robot():
    m = load_robot_model()
    return m, mujoco.MjData(m)


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return load_scene_model()


def site_pos(robot, q, name: str) -> np.ndarray:
    m, d = robot
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    return d.site(name).xpos.copy()


# --------------------------------------------------------------------------------------
# Reference self-checks (so a wrong reference cannot pass silently)


def test_reference_mass_matrix_matches_energy_form():
    """RNEA columns == sum m Jv^T Jv + Jw^T I Jw + armature (two independent routes)."""
    for q in CONFIGS[:10]:
        o, rots = ref.frames(q)
        M = np.diag(ref.ARMATURE)
        for i in range(6):
            pc = o[i + 1] + rots[i + 1] @ ref.COM[i]
            jv = np.zeros((3, 6))
            jw = np.zeros((3, 6))
            for j in range(i + 1):
                z = rots[j][:, 2]
                jv[:, j] = np.cross(z, pc - o[j])
                jw[:, j] = z
            inertia = rots[i + 1] @ np.diag(ref.INERTIA_DIAG[i]) @ rots[i + 1].T
            M = M + ref.MASS[i] * jv.T @ jv + jw.T @ inertia @ jw
        np.testing.assert_allclose(ref.mass_matrix(q), M, atol=1e-12)


def test_reference_matches_robotics_toolbox_at_qn():
    """Published output of Corke's Robotics Toolbox (Python) Puma560 at qn = (0, 45, 180, 0, 45, 0) deg.

    From the toolbox README notebook: p560.inertia(qn) and p560.gravload(qn), printed to 4
    significant digits (its formatter prints negative entries as 0, so only positive ones are
    compared; joints 4-6 diagonals include motor inertia we do not model, so they are skipped).
    """
    qn = np.array([0.0, np.pi / 4, np.pi, 0.0, np.pi / 4, 0.0])
    M = ref.mass_matrix(qn)
    published = {
        (0, 0): 3.659,
        (1, 1): 4.414,
        (2, 2): 0.9378,
        (0, 2): 0.1006,
        (1, 2): 0.3509,
        (1, 4): 0.00236,
        (2, 4): 0.00148,
    }
    for (i, j), value in published.items():
        assert M[i, j] == pytest.approx(value, rel=2e-3), (i, j)
        assert M[j, i] == pytest.approx(value, rel=2e-3), (j, i)
    g = ref.gravity_torque(qn)
    np.testing.assert_allclose(g[[1, 2, 4]], [31.64, 6.035, 0.02825], rtol=2e-3)
    assert abs(g[0]) < 1e-9


# --------------------------------------------------------------------------------------
# Kinematics


def test_flange_and_tcp_at_zero(robot, nominal):
    q0 = np.zeros(3)
    flange = np.array([0.4521, -0.15005, 1.10363])
    np.testing.assert_allclose(site_pos(robot, q0, "flange"), flange, atol=1e-9)
    np.testing.assert_allclose(ref.flange(q0), flange, atol=1e-9)
    tcp = site_pos(robot, q0, "tcp")
    np.testing.assert_allclose(tcp, flange + [0.0, 0.0, 0.11], atol=1e-9)
    assert abs(tcp[2] - 1.21363) <= 1e-9
    assert abs(ref.tcp(q0)[2] - 1.21363) <= 1e-9
    nominal.update(q0, np.zeros(3))
    assert abs(nominal.tcp[2] - 1.21363) <= 1e-9


@pytest.mark.parametrize("idx", range(N_CONFIGS))
def test_flange_tcp_positions(robot, nominal, idx):
    q = CONFIGS[idx]
    np.testing.assert_allclose(site_pos(robot, q, "flange"), ref.flange(q), atol=1e-6)
    np.testing.assert_allclose(site_pos(robot, q, "tcp"), ref.tcp(q), atol=1e-6)
    nominal.update(q, np.zeros(3))
    np.testing.assert_allclose(nominal.tcp, ref.tcp(q), atol=1e-6)


def test_body_frames_and_coms_match_dh(robot):
    """Body link k carries DH frame k-1 turned by q_k; its COM is o_k + R_k r_k."""
    m, d = robot
    for q in CONFIGS[:20]:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        o, rots = ref.frames(q)
        q6 = np.concatenate([q, np.zeros(3)])
        for k in range(1, 7):
            body = d.body(f"link{k}")
            c, s = np.cos(q6[k - 1]), np.sin(q6[k - 1])
            rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            np.testing.assert_allclose(body.xpos, o[k - 1], atol=1e-9)
            np.testing.assert_allclose(body.xmat.reshape(3, 3), rots[k - 1] @ rz, atol=1e-9)
            com = o[k] + rots[k] @ ref.COM[k - 1]
            np.testing.assert_allclose(body.xipos, com, atol=1e-9)


@pytest.mark.parametrize("idx", range(N_CONFIGS))
def test_tcp_jacobian(nominal, idx):
    q = CONFIGS[idx]
    nominal.update(q, np.zeros(3))
    np.testing.assert_allclose(nominal.jac, ref.tcp_jacobian(q), atol=1e-6)


def test_reference_jacobian_is_derivative_of_tcp():
    h = 1e-6
    for q in CONFIGS[:10]:
        fd = np.column_stack([(ref.tcp(q + h * e) - ref.tcp(q - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(ref.tcp_jacobian(q), fd, atol=1e-8)


# --------------------------------------------------------------------------------------
# Dynamics against the reference


def test_mass_matrix_against_source_table(nominal):
    """Unscaled M vs the source-inertia reference: only the link-3 fix (bounded) differs."""
    worst = 0.0
    for q in CONFIGS:
        nominal.update(q, np.zeros(3))
        worst = max(worst, np.abs(nominal.M - ref.M3(q)).max())
    assert worst <= M_FIX_BOUND, worst

    nominal.update(np.zeros(3), np.zeros(3))
    diff0 = np.abs(nominal.M - ref.M3(np.zeros(3))).max()
    assert 1e-4 < diff0 <= M_FIX_BOUND_Q0, diff0


def test_mass_matrix_against_fixed_table(nominal):
    """With the MJCF's documented fixes fed to the reference, M agrees to armature rounding."""
    for q in CONFIGS:
        nominal.update(q, np.zeros(3))
        np.testing.assert_allclose(nominal.M, ref.M3(q, **FIXED), atol=1e-6)


def test_link1_fix_does_not_change_m():
    for q in CONFIGS[:10]:
        inertia = ref.INERTIA_DIAG.copy()
        inertia[0] = FIXED_INERTIA[0]
        mass = ref.MASS.copy()
        mass[0] = 1e-6
        np.testing.assert_allclose(ref.M3(q, inertia_diag=inertia, mass=mass), ref.M3(q), atol=1e-12)
        np.testing.assert_allclose(ref.G3(q, mass=mass), ref.G3(q), atol=1e-12)


@pytest.mark.parametrize("idx", range(N_CONFIGS))
def test_gravity(nominal, idx):
    q = CONFIGS[idx]
    nominal.update(q, np.zeros(3))
    np.testing.assert_allclose(nominal.G, ref.G3(q), atol=1e-6)


def test_coriolis_against_reference(nominal):
    rng = np.random.default_rng(SEED + 1)
    for q in CONFIGS:
        qd = rng.uniform(-2.0, 2.0, 3)
        nominal.update(q, qd)
        cqd = nominal.coriolis_qd()
        # The reference with the MJCF's inertias: exact up to rounding.
        np.testing.assert_allclose(cqd, ref.Cqd3(q, qd, **FIXED), atol=1e-6)
        # Same thing through the definition RNEA(q, qd, 0) - G with gravity on.
        g = ref.rnea(q, np.zeros(3), np.zeros(3), **FIXED)[:3]
        full = ref.rnea(q, qd, np.zeros(3), **FIXED)[:3]
        np.testing.assert_allclose(cqd, full - g, atol=1e-6)
        # Against the source inertias only the link-3 fix differs, bounded by ~0.0075 |qd|^2.
        assert np.abs(cqd - ref.Cqd3(q, qd)).max() <= M_FIX_BOUND * (qd @ qd)
        # C(q, qd) v at v = qd is C(q, qd) qd.
        np.testing.assert_allclose(nominal.coriolis(qd), cqd, atol=1e-9)


# --------------------------------------------------------------------------------------
# Properties

angles = st.tuples(*[st.floats(float(lo), float(hi), allow_nan=False) for lo, hi in zip(Q_LOW, Q_HIGH, strict=False)])
velocities = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3)
unit_vectors = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=50, deadline=None)
@given(q=angles)
def test_mass_matrix_spd(nominal, q):
    nominal.update(np.array(q), np.zeros(3))
    M = nominal.M.copy()
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0.0


def coriolis_matrix(nominal: NominalModel) -> np.ndarray:
    return np.column_stack([nominal.coriolis(e) for e in np.eye(3)])


@settings(max_examples=50, deadline=None)
@given(q=angles, qd=velocities, e=unit_vectors)
def test_mdot_minus_2c_skew(nominal, q, qd, e):
    """Property 2: Mdot - 2C is skew-symmetric for the Christoffel C."""
    q, qd, e = np.array(q), np.array(qd), np.array(e) / np.linalg.norm(e)
    h = 1e-6
    nominal.update(q + h * qd, qd)
    m_plus = nominal.M.copy()
    nominal.update(q - h * qd, qd)
    m_minus = nominal.M.copy()
    mdot = (m_plus - m_minus) / (2 * h)
    nominal.update(q, qd)
    C = coriolis_matrix(nominal)
    N = mdot - 2.0 * C
    assert abs(e @ N @ e) <= 1e-6
    np.testing.assert_allclose(N + N.T, np.zeros((3, 3)), atol=1e-6)
    # The Christoffel C really is C(q, qd): C qd equals the bias force minus gravity.
    np.testing.assert_allclose(C @ qd, nominal.coriolis_qd(), atol=1e-9)


def test_uncertainty_scaling():
    exact, scaled = NominalModel(), NominalModel(dM=0.4, dC=0.5, dG=0.2)
    rng = np.random.default_rng(SEED + 2)
    for q in CONFIGS[:10]:
        qd = rng.uniform(-2.0, 2.0, 3)
        v = rng.uniform(-1.0, 1.0, 3)
        exact.update(q, qd)
        scaled.update(q, qd)
        np.testing.assert_allclose(scaled.M, 0.6 * exact.M, atol=1e-12)
        np.testing.assert_allclose(scaled.G, 0.8 * exact.G, atol=1e-12)
        np.testing.assert_allclose(scaled.coriolis(v), 0.5 * exact.coriolis(v), atol=1e-12)
        np.testing.assert_allclose(scaled.coriolis_qd(), 0.5 * exact.coriolis_qd(), atol=1e-12)
        np.testing.assert_allclose(scaled.tcp, exact.tcp, atol=0)
        np.testing.assert_allclose(scaled.jac, exact.jac, atol=0)


# --------------------------------------------------------------------------------------
# MJCF content


def test_link1_mass_negligible(robot):
    m, _ = robot
    assert 0.0 < m.body("link1").mass[0] < 1e-5


def test_scene_names(scene):
    m = scene

    def names(obj, count):
        return {mujoco.mj_id2name(m, obj, i) for i in range(count)}

    bodies = names(mujoco.mjtObj.mjOBJ_BODY, m.nbody)
    assert {f"link{k}" for k in range(1, 7)} | {"plate"} <= bodies
    joints = names(mujoco.mjtObj.mjOBJ_JOINT, m.njnt)
    assert {"joint1", "joint2", "joint3", "plate_z"} <= joints
    assert {"flange", "tcp"} <= names(mujoco.mjtObj.mjOBJ_SITE, m.nsite)
    actuators = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    assert actuators == ["motor1", "motor2", "motor3"]
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-50, 50], [-50, 50], [-30, 30]], atol=0)
    assert all(m.actuator_ctrllimited)
    armature = np.array([m.joint(f"joint{k}").armature[0] for k in (1, 2, 3)])
    np.testing.assert_allclose(armature, [0.784030, 2.324815, 0.576873], atol=1e-6)
    np.testing.assert_allclose(armature, ref.JM * ref.GEAR**2, atol=1e-5)


def test_scene_steps_without_warnings(scene):
    m = scene
    d = mujoco.MjData(m)
    for key in range(m.nkey):
        mujoco.mj_resetDataKeyframe(m, d, key)
        mujoco.mj_forward(m, d)
    mujoco.mj_resetData(m, d)
    rng = np.random.default_rng(SEED + 3)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(1000):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    for i in range(mujoco.mjtWarning.mjNWARNING.value):
        assert d.warning[i].number == 0, mujoco.mjtWarning(i).name
    assert np.all(np.isfinite(d.qpos))
