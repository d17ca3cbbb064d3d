"""MCAP recording of a run: one protobuf channel per topic, at the control rate, in sim time.

Rows arrive in blocks (see signals.py); each block is encoded, written and flushed, so a
killed run loses at most the block in progress. Metadata: the resolved settings, the
versions, the start time and the record layout; attachment: the exact MJCF of the run.
The final `/run/status` message says how the run ended. The file is created exclusively
(outputs.open_exclusive). A write that fails (a full disk) ends the run as a fault; the
file is then closed as far as the disk allows, and everything flushed before stays readable.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
import time
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

from puma_contact import __version__
from puma_contact.interfaces import RunFault, RunStatus
from puma_contact.recording.foxglove import (
    FrameTransforms,
    FrameTransformsEncoder,
    SceneUpdate,
    scene_update,
    schema_data,
)
from puma_contact.recording.mcap_writer import McapWriter
from puma_contact.recording.outputs import OutputError, describe, open_exclusive
from puma_contact.recording.protobuf_schema import FixedEncoder, file_descriptor_set, message_name
from puma_contact.recording.signals import (
    CUT_METADATA,
    SCENE_TOPIC,
    STATUS_SCHEMA,
    STATUS_TOPIC,
    TF_TOPIC,
    Layout,
    every_nth_tick,
    topic_groups,
)
from puma_contact.robot.geometry import BodyPoses, scene_from_files, shapes
from puma_contact.settings import RecordingSettings, Settings, flatten

# lz4: zstd is 10 % smaller (0.60 against 0.67 MB per simulated second) but costs 1.43x against
# 1.18x the unrecorded run with the compiled loop, over the 1.3x budget (README "Disk use").
COMPRESSION = "lz4"


@functools.cache  # reading the packages' metadata costs about 10 ms
def _library_versions() -> tuple[tuple[str, str], ...]:
    out = {"puma_contact": __version__, "python": platform.python_version()}
    for name in ("mujoco", "numpy", "mcap", "protobuf", "rerun-sdk"):
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return tuple(out.items())


def library_versions() -> dict[str, str]:
    """The versions of Python, puma_contact and the libraries a recording depends on."""
    return dict(_library_versions())


def settings_hash(settings: Settings) -> str:
    """Hash of resolved settings: a run's identity for --resume (stored in its recording)."""
    return flat_hash(flatten(settings))


def flat_hash(flat: dict[str, Any]) -> str:
    """settings_hash of the flat (dotted) resolved settings."""
    return hashlib.sha256(json.dumps(flat, sort_keys=True).encode()).hexdigest()[:16]


