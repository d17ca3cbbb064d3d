"""Run metrics (docs/experiment.md, Metrics), accumulated block by block from recorded rows.

Streaming keeps memory flat on long runs; `compute_metrics` feeds whole arrays (e.g. read
back from an MCAP file) through the same accumulator, so both give the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from puma_contact.recording.signals import Layout
from puma_contact.settings import MetricsSettings, Settings, metrics_settings


def rse_terms(e: np.ndarray, force_error: np.ndarray) -> np.ndarray:
    """The ticks' terms of I_RSE (68), the mean of sqrt(e1^2 + e2^2 + e3^2 + lambda~^2):
    joint errors e (n, 3) rad or one tick's (3,), force errors lambda~ (n,) N or one."""
    return np.sqrt(np.sum(e * e, axis=-1) + force_error * force_error)


class MetricsAccumulator:
    """Sums, maxima and crossing times over the rows seen so far."""

    def __init__(self, layout: Layout, m: MetricsSettings) -> None:
        self._layout = layout
        # Tick times are sums of float steps (tick 2000 is at 1.9999999999996 s): compare them
        # with the windows' starts to within half a control period.
        self._slack = 0.5 * m.control_period
        self._transient = m.transient - self._slack
        self._band = m.settle_band
        self._hold = m.settle_hold
        self._grace = m.contact_grace - self._slack
        self._period = m.control_period
        self._limit = np.array(m.torque_limit)
        self._has_observer = "d_hat" in layout.slices
        self._plate_mass = m.plate_mass
        self._two_sided = m.two_sided
        self.n = 0
        self._rse = 0.0
        self._rse_joint = 0.0
        self._rse_force = 0.0
        self._e2 = np.zeros(3)
        self._n_late = 0
        self._f2 = 0.0
        self._fmax = 0.0
        self._settle_start = math.nan  # time of the first tick of the final in-band stretch
        self._n_in_band = 0  # ticks in that stretch
        self._taumax = np.zeros(3)
        self._n_sat = 0
        self._n_sat_joint = np.zeros(3, dtype=np.int64)
        self._obs2 = 0.0
        self._n_lost = 0
        self._n_tension = 0
        self._n_assessed = 0  # ticks after the grace time: without any, contact is not assessed
        self._n_limit = 0
        self._sensor2 = 0.0
        self._inertia2 = 0.0
        self._last_deflections = np.full(2, math.nan)  # the two rows before this block

    def update(self, rows: np.ndarray) -> None:
        if len(rows) == 0:
            return
        L = self._layout
        t = rows[:, L["t"]][:, 0]
        e = rows[:, L["q"]] - rows[:, L["q_d"]]
        ferr = rows[:, L["force"]][:, 0] - rows[:, L["force_d"]][:, 0]
        self.n += len(rows)
        self._rse += float(rse_terms(e, ferr).sum())
        e2 = np.sum(e * e, axis=1)
        # Its two parts, rad and N, which (68) adds: mean |x1~| and mean |lambda~|.
        self._rse_joint += float(np.sqrt(e2).sum())
        self._rse_force += float(np.abs(ferr).sum())
        self._e2 += np.sum(e * e, axis=0)
        late = t >= self._transient
        self._n_late += int(late.sum())
        self._f2 += float(np.sum(ferr[late] ** 2))
        # The sensor against the wall's own spring force k_e * deflection, and the plate's
        # inertial force that may legitimately separate them while the probe presses it: its
        # mass times the second difference of the recorded deflection (the two rows before
        # this block included). Off the contact the plate's stop impacts are not the sensor's.
        force = rows[:, L["force"]][:, 0]
        self._sensor2 += float(np.sum((force[late] - rows[late, L["force_model"]][:, 0]) ** 2))
        deflection = np.concatenate([self._last_deflections, rows[:, L["deflection"]][:, 0]])
        self._last_deflections = deflection[-2:]
        accel = (deflection[2:] - 2.0 * deflection[1:-1] + deflection[:-2]) / self._period**2
        pressed = late & (force > 0.0) & np.isfinite(accel)
        self._inertia2 += float(np.sum((self._plate_mass * accel[pressed]) ** 2))
        if late.any():
            self._fmax = max(self._fmax, float(np.abs(ferr[late]).max()))
        outside = np.flatnonzero(np.abs(ferr) > self._band)
        if len(outside):
            first_in = outside[-1] + 1
            self._n_in_band = len(rows) - first_in
            self._settle_start = float(t[first_in]) if first_in < len(rows) else math.nan
        else:
            if self._n_in_band == 0:
                self._settle_start = float(t[0])
            self._n_in_band += len(rows)
        tau_cmd = rows[:, L["tau_cmd"]]
        self._taumax = np.maximum(self._taumax, np.abs(tau_cmd).max(axis=0))
        over = np.abs(tau_cmd) > self._limit
        self._n_sat += int(np.any(over, axis=1).sum())
        self._n_sat_joint += over.sum(axis=0)
        if self._has_observer:
            err = rows[:, L["d"]] - rows[:, L["d_hat"]]
            self._obs2 += float(np.sum(err * err))
        self._n_limit += int(np.sum(rows[:, L["at_limit"]][:, 0] > 0))
        after_grace = t >= self._grace
        self._n_assessed += int(np.sum(after_grace))
        if self._two_sided:  # a spring that pulls on the free side is never left
            self._n_tension += int(np.sum(after_grace & (force < 0.0)))
        else:
            self._n_lost += int(np.sum(after_grace & (force <= 0.0)))

    def result(self) -> dict[str, float | bool]:
        n = max(self.n, 1)
        rms_e = np.sqrt(self._e2 / n)
        nl = max(self._n_late, 1)
        # Settled: in the band from some tick to the end, and for at least settle_hold.
        held = self._n_in_band * self._period >= self._hold * (1.0 - 1e-9)
        settling = self._settle_start if held and self._n_in_band else math.nan
        out: dict[str, float | bool] = {
            "i_rse": self._rse / n,
            "i_rse_joint": self._rse_joint / n,
            "i_rse_force": self._rse_force / n,
            "rms_e1": float(rms_e[0]),
            "rms_e2": float(rms_e[1]),
            "rms_e3": float(rms_e[2]),
            "force_rms": math.sqrt(self._f2 / nl) if self._n_late else math.nan,
            "force_max": self._fmax if self._n_late else math.nan,
            "settling_time": settling,
            "max_tau1": float(self._taumax[0]),
            "max_tau2": float(self._taumax[1]),
            "max_tau3": float(self._taumax[2]),
            "saturation_share": self._n_sat / n,
            # Per joint: which joint runs out of torque (the summary's verdict names it).
            **{f"saturation_share{i + 1}": int(self._n_sat_joint[i]) / n for i in range(3)},
            "observer_rms": math.sqrt(self._obs2 / (3 * n)) if self._has_observer else math.nan,
            "limit_share": self._n_limit / n,
            # NaN (not assessed) for a run that ended within the grace time
            "contact_lost": self._n_lost > 0 if self._n_assessed else math.nan,
            "contact_lost_time": self._n_lost * self._period,
            "tension_time": self._n_tension * self._period,
            "sensor_model_rms": math.sqrt(self._sensor2 / nl) if self._n_late else math.nan,
            "plate_inertia_rms": math.sqrt(self._inertia2 / nl) if self._n_late else math.nan,
        }
        return out


def force_window_note(settings: Settings) -> str | None:
    """The note for a run too short for the force metrics (they are taken after the transient)."""
    transient = settings["metrics"]["transient"]
    if settings["duration"] > transient:
        return None
    return (
        f"note: the force RMS and max need a run longer than metrics.transient = {transient:g} s "
        f"(this one is {settings['duration']:g} s)"
    )


def compute_metrics(rows: np.ndarray, layout: Layout, settings: Settings) -> dict[str, float | bool]:
    """Metrics of a whole run's rows."""
    acc = MetricsAccumulator(layout, metrics_settings(settings))
    acc.update(rows)
    return acc.result()
