"""Rerun logging of a run: live (spawn, connect, serve) and/or saved to .rrd.

Entities (on a `sim_time` duration timeline):
- world/<body>: the robot's links and the plate, Transform3D at the viewing rate, with their
  MJCF geoms as static Rerun primitives underneath (world/<body>/<geom>);
- world/tcp, world/tcp_d: TCP and desired TCP; world/tcp_trail: the path so far;
  world/desired_path: the whole desired TCP path (static); world/contact_force: an arrow;
- signals/joint{i}/error, signals/joint{i}/torque/{commanded, applied, limit_high, limit_low},
  signals/force/{measured, model, desired}, signals/d/joint{i}/{d, d_hat}, signals/status.
One scalar series per entity (the viewer draws multi-series entities logged in several
chunks wrongly). Blocks of recorded rows are sent with `send_columns`, never row by row;
times are whole nanoseconds, as in the MCAP file.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from puma_contact.interfaces import RunStatus, StopRequest
from puma_contact.recording.signals import Layout, every_nth_tick
from puma_contact.recording.targets import RerunTargets, close_within
from puma_contact.robot.geometry import BodyPoses, Shape, scene_from_files, shapes, wxyz_to_xyzw
from puma_contact.settings import RecordingSettings

APP_ID = "puma_contact"
TIMELINE = "sim_time"
FORCE_ARROW_SCALE = 0.005  # m per N: 20 N is a 10 cm arrow
TRAIL_EVERY = 50  # ticks between trail points (20 Hz)
# A stream that only goes to a file is sent in batches of this many ticks (5 s at 1 kHz):
# larger chunks than block by block, which the viewer loads faster (`rerun rrd stats`: 207
# chunks for 30 s against a lower bound of 36), and less work: Rerun's cost is mostly per
# send, 5.4-7.4 ms per 1000 ticks against 12 ms per 5000 (benchmarks/timeline.py). Live
# streams are sent block by block so that the viewer follows the run.
SAVE_BATCH_TICKS = 5_000
TORQUE_SERIES = (
    ("commanded", "tau{i} commanded", [230, 120, 30]),
    ("applied", "tau{i} applied", [30, 110, 220]),
    ("limit_high", "+limit", [150, 150, 150]),
    ("limit_low", "-limit", [150, 150, 150]),
)
FORCE_SERIES = (
    ("measured", "measured", [30, 110, 220]),
    ("model", "k_e deflection", [150, 150, 150]),
    ("desired", "desired", [230, 230, 230]),
)


_SERVING: list[rr.RecordingStream] = []  # streams kept open after their run (--rerun-serve-wait)


def serve_until_stopped() -> None:
    """Keep the served streams open until SIGINT or SIGTERM, then close them."""
    while not StopRequest.signal_name:
        time.sleep(0.2)
    while _SERVING:
        _SERVING.pop().disconnect()


def _disconnect(rec: rr.RecordingStream, timeout: float = 10.0) -> None:
    """Close the stream's sinks, but never wait forever: rerun-sdk 0.41 can block in
    disconnect() once its file writer has died (a full disk), so the closing runs in a
    daemon thread that the run does not wait for beyond `timeout` (the caller then finds the
    .rrd cut and removes it)."""
    close_within(rec.disconnect, timeout, "rerun")  # rerun's own exit handler would wait on it forever too


def _ns(t: Any) -> Any:
    """Seconds (an array or a number) -> whole nanoseconds as timedelta64 (rounded, like the
    MCAP log times)."""
    return np.round(np.asarray(t) * 1e9).astype("timedelta64[ns]")


def blueprint(has_observer: bool) -> rrb.Blueprint:
    plots: list[Any] = [
        rrb.TimeSeriesView(
            name="joint errors q - q_d [rad]",
            origin="/signals",
            contents=[f"/signals/joint{i}/error" for i in (1, 2, 3)],
        ),
        rrb.Tabs(
            *(rrb.TimeSeriesView(name=f"torque {i} [N m]", origin=f"/signals/joint{i}/torque") for i in (1, 2, 3))
        ),
        rrb.TimeSeriesView(name="interaction force [N]", origin="/signals/force"),
    ]
    if has_observer:
        plots.append(rrb.TimeSeriesView(name="d and d^ [rad/s]", origin="/signals/d"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(name="scene", origin="/world"), rrb.Vertical(*plots), column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # Follow the newest data: a live run shows "now", a replay opens at its end.
        rrb.TimePanel(timeline=TIMELINE, play_state="following"),
    )


def _log_shape(rec: rr.RecordingStream, path: str, s: Shape) -> None:
    color = (np.clip(s.rgba, 0, 1) * 255).astype(np.uint8)
    quat = rr.Quaternion(xyzw=wxyz_to_xyzw(s.quat_wxyz))
    if s.kind == "box":
        rec.log(
            path,
            rr.Boxes3D(half_sizes=[s.size], centers=[s.pos], quaternions=[quat], colors=[color], fill_mode="solid"),
            static=True,
        )
    elif s.kind == "sphere":
        rec.log(
            path, rr.Ellipsoids3D(radii=[s.size[0]], centers=[s.pos], colors=[color], fill_mode="solid"), static=True
        )
    else:
        # MuJoCo's capsule and cylinder run along the geom's z axis, centred on its position.
        axis = s.axis()
        if s.kind == "capsule":
            rec.log(
                path,
                rr.Capsules3D(
                    lengths=[2 * s.size[1]],
                    radii=[s.size[0]],
                    translations=[s.pos - s.size[1] * axis],
                    quaternions=[quat],
                    colors=[color],
                ),
                static=True,
            )
        else:
            rec.log(
                path,
                rr.Cylinders3D(
                    lengths=[2 * s.size[1]],
                    radii=[s.size[0]],
                    centers=[s.pos],
                    quaternions=[quat],
                    colors=[color],
                    fill_mode="solid",
                ),
                static=True,
            )


class RerunSink:
    """Logs blocks of recorded rows to a Rerun recording stream."""

    def __init__(
        self,
        targets: RerunTargets,
        config: RecordingSettings,
        layout: Layout,
        mjcf: dict[str, str],
        desired_path: np.ndarray,
        recording_id: str | None = None,
    ) -> None:
        self.layout = layout
        self._period = config.control_period
        self._desired_path = desired_path
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self._serve_wait = targets.serve_wait and targets.serve_port is not None
        self._has_observer = "d_hat" in layout.slices
        bp = blueprint(self._has_observer)
        live = targets.connect or targets.serve_port is not None or targets.spawn
        sinks: list[Any] = []
        if targets.save:
            sinks.append(rr.FileSink(str(targets.save)))
        if targets.connect:
            sinks.append(rr.GrpcSink(targets.connect))
        if targets.serve_port is not None:
            self.server = rr.GrpcServerSink(
                bind_ip="127.0.0.1", port=targets.serve_port, server_memory_limit=f"{targets.serve_memory_mib}MiB"
            )
            sinks.append(self.server)
        # A viewer gets its layout when it connects. A file gets it with the static scene,
        # from the sinks' thread: sending it costs about 3 ms, a third of this constructor.
        self._blueprint = None if live else bp
        if sinks:
            self.rec.set_sinks(*sinks, default_blueprint=bp if live else None)
        if targets.spawn:
            self.rec.spawn(connect=not sinks, hide_welcome_screen=True, default_blueprint=bp)
            if sinks:  # spawn() replaces the sinks; stream to the viewer as well
                self.rec.set_sinks(*sinks, rr.GrpcSink("rerun+http://127.0.0.1:9876/proxy"), default_blueprint=bp)
        self._model = scene_from_files(mjcf)
        self._poses = BodyPoses(self._model, config.wall)
        self._static_logged = False  # at the first block, from the sinks' thread
        self._view_every = config.view_every
        self._limits = np.array(config.torque_limit)
        self._trail: list[np.ndarray] = []
        self._batch_ticks = 1 if live else SAVE_BATCH_TICKS
        self._trail_ticks = config.block_ticks
        self._pending: list[np.ndarray] = []

    def _log_static(self) -> None:
        """The scene, the desired path and the series' styles (static), logged once: from
        the sinks' thread at the first block, while the loop runs."""
        rec, model = self.rec, self._model
        self._static_logged = True
        if self._blueprint is not None:
            rec.send_blueprint(self._blueprint, make_active=False, make_default=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for s in shapes(model):
            base = "world" if s.body == "world" else f"world/{s.body}"
            _log_shape(rec, f"{base}/{s.name}", s)
        rec.log(
            "world/desired_path",
            rr.LineStrips3D([self._desired_path], radii=0.002, colors=[[40, 160, 40]]),
            static=True,
        )

        def series(path: str, name: str, color: list[int]) -> None:
            rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)

        for i in (1, 2, 3):
            series(f"signals/joint{i}/error", f"joint {i}", [[80, 180, 220], [90, 200, 90], [220, 80, 160]][i - 1])
            for name, label, color in TORQUE_SERIES:
                series(f"signals/joint{i}/torque/{name}", label.format(i=i), color)
            if self._has_observer:
                series(f"signals/d/joint{i}/d", f"d{i}", [200, 200, 200])
                series(f"signals/d/joint{i}/d_hat", f"d^{i}", [220, 40, 40])
        for name, label, color in FORCE_SERIES:
            series(f"signals/force/{name}", label, color)

    def __call__(self, rows: np.ndarray) -> None:
        if not self._static_logged:
            self._log_static()
        if len(rows) == 0:
            return
        self._pending.append(rows)  # the loop's copy, which does not change
        if sum(len(r) for r in self._pending) >= self._batch_ticks:
            self._send()

    def _send(self) -> None:
        if not self._pending:
            return
        rows = np.concatenate(self._pending)
        self._pending = []
        rec, a = self.rec, self.layout.split(rows)
        index = [rr.TimeColumn(TIMELINE, duration=_ns(a["t"]))]

        def send(path: str, values: np.ndarray) -> None:
            rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values))

        e = a["q"] - a["q_d"]
        for j in range(3):
            i = j + 1
            send(f"signals/joint{i}/error", e[:, j])
            lim = np.full(len(e), self._limits[j])
            for (name, _, _), values in zip(
                TORQUE_SERIES, (a["tau_cmd"][:, j], a["tau"][:, j], lim, -lim), strict=False
            ):
                send(f"signals/joint{i}/torque/{name}", values)
            if self._has_observer:
                send(f"signals/d/joint{i}/d", a["d"][:, j])
                send(f"signals/d/joint{i}/d_hat", a["d_hat"][:, j])
        for (name, _, _), values in zip(FORCE_SERIES, (a["force"], a["force_model"], a["force_d"]), strict=False):
            send(f"signals/force/{name}", values)
        self._log_scene(a)

    def _log_scene(self, a: dict[str, np.ndarray]) -> None:
        rec = self.rec
        view = every_nth_tick(a["t"], self._period, self._view_every)
        if len(view):
            t = a["t"][view]
            index = [rr.TimeColumn(TIMELINE, duration=_ns(t))]
            pos, quat = self._poses(a["q"][view], a["deflection"][view])
            for b, body in enumerate(self._poses.bodies):
                rec.send_columns(
                    f"world/{body}",
                    indexes=index,
                    columns=rr.Transform3D.columns(translation=pos[:, b], quaternion=wxyz_to_xyzw(quat[:, b])),
                )
            rec.send_columns(
                "world/tcp",
                indexes=index,
                columns=rr.Points3D.columns(positions=a["tcp"][view]).partition([1] * len(t)),
            )
            rec.send_columns(
                "world/tcp_d",
                indexes=index,
                columns=rr.Points3D.columns(positions=a["tcp_d"][view]).partition([1] * len(t)),
            )
            vectors = np.zeros((len(t), 3))
            vectors[:, 2] = -FORCE_ARROW_SCALE * a["force"][view]
            rec.send_columns(
                "world/contact_force",
                indexes=index,
                columns=rr.Arrows3D.columns(origins=a["tcp"][view], vectors=vectors).partition([1] * len(t)),
            )
        # The trail grows once per block of ticks, in a batch as in a live stream.
        for start in range(0, len(a["t"]), self._trail_ticks):
            part = slice(start, start + self._trail_ticks)
            trail = every_nth_tick(a["t"][part], self._period, TRAIL_EVERY)
            if len(trail):
                self._trail.extend(a["tcp"][part][trail])
                rec.set_time(TIMELINE, duration=_ns(a["t"][part][-1]))
                rec.log(
                    "world/tcp_trail", rr.LineStrips3D([np.array(self._trail)], radii=0.003, colors=[[220, 40, 40]])
                )

    def close(self, status: RunStatus) -> str | None:
        """Log the final status and close the stream; returns a warning if it could not be delivered.

        With serve_wait the stream stays open (the server keeps its buffer for viewers that
        join late) until `serve_until_stopped` returns."""
        if not self._static_logged:  # the run ended before its first block
            self._log_static()
        self._send()
        self.rec.set_time(TIMELINE, duration=_ns(status.sim_time))
        level = rr.TextLogLevel.INFO if status.status == "completed" else rr.TextLogLevel.ERROR
        text = f"run {status.status}" + (f": {status.reason}" if status.reason else "")
        self.rec.log("signals/status", rr.TextLog(text, level=level))
        try:
            self.rec.flush(timeout_sec=10.0)
            return None
        except RuntimeError as exc:  # an unreachable viewer; file sinks are complete regardless
            return f"the Rerun stream could not be delivered: {str(exc).splitlines()[0]}"
        finally:
            if self._serve_wait:
                _SERVING.append(self.rec)
            else:
                _disconnect(self.rec)
