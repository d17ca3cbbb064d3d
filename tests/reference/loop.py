"""The closed loop (EXPERIMENT.md section 4): the controller as a 1 kHz MuJoCo control callback.

Per physics step the plant applies its disturbances and steps; the control callback runs on
every n-th step (n = control_period / dt) and otherwise leaves the torque as it is
(zero-order hold). The commanded torque is saturated (9) before it reaches the motors and
the controller is told the applied torque. The callback is removed after the run, also on
error. Each control tick appends one row of the record (signals.py); full blocks go to the
sinks (recorder, metrics, in-memory copy).
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np

from puma_contact.experiment.metrics import MetricsAccumulator
from puma_contact.recording.signals import BASE_GROUPS, Layout
from puma_contact.settings import Settings, metrics_settings
from puma_contact.tasks.tasks import make_task
from reference.controllers import make_controller
from reference.faults import FaultMonitor, RunFault
from reference.plant import Plant
from reference.saturation import saturate

BlockSink = Callable[[np.ndarray], None]


class StopRequest:
    """Set from a signal handler; the loop stops at the next control tick."""

    signal_name: str | None = None

    @classmethod
    def request(cls, name: str) -> None:
        cls.signal_name = name


EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM ask the running loop to stop at its next tick (and close its files)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: StopRequest.request(signal.Signals(signum).name))


@contextlib.contextmanager
def control_callback(callback: Callable[[mujoco.MjModel, mujoco.MjData], None]) -> Iterator[None]:
    """Install MuJoCo's process-global control callback for the duration of a block."""
    mujoco.set_mjcb_control(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


@dataclass
class RunResult:
    """One run: its settings, metrics, how it ended, and (if kept) its rows."""

    settings: Settings
    layout: Layout
    metrics: dict[str, float | bool]
    status: str
    reason: str
    ticks: int
    sim_time: float
    wall_time: float
    rows: np.ndarray | None = field(default=None, repr=False)
    warnings: list[str] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        if self.rows is None:
            raise ValueError("this run did not keep its rows (keep_rows=False)")
        return self.layout.split(self.rows)


class Experiment:
    """Plant, task and controller of one run, wired by the settings."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.plant = Plant(settings)
        self.task = make_task(settings)
        self.controller = make_controller(settings)
        self.layout = Layout(BASE_GROUPS + self.controller.internal_groups)
        self.substeps = round(settings["control_period"] / settings["dt"])
        self.ticks = round(settings["duration"] / settings["control_period"])

    def simulate(
        self,
        sinks: tuple[BlockSink, ...] = (),
        keep_rows: bool = True,
        progress: Callable[[int], None] | None = None,
    ) -> RunResult:
        s, plant, task, ctrl, L = self.settings, self.plant, self.task, self.controller, self.layout
        plant.reset(task.initial_q())
        ctrl.reset()
        block = np.empty((s["recording"]["block_ticks"], L.width))
        metrics = MetricsAccumulator(L, metrics_settings(s))
        kept: list[np.ndarray] = []
        state = {"row": 0, "ticks": 0}
        faults = FaultMonitor(s, plant)

        def flush() -> None:
            rows = block[: state["row"]]
            metrics.update(rows)
            for sink in sinks:
                sink(rows)
            if keep_rows:
                kept.append(rows.copy())
            state["row"] = 0

        # Column slices looked up once: the tick below runs 1000 times per simulated second.
        (
            c_t,
            c_q,
            c_qd,
            c_qdes,
            c_qddes,
            c_qdddes,
            c_cmd,
            c_tau,
            c_force,
            c_model,
            c_force_d,
            c_defl,
            c_tcp,
            c_tcp_d,
            c_limit,
        ) = (
            L[name]
            for name in (
                "t",
                "q",
                "qd",
                "q_d",
                "qd_d",
                "qdd_d",
                "tau_cmd",
                "tau",
                "force",
                "force_model",
                "force_d",
                "deflection",
                "tcp",
                "tcp_d",
                "at_limit",
            )
        )
        c_truth = slice(L["d"].start, L["friction"].stop)  # d, tau_d, friction are adjacent
        c_internals = slice(L.width - ctrl.internals_size, L.width)

        def tick() -> None:
            meas = plant.measure()
            ref = task.reference(meas.t)
            tau_cmd = ctrl.compute(meas, ref)
            tau = saturate(tau_cmd, plant.torque_limit)
            plant.actuate(tau)
            ctrl.advance(tau)
            row = block[state["row"]]
            row[c_t] = meas.t
            row[c_q] = meas.q
            row[c_qd] = meas.qd
            row[c_qdes] = ref.q
            row[c_qddes] = ref.qd
            row[c_qdddes] = ref.qdd
            row[c_cmd] = tau_cmd
            row[c_tau] = tau
            row[c_force] = meas.force
            row[c_model] = plant.model_force()
            row[c_force_d] = ref.force
            row[c_defl] = plant.plate_deflection()
            row[c_tcp] = plant.tcp_position()
            row[c_tcp_d] = ref.tcp
            row[c_truth] = plant.truth
            row[c_limit] = plant.joints_at_limit()
            row[c_internals] = ctrl.internals()
            if not np.isfinite(row).all():
                raise RunFault(f"non-finite state or torque at t={meas.t:.3f} s")
            faults.check(meas.t, meas.force)
            state["row"] += 1
            state["ticks"] += 1

        step = {"k": 0}

        def on_control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if step["k"] % self.substeps == 0:
                tick()

        start = time.perf_counter()
        status, reason = "completed", ""
        try:
            with control_callback(on_control):
                for k in range(self.ticks * self.substeps):
                    if StopRequest.signal_name and k % self.substeps == 0:
                        raise KeyboardInterrupt
                    step["k"] = k
                    plant.step()
                    if state["row"] == len(block):
                        flush()
                        if progress:
                            progress(state["ticks"])
        except RunFault as exc:
            status, reason = "fault", str(exc)
        except (np.linalg.LinAlgError, FloatingPointError) as exc:
            status, reason = "fault", f"{type(exc).__name__} at t={plant.time:.3f} s: {exc}"
        except KeyboardInterrupt:
            by = StopRequest.signal_name or "SIGINT"
            status, reason = "interrupted", f"{by} at t={plant.time:.3f} s"
        finally:
            flush()
        wall = time.perf_counter() - start
        rows = np.concatenate(kept) if keep_rows and kept else None
        return RunResult(
            s, L, metrics.result(), status, reason, state["ticks"], state["ticks"] * s["control_period"], wall, rows
        )
