"""The closed loop (EXPERIMENT.md section 4): a 1 kHz control tick inside the physics step.

Per physics step the plant applies its disturbances and steps; the control tick runs on
every n-th step (n = control_period / dt) and otherwise leaves the torque as it is
(zero-order hold). The commanded torque is saturated (9) before it reaches the motors and
the controller is told the applied torque. Each control tick writes one row of the record
(signals.py). Each full block is copied once: the copy is kept (if asked) and handed to a
thread of its own (sinks.py), where the metrics and the sinks (recorders, viewers) take it
while the loop goes on; that thread also computes the next chunk's references meanwhile.

Two paths run the same step:
- compiled (the built-in controllers and compiled plugins): `run_ticks` (ticks.py) steps
  the plant, evaluates the reference rows, the controller, the saturation, the record row and the fault checks for
  a chunk of ticks without returning to Python. The tick runs between MuJoCo's `mj_step1`
  and `mj_step2`, which is exactly where MuJoCo calls its control callback (at the end of
  `mj_step1`, after the kinematics), so the physics is the callback's.
- Python (controllers written in Python, `HybridController` subclasses): the tick is a
  Python function installed as MuJoCo's control callback (`set_mjcb_control`), removed
  after the run also on error.
Either way Python regains control between chunks of `CHUNK_TICKS` ticks, where a SIGINT or
SIGTERM stops the run.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import mujoco
import numpy as np

from puma_contact.control import make_controller, one_line
from puma_contact.control.base import CompiledController, HybridController
from puma_contact.control.parts.saturation import saturate, scale_to_limits
from puma_contact.experiment.faults import NO_FAULT, NON_FINITE, check_faults, describe, fault_checks
from puma_contact.experiment.metrics import MetricsAccumulator
from puma_contact.experiment.plugin_loop import ticks_for
from puma_contact.experiment.sinks import BackgroundSinks, BlockSink
from puma_contact.experiment.ticks import (
    CLOCK_MISMATCH,
    compile_notice,
    compiled_loop_is_cached,
    joints_at_limit,
    run_ticks,
    write_row,
)
from puma_contact.interfaces import RunFault, Saturation, StopRequest
from puma_contact.plant.plant import TIME, Plant
from puma_contact.recording.signals import BASE_GROUPS, Layout, columns
from puma_contact.settings import Settings, sections
from puma_contact.tasks.tasks import Reference, ReferenceBlock, make_task

CHUNK_TICKS = 1000  # ticks per compiled call (about 10 ms): a stop request waits at most this long
PACE_STEP = 0.02  # s of wall time per chunk of a paced run (--realtime): the pace is kept this closely


@contextlib.contextmanager
def _signals_abort() -> Iterator[None]:
    """SIGINT and SIGTERM abort what runs now (numba's compile, which is Python code) instead
    of waiting for it: under SLURM or Kubernetes a grace of 30 s ends in SIGKILL."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread has signal handlers
        return

    def abort(signum: int, _frame: Any) -> None:
        StopRequest.request(signal.Signals(signum).name)
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, abort) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if StopRequest.signal_name:  # arrived just before
            raise KeyboardInterrupt
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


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
    # An output could not be written (a full disk): a failed run, not the controller's fault,
    # and its metrics cover only the part before the failure.
    output_failed: bool = False

    def arrays(self) -> dict[str, np.ndarray]:
        if self.rows is None:
            raise ValueError("this run did not keep its rows (keep_rows=False)")
        return self.layout.split(self.rows)


class Chunk(NamedTuple):
    """The ticks of one chunk: their clock, their references, and the clock after them."""

    times: np.ndarray
    ref: ReferenceBlock
    t_end: float


def chunk_sizes(ticks: int, block_ticks: int, most: int = CHUNK_TICKS) -> Iterator[int]:
    """The loop's chunks of a run: at most `most` ticks, never across the end of a block."""
    done = row = 0
    while done < ticks:
        n = min(most, block_ticks - row, ticks - done)
        yield n
        done += n
        row = (row + n) % block_ticks


def tick_times(t0: float, dt: float, substeps: int, n: int) -> np.ndarray:
    """The plant clock at the next n ticks: MuJoCo adds dt per step, so accumulate the same way.
    A contiguous copy: a strided view would be another type to numba, and at several physics
    steps per tick the loop would compile a second time (about a minute) for it."""
    if n == 0:
        return np.zeros(0)
    steps = np.full(n * substeps, dt)
    steps[0] = t0
    return np.ascontiguousarray(np.add.accumulate(steps)[::substeps])