class McapRecorder:
    """Writes one run to an MCAP file."""

    def __init__(
        self,
        path: Path,
        layout: Layout,
        controller_groups: tuple[tuple[str, int], ...],
        config: RecordingSettings,
        mjcf: dict[str, str],
        force: bool = False,
    ) -> None:
        self.path = Path(path)
        self._file = open_exclusive("--out", self.path, force)
        self.write_error: str | None = None
        try:
            self._start(layout, controller_groups, config, mjcf)
            self._flushed_end = self._file.tell()  # the file's length when all was written
        except OSError as exc:  # a full disk before the run: nothing worth keeping
            self._file.close()
            self.path.unlink(missing_ok=True)
            raise OutputError(f"--out {self.path}: the recording could not be written ({describe(exc)})") from None

    def _start(
        self,
        layout: Layout,
        controller_groups: tuple[tuple[str, int], ...],
        config: RecordingSettings,
        mjcf: dict[str, str],
    ) -> None:
        self._writer = McapWriter(self._file, compression=COMPRESSION)
        self._writer.start(profile="", library=f"puma_contact {__version__}")
        self._layout = layout
        self._channels: dict[str, tuple[int, FixedEncoder]] = {}
        for topic, fields in topic_groups(layout, config.controller, controller_groups).items():
            name = message_name(topic)
            schema = self._writer.register_schema(
                name=f"puma_contact.{name}", encoding="protobuf", data=file_descriptor_set(name, fields)
            )
            channel = self._writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=schema)
            self._channels[topic] = (channel, FixedEncoder(fields))
        status_schema = self._writer.register_schema(
            name="puma_contact.RunStatus", encoding="jsonschema", data=json.dumps(STATUS_SCHEMA).encode()
        )
        self._status_channel = self._writer.register_channel(
            topic=STATUS_TOPIC, message_encoding="json", schema_id=status_schema
        )
        self._tf_channel = self._foxglove_channel(TF_TOPIC, FrameTransforms)
        scene_channel = self._foxglove_channel(SCENE_TOPIC, SceneUpdate)
        model = scene_from_files(mjcf)
        self._poses = BodyPoses(model, config.wall, with_tcp=True)
        self._transforms = FrameTransformsEncoder(self._poses.frames)
        self._period = config.control_period
        self._block_ticks = config.block_ticks
        self._view_every = config.view_every
        self._writer.add_message(scene_channel, 0, scene_update(shapes(model)), 0)
        self._writer.add_metadata("settings", {k: json.dumps(v) for k, v in config.metadata.items()})
        self._writer.add_metadata("versions", library_versions())
        self._writer.add_metadata(
            "run",
            {
                "start_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "layout": json.dumps(layout.groups),
                "controller_groups": json.dumps(controller_groups),
                "settings_hash": flat_hash(config.metadata),
            },
        )
        now = time.time_ns()
        for name, text in mjcf.items():
            self._writer.add_attachment(now, now, name, "application/xml", text.encode())
        self._writer.flush()
        self._last_time = 0
        self._last_row_time = 0.0
        self.ticks_written = 0  # in blocks flushed whole

    def _foxglove_channel(self, topic: str, message_class) -> int:
        schema = self._writer.register_schema(
            name=message_class.DESCRIPTOR.full_name, encoding="protobuf", data=schema_data(message_class)
        )
        return self._writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=schema)

    def _write_transforms(self, values: dict[str, np.ndarray], stamps: np.ndarray) -> None:
        view = every_nth_tick(values["t"], self._period, self._view_every)
        if len(view) == 0:
            return
        pos, quat = self._poses(values["q"][view], values["deflection"][view])
        for stamp, data in zip(stamps[view].tolist(), self._transforms.encode(pos, quat, stamps[view]), strict=False):
            self._writer.add_message(self._tf_channel, stamp, data, stamp)

    def __call__(self, rows: np.ndarray) -> None:
        """Write and flush a block; a failed write (full disk) ends the run as a fault.

        Full blocks come from inside the loop, where a RunFault ends the run as a fault; the
        last, partial block comes after it, where the caller reads write_error instead."""
        if len(rows) == 0 or self.write_error is not None:
            return
        try:
            self._write_block(rows)
        except OSError as exc:
            # The time of the last row on disk: the loop has simulated further by then
            # (the sinks run behind it), and the runner adds how far.
            kept = f"recorded to t={self._last_row_time:.3f} s" if self.ticks_written else "no row recorded"
            self.write_error = f"writing the recording failed ({describe(exc)}): {kept}"
            if len(rows) == self._block_ticks:
                raise RunFault(self.write_error) from None

    def _write_block(self, rows: np.ndarray) -> None:
        t = rows[:, self._layout["t"]][:, 0]
        stamps_ns = np.round(t * 1e9).astype(np.int64)
        values = self._layout.split(rows)
        channels = [channel for channel, _ in self._channels.values()]
        encoders = [encoder for _, encoder in self._channels.values()]
        self._writer.add_fixed_messages(stamps_ns, channels, encoders, t, values)
        self._write_transforms(values, stamps_ns)
        self._writer.flush()
        self._flushed_end = self._file.tell()
        self._last_time = int(stamps_ns[-1])
        self._last_row_time = float(t[-1])
        self.ticks_written += len(rows)

    def close(self, status: RunStatus) -> str | None:
        """Write the final status, finish the file (summary and index) and close it; returns
        `write_error`, why the recording is incomplete, or None.

        After a failed write this is tried too (the disk may have room again); if it fails,
        the file is only closed and holds what was flushed before."""
        failed_before = self.write_error is not None
        try:
            message: dict[str, Any] = {
                "status": status.status,
                "reason": status.reason,
                "sim_time": status.sim_time,
                "ticks": status.ticks,
            }
            if status.detail:
                message["traceback"] = status.detail
            if failed_before:  # where a partly written chunk may begin, for readback
                self._writer.add_metadata(CUT_METADATA, {"at": str(self._flushed_end)})
            stamp = max(self._last_time, round(status.sim_time * 1e9))
            self._writer.add_message(self._status_channel, stamp, json.dumps(message).encode(), stamp)
            self._writer.finish()
        except OSError as exc:
            self.write_error = self.write_error or f"closing the recording failed ({describe(exc)})"
        except Exception:
            if not failed_before:
                raise
        finally:
            try:
                self._file.close()
            except OSError as exc:  # the buffered tail of a full disk
                self.write_error = self.write_error or f"closing the recording failed ({describe(exc)})"
        return self.write_error
