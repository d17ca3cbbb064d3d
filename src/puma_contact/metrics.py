"""Run metrics (docs/experiment.md, Metrics), accumulated block by block from recorded rows.

Streaming keeps memory flat on long runs; `compute_metrics` feeds whole arrays (e.g. read
back from an MCAP file) through the same accumulator, so both give the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from puma_contact.settings import Settings
from puma_contact.signals import Layout


class MetricsAccumulator:
    """Sums, maxima and crossing times over the rows seen so far."""

    def __init__(self, layout: Layout, settings: Settings) -> None:
        self._layout = layout
        m = settings["metrics"]
        self._transient = m["transient"]
        self._band = m["settle_band"]
        self._grace = m["contact_grace"]
        self._period = settings["control_period"]
        self._limit = np.array(settings["torque_limit"])
        self._has_observer = "d_hat" in layout.slices
        self.n = 0
        self._rse = 0.0
        self._e2 = np.zeros(3)
        self._n_late = 0
        self._f2 = 0.0
        self._fmax = 0.0
        self._last_out: float | None = None
        self._last_t = 0.0
        self._taumax = np.zeros(3)
        self._n_sat = 0
        self._n_sat_joint = np.zeros(3, dtype=np.int64)
        self._obs2 = 0.0
        self._n_lost = 0
        self._n_limit = 0

    def update(self, rows: np.ndarray) -> None:
        if len(rows) == 0:
            return
        L = self._layout
        t = rows[:, L["t"]][:, 0]
        e = rows[:, L["q"]] - rows[:, L["q_d"]]
        ferr = rows[:, L["force"]][:, 0] - rows[:, L["force_d"]][:, 0]
        self.n += len(rows)
        # (68): mean of sqrt(e1^2 + e2^2 + e3^2 + lambda~^2).
        self._rse += float(np.sqrt(np.sum(e * e, axis=1) + ferr * ferr).sum())
        self._e2 += np.sum(e * e, axis=0)
        late = t >= self._transient
        self._n_late += int(late.sum())
        self._f2 += float(np.sum(ferr[late] ** 2))
        if late.any():
            self._fmax = max(self._fmax, float(np.abs(ferr[late]).max()))
        outside = np.abs(ferr) > self._band
        if outside.any():
            self._last_out = float(t[outside][-1])
        self._last_t = float(t[-1])
        tau_cmd = rows[:, L["tau_cmd"]]
        self._taumax = np.maximum(self._taumax, np.abs(tau_cmd).max(axis=0))
        over = np.abs(tau_cmd) > self._limit
        self._n_sat += int(np.any(over, axis=1).sum())
        self._n_sat_joint += over.sum(axis=0)
        if self._has_observer:
            err = rows[:, L["d"]] - rows[:, L["d_hat"]]
            self._obs2 += float(np.sum(err * err))
        self._n_limit += int(np.sum(rows[:, L["at_limit"]][:, 0] > 0))
        self._n_lost += int(np.sum((t >= self._grace) & (rows[:, L["force"]][:, 0] <= 0.0)))

    def result(self) -> dict[str, float | bool]:
        n = max(self.n, 1)
        rms_e = np.sqrt(self._e2 / n)
        nl = max(self._n_late, 1)
        if self._last_out is None:
            settling = 0.0
        elif self._last_out >= self._last_t:
            settling = math.nan  # still outside the band at the end
        else:
            settling = self._last_out + self._period
        out: dict[str, float | bool] = {
            "i_rse": self._rse / n,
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
            "contact_lost": self._n_lost > 0,
            "contact_lost_time": self._n_lost * self._period,
        }
        return out


def compute_metrics(rows: np.ndarray, layout: Layout, settings: Settings) -> dict[str, float | bool]:
    """Metrics of a whole run's rows."""
    acc = MetricsAccumulator(layout, settings)
    acc.update(rows)
    return acc.result()