class Pacer:
    """Holds a run to wall time: after `ticks` ticks it sleeps until ticks * period / factor
    seconds have passed since the first call (factor 1 = real time). A run that falls behind
    goes on at full speed, without catching up."""

    def __init__(self, factor: float, period: float) -> None:
        self.factor, self._period = factor, period
        self._start: float | None = None

    def chunk_ticks(self) -> int:
        """Ticks per chunk: PACE_STEP of wall time, at least one, at most CHUNK_TICKS."""
        return max(1, min(CHUNK_TICKS, round(PACE_STEP * self.factor / self._period)))

    def __call__(self, ticks: int) -> None:
        now = time.perf_counter()
        if self._start is None:
            self._start = now
        ahead = self._start + ticks * self._period / self.factor - now
        if ahead > 0 and not StopRequest.signal_name:
            time.sleep(ahead)  # at most one chunk's PACE_STEP after the first


class Experiment:
    """Plant, task and controller of one run, wired by the settings."""

    def __init__(self, settings: Settings, controller: HybridController | None = None) -> None:
        """`controller`: one built already (puma_contact.experiment.env's), instead of the settings' own."""
        self.settings = settings
        self.sections = sections(settings)  # each part's own, built once for the run
        self.plant = Plant(self.sections.plant)
        self.task = make_task(settings)
        self.controller = controller if controller is not None else make_controller(settings, self.sections.control)
        self._run_ticks = ticks_for(run_ticks, self.controller)  # a compiled plugin's own
        self.layout = Layout(BASE_GROUPS + self.controller.internal_groups)
        self.substeps = round(settings["control_period"] / settings["dt"])
        self.ticks = round(settings["duration"] / settings["control_period"])
        self._fault_settings = self.sections.faults
        self._faults = fault_checks(self._fault_settings, self.plant)
        self._columns = columns(self.layout)
        self._scaled = Saturation[settings["saturation"]] is Saturation.scaled
        self._tick_state: dict = {}
        self.failure_detail = ""  # the traceback of a Python controller that raised

    def simulate(
        self,
        sinks: tuple[BlockSink, ...] = (),
        keep_rows: bool = True,
        progress: Callable[[int], None] | None = None,
        realtime: float | None = None,
    ) -> RunResult:
        """Run the experiment; with realtime (a factor > 0) paced to wall time (`Pacer`)."""
        s, plant, L = self.settings, self.plant, self.layout
        self.start()
        block = np.empty((s["recording"]["block_ticks"], L.width))
        metrics = MetricsAccumulator(L, self.sections.metrics)
        kept: list[np.ndarray] = []
        state = {"row": 0, "ticks": 0}

        compiled = isinstance(self.controller, CompiledController)
        if compiled:
            # Compile (once per install) or load the compiled loop before the clock starts,
            # so that the run's speed is the loop's own.
            compiling, begin = not compiled_loop_is_cached(self._run_ticks), time.perf_counter()
            try:
                with _signals_abort() if compiling else contextlib.nullcontext():
                    if compiling:
                        compile_notice(self._run_ticks)  # after the handlers: a signal at the notice aborts too
                    self._compiled_chunk(block, 0, self._references(0.0, 0))
            except KeyboardInterrupt:
                reason = f"{StopRequest.signal_name or 'SIGINT'} during the compile"
                return RunResult(s, L, metrics.result(), "interrupted", reason, 0, 0.0, time.perf_counter() - begin)
            if compiling:
                print(f"puma-contact: compiled in {time.perf_counter() - begin:.0f} s", file=sys.stderr, flush=True)
        run_chunk = self._compiled_chunk if compiled else self._python_chunk
        # The metrics, the sinks and the next chunk's references run in a thread beside the
        # loop (sinks.py), on a copy of each block: the loop reuses its buffer.
        helper = BackgroundSinks(sinks, tally=metrics.update)

        def flush(last: bool = False) -> None:
            rows = block[: state["row"]].copy()
            state["row"] = 0
            if keep_rows:
                kept.append(rows)
            helper.submit(rows, last)

        pace = Pacer(realtime, s["control_period"]) if realtime is not None else None
        sizes = chunk_sizes(self.ticks, len(block), pace.chunk_ticks() if pace else CHUNK_TICKS)

        def after(chunk: Chunk | None) -> Future | None:
            """The references of the chunk after `chunk` (if it runs to its end), computed
            in the sinks' thread."""
            if chunk is None or not (n := next(sizes, 0)):
                return None
            return helper.prefetch(self._references, chunk.t_end, n)

        start = time.perf_counter()
        status, reason = "completed", ""
        try:
            with self._python_callback():
                n = next(sizes, 0)
                chunk = self._references(plant.time, n) if n else None
                upcoming = after(chunk)
                if pace:
                    pace(0)
                while chunk is not None:
                    if StopRequest.signal_name:
                        raise KeyboardInterrupt
                    try:
                        done, fault = run_chunk(block, state["row"], chunk)
                    except BaseException:
                        # A Python controller raised inside the callback: keep its completed ticks.
                        done = self._tick_state.get("i", 0)
                        state["row"] += done
                        state["ticks"] += done
                        raise
                    state["row"] += done
                    state["ticks"] += done
                    if fault:
                        raise RunFault(fault)
                    if StopRequest.signal_name:  # the chunk may have stopped early for it
                        raise KeyboardInterrupt
                    if pace:
                        pace(state["ticks"])
                    # The next chunk's references are ready; the one after it is queued before
                    # this block, so that the sinks' thread computes it first.
                    chunk = upcoming.result() if upcoming is not None else None
                    upcoming = after(chunk)
                    if state["row"] == len(block):
                        flush()
                        if progress:
                            progress(state["ticks"])
        except RunFault as exc:
            status, reason = "fault", str(exc)
        except (np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as exc:
            status, reason = "fault", f"{type(exc).__name__} at t={plant.time:.3f} s: {exc}"
        except KeyboardInterrupt:
            by = StopRequest.signal_name or "SIGINT"
            status, reason = "interrupted", f"{by} at t={plant.time:.3f} s"
        finally:
            flush(last=True)
            error = helper.close()
        if isinstance(error, RunFault):  # the last full blocks could not be written
            if status == "completed":
                status, reason = "fault", str(error)
        elif error is not None:
            raise error
        wall = time.perf_counter() - start
        rows = np.concatenate(kept) if keep_rows and kept else None
        return RunResult(
            s, L, metrics.result(), status, reason, state["ticks"], state["ticks"] * s["control_period"], wall, rows
        )

    def start(self) -> None:
        """The plant at the task's first pose, the controller before its first tick."""
        self.plant.reset(self.task.initial_q())
        self.controller.reset()

    def _references(self, t0: float, n: int) -> Chunk:
        """The n ticks from clock t0: their times and references, and the clock after them."""
        times = tick_times(t0, self.settings["dt"], self.substeps, n + 1)
        return Chunk(times[:n], self.task.reference_block(times[:n]), float(times[n]))

    def _compiled_chunk(self, block: np.ndarray, row0: int, chunk: Chunk) -> tuple[int, str]:
        """A chunk's ticks in compiled code: (ticks completed, the fault that stopped them or "")."""
        plant, ctrl = self.plant, self.controller
        assert isinstance(ctrl, CompiledController)
        times, ref = chunk.times, chunk.ref
        plant.sync_clock()
        done, code, index, value = self._run_ticks(
            plant.fns,
            plant.arrays,
            ctrl.nominal.arrays,
            ctrl.params,
            ctrl.state,
            self._faults,
            times,
            ref.q,
            ref.qd,
            ref.qdd,
            ref.tcp,
            ref.force,
            block,
            row0,
            plant.torque_limit,
            self._scaled,
            self.substeps,
            self._columns,
        )
        if code == CLOCK_MISMATCH:
            raise RuntimeError(f"plant clock {value!r} differs from the reference's {times[done]!r}")
        if plant.arrays.scalars[TIME] != plant.data.time:
            raise RuntimeError("the compiled loop's clock differs from MuJoCo's")
        if code != NO_FAULT:
            return done, describe(code, index, value, float(times[done]), self._fault_settings)
        return done, ""

    # ------------------------------------------------------------------ the Python path

    @contextlib.contextmanager
    def _python_callback(self) -> Iterator[None]:
        if isinstance(self.controller, CompiledController):
            yield
            return
        with control_callback(self._on_control):
            yield

    def _python_chunk(self, block: np.ndarray, row0: int, chunk: Chunk) -> tuple[int, str]:
        """A chunk's ticks with the controller called from MuJoCo's control callback."""
        n = len(chunk.times)
        if n and chunk.times[0] != self.plant.data.time:
            raise RuntimeError(f"plant clock {self.plant.data.time!r} differs from the reference's {chunk.times[0]!r}")
        tick: dict[str, Any] = {"i": 0, "k": 0, "block": block, "row0": row0, "ref": chunk.ref, "fault": ""}
        self._tick_state = tick
        for _ in range(n * self.substeps):
            self.plant.step()
            if tick["fault"]:
                return tick["i"], tick["fault"]
            tick["k"] += 1
            if StopRequest.signal_name and tick["k"] % self.substeps == 0:
                return tick["i"], ""  # a slow controller stops at the next tick, not chunk
        return n, ""

    def _on_control(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        tick = self._tick_state
        if tick["k"] % self.substeps or tick["fault"]:
            return
        plant, ctrl, cols, i = self.plant, self.controller, self._columns, tick["i"]
        meas = plant.measure()
        ref = tick["ref"].at(i)
        try:
            tau_cmd = np.asarray(ctrl.compute(meas, ref), dtype=float)
            if tau_cmd.shape != (3,):
                raise ValueError(f"compute() returned shape {tau_cmd.shape}, expected (3,)")
            tau = (scale_to_limits if self._scaled else saturate)(tau_cmd, plant.torque_limit)
            plant.actuate(tau)
            ctrl.advance(tau)
            internals = np.asarray(ctrl.internals(), dtype=float)
            if internals.shape != (ctrl.internals_size,):
                raise ValueError(f"internals() returned shape {internals.shape}, expected ({ctrl.internals_size},)")
        except Exception as exc:  # a plugin's bug ends the run as a fault: one line, exit 3
            tick["fault"] = f"the controller {self.settings['controller']} failed at t={meas.t:.3f} s ({one_line(exc)})"
            self.failure_detail = traceback.format_exc()
            return
        row = tick["block"][tick["row0"] + i]
        write_row(
            row,
            cols,
            meas.t,
            meas.q,
            meas.qd,
            ref.q,
            ref.qd,
            ref.qdd,
            tau_cmd,
            tau,
            meas.force,
            plant.model_force(),
            ref.force,
            plant.plate_deflection(),
            plant.tcp_position(),
            ref.tcp,
            plant.truth,
            joints_at_limit(self._faults),
        )
        row[cols.internals :] = internals
        if not np.isfinite(row).all():
            tick["fault"] = describe(NON_FINITE, 0, 0.0, meas.t, self._fault_settings)
            return
        code, index, value = check_faults(self._faults, meas.t, meas.force)
        if code != NO_FAULT:
            tick["fault"] = describe(code, index, value, meas.t, self._fault_settings)
            return
        tick["i"] += 1


class TickByTick:
    """An experiment's Python path one control tick per call (puma_contact.experiment.env steps it).

    Each tick is `Experiment._on_control` inside the plant's physics steps, with the
    references of the chunks a run computes (`chunk_sizes`, `Experiment._references`), so its
    rows are the rows of a run of the same settings and controller.
    """

    def __init__(self, experiment: Experiment) -> None:
        self.experiment = experiment
        self.row = np.empty((1, experiment.layout.width))  # the last tick's record row
        self.ticks = 0
        experiment.start()
        self._sizes = chunk_sizes(experiment.ticks, experiment.settings["recording"]["block_ticks"])
        self._chunk = experiment._references(experiment.plant.time, next(self._sizes, 0))
        self._i = 0  # the next tick's index in the chunk

    @property
    def done(self) -> bool:
        """All the run's ticks (its duration) are done."""
        return self.ticks == self.experiment.ticks

    def reference(self) -> Reference:
        """The reference of the next tick (after the last one: at the clock the run ends at)."""
        if self._i < len(self._chunk.times):
            return self._chunk.ref.at(self._i)
        return self.experiment.task.reference_block(np.array([self._chunk.t_end])).at(0)

    def tick(self) -> str:
        """Run the next tick: "" if it completed (its row is `row[0]`), else the fault that ended it."""
        exp, chunk, i = self.experiment, self._chunk, self._i
        one = Chunk(chunk.times[i : i + 1], ReferenceBlock(*(a[i : i + 1] for a in chunk.ref)), chunk.t_end)
        with control_callback(exp._on_control):
            done, fault = exp._python_chunk(self.row, 0, one)
        if fault or not done:
            return fault or f"stopped by {StopRequest.signal_name}"
        self.ticks += 1
        self._i += 1
        if self._i == len(chunk.times) and (n := next(self._sizes, 0)):
            self._chunk, self._i = exp._references(chunk.t_end, n), 0
        return ""
