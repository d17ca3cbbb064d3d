"""ARHFPC, the paper's adaptive robust hybrid force/position controller (section III).

Per tick (EXPERIMENT.md section 7): x1~ (14), virtual control (16), command filter (18),
x2~ (19), RBF network (10)-(12), position law (24), ADS (26)-(27), observer (31), fuzzy PI
force loop (42)-(45), hybrid sum (46). States advance once per tick after the saturated
torque is known: the filter exactly, the ADS linearly implicitly, the rest by forward Euler.
"""

from __future__ import annotations

import numpy as np

from puma_contact.settings import Settings
from puma_contact.tasks.tasks import Reference
from reference.controllers.base import HybridController
from reference.filters import LowPassFilter
from reference.force import FuzzyPIForceLoop
from reference.model import N_JOINTS
from reference.observers import DisturbanceObserver
from reference.plant import Measurement
from reference.rbf import adaptive_law, diagonal_centres, rbf_features
from reference.saturation import auxiliary_saturation_system


def virtual_control(x1_err: np.ndarray, qd_d: np.ndarray, d_hat: np.ndarray, k1: np.ndarray) -> np.ndarray:
    """alpha = -K1 x1~ + x_d' - d^, paper (16)."""
    return -k1 * x1_err + qd_d - d_hat


def position_law(
    coriolis_v: np.ndarray,
    gravity: np.ndarray,
    inertia_vdot: np.ndarray,
    x1_err: np.ndarray,
    x2_err: np.ndarray,
    k2: np.ndarray,
    network: np.ndarray,
) -> np.ndarray:
    """tau_s = C0 v + G0 + M0 v' - x1~ - K2 x2~ + W^T S(Z), paper (24)."""
    return coriolis_v + gravity + inertia_vdot - x1_err - k2 * x2_err + network


class ARHFPC(HybridController):
    name = "arhfpc"
    internal_groups = (
        ("x1_err", 3),
        ("x2_err", 3),
        ("v", 3),
        ("d_hat", 3),
        ("theta", 3),
        ("w_norm", 3),
        ("kp", 1),
        ("ki", 1),
        ("force_cmd", 1),
        ("tau_a", 3),
    )

    def __init__(self, settings: Settings) -> None:
        p = settings["arhfpc"]
        self.p = p
        super().__init__(settings)
        self.k0, self.k1, self.k2, self.ka = (np.array(p[k]) for k in ("k0", "k1", "k2", "ka"))
        self.filter = LowPassFilter(p["t0"], self.period, N_JOINTS)
        self.observer = DisturbanceObserver(p["observer"], np.array(p["observer_gain"]), self.period)
        self.centres = diagonal_centres(p["rbf_nodes"], *p["rbf_range"])
        self.weights = np.zeros((N_JOINTS, p["rbf_nodes"]))
        self.theta = np.zeros(N_JOINTS)
        self._reset_states()

    def _make_force_loop(self, settings: Settings) -> FuzzyPIForceLoop:
        p = settings["arhfpc"]
        return FuzzyPIForceLoop(
            p["kp0"],
            p["ki0"],
            self.period,
            p["fuzzy_error_scale"],
            p["fuzzy_rate_scale"],
            p["dkp_step"],
            p["dki_step"],
        )

    def _reset_states(self) -> None:
        self.filter.reset()
        self.observer.reset()
        self.weights[:] = 0.0
        self.theta = np.zeros(N_JOINTS)
        self.alpha = np.zeros(N_JOINTS)
        self.v = np.zeros(N_JOINTS)
        self.x2_err = np.zeros(N_JOINTS)
        self.features = np.zeros(self.p["rbf_nodes"])
        self.qd = np.zeros(N_JOINTS)
        self.qdd_d = np.zeros(N_JOINTS)
        self.force = 0.0
        self.tau_cmd = np.zeros(N_JOINTS)

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom = self.nominal
        d_hat = self.observer.disturbance_observer(meas.q, self.x1_err_rate)
        self.alpha = virtual_control(self.x1_err, ref.qd, d_hat, self.k1)
        self.v, v_dot = self.filter.output(self.alpha)
        self.x2_err = meas.qd - self.v  # (19)
        z = np.concatenate([meas.q, meas.qd, self.v, v_dot])  # (23)
        self.features = rbf_features(z, self.centres, self.p["rbf_width"])
        tau_s = position_law(
            nom.coriolis(self.v),
            nom.G,
            nom.M @ v_dot,
            self.x1_err,
            self.x2_err,
            self.k2,
            self.weights @ self.features,
        )
        self.qd, self.qdd_d, self.force = meas.qd, ref.qdd, meas.force
        self.tau_cmd = tau_s + self.ka * self.theta  # (27)
        return self.tau_cmd

    def advance(self, applied: np.ndarray) -> None:
        nom, p = self.nominal, self.p
        # The hybrid torque is outside tau_c, so the saturation excess of (26) is measured
        # against the whole commanded torque: dtau = sat(tau) - tau.
        commanded = self.tau_cmd + self.force_torque
        delta_tau = applied - commanded
        self.theta = auxiliary_saturation_system(self.theta, self.x2_err, delta_tau, self.k0, p["omega"], self.period)
        self.weights += self.period * adaptive_law(
            self.weights, self.features, self.x2_err, p["adaptation_gain"], p["leakage"]
        )
        # Observer model term (D8): Gamma = -M0^-1 (C0 q' + G0) - x_d'', Psi tau with the
        # applied torque plus the measured wall force's joint torque J^T (0, 0, -lambda).
        m_inv = np.linalg.inv(nom.M)
        gamma = -m_inv @ (nom.coriolis_qd() + nom.G) - self.qdd_d
        psi_tau = m_inv @ (applied - self.force * nom.jac[2])
        self.observer.advance(self.qd, gamma, psi_tau)
        self.filter.advance(self.alpha)
        super().advance(applied)

    def internals(self) -> np.ndarray:
        w_norm = np.linalg.norm(self.weights, axis=1)
        fl = self.force_loop
        return np.concatenate(
            [
                self.x1_err,
                self.x2_err,
                self.v,
                self.observer.estimate,
                self.theta,
                w_norm,
                [fl.kp, fl.ki, self.force_cmd],
                self.ka * self.theta,
            ]
        )
