"""Foxglove protobuf messages for the 3D views: link poses (FrameTransforms) and geometry
(SceneUpdate). Foxglove's 3D panel uses both; Rerun's MCAP importer turns FrameTransforms
into transforms."""

from __future__ import annotations

import threading

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.descriptor_pb2 import FileDescriptorSet

from puma_contact.interfaces import RunStatus
from puma_contact.recording.signals import (
    SCENE_TOPIC,
    STATUS_SCHEMA,
    STATUS_TOPIC,
    TF_TOPIC,
    Layout,
    every_nth_tick,
    topic_groups,
)
from puma_contact.robot.geometry import Shape
from puma_contact.settings import RecordingSettings

WORLD_FRAME = "world"


def schema_data(message_class) -> bytes:
    """FileDescriptorSet of a message's .proto file and all its dependencies, dependencies first."""
    fds, seen = FileDescriptorSet(), set()

    def add(fd) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds.SerializeToString()


def _pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(
        position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])), orientation=Quaternion(x=x, y=y, z=z, w=w)
    )


def scene_update(shapes: list[Shape]) -> bytes:
    """One entity per body (in the body's frame) with its geoms; capsules as cylinder + 2 spheres."""
    entities: dict[str, SceneEntity] = {}
    for s in shapes:
        ent = entities.setdefault(s.body, SceneEntity(id=s.body, frame_id=s.body if s.body != "world" else WORLD_FRAME))
        r, g, b, a = (float(v) for v in s.rgba)
        color = Color(r=r, g=g, b=b, a=a)
        pose = _pose(s.pos, s.quat_wxyz)
        if s.kind == "box":
            size = 2 * s.size
            ent.cubes.append(CubePrimitive(pose=pose, size=Vector3(x=size[0], y=size[1], z=size[2]), color=color))
        elif s.kind == "sphere":
            d = 2 * float(s.size[0])
            ent.spheres.append(SpherePrimitive(pose=pose, size=Vector3(x=d, y=d, z=d), color=color))
        else:
            d, length = 2 * float(s.size[0]), 2 * float(s.size[1])
            ent.cylinders.append(
                CylinderPrimitive(
                    pose=pose, size=Vector3(x=d, y=d, z=length), bottom_scale=1.0, top_scale=1.0, color=color
                )
            )
            if s.kind == "capsule":
                axis = s.axis()
                for end in (-1.0, 1.0):
                    centre = s.pos + end * s.size[1] * axis
                    ent.spheres.append(
                        SpherePrimitive(pose=_pose(centre, s.quat_wxyz), size=Vector3(x=d, y=d, z=d), color=color)
                    )
    return SceneUpdate(entities=list(entities.values())).SerializeToString()


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low = value & 0x7F
        value >>= 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def _field(number: int, payload: bytes) -> bytes:
    """A length-delimited protobuf field."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _stamp_field(t_ns: int) -> bytes:
    """The Timestamp field (number 1) of a FrameTransform, as protobuf writes it."""
    seconds, nanos = divmod(int(t_ns), 1_000_000_000)
    return _field(1, (b"\x08" + _varint(seconds) if seconds else b"") + (b"\x10" + _varint(nanos) if nanos else b""))


class FrameTransformsEncoder:
    """FrameTransforms world -> each body, serialized for a whole block at once.

    Every message has the same frame names and field layout; only the time stamp (whose
    varints change length) and the 7 doubles per body change. Messages whose stamps have
    the same length share one numpy structured layout, so a block is encoded without a
    Python loop over bodies. The bytes decode as the protobuf message (tests compare them
    with protobuf's own serializer).
    """

    _DOUBLE = np.dtype([("tag", "u1"), ("value", "<f8")])

    def __init__(self, bodies: list[str]) -> None:
        self._frames = [_field(2, WORLD_FRAME.encode()) + _field(3, body.encode()) for body in bodies]
        self._templates: dict[int, np.ndarray] = {}

    def _template(self, stamp_size: int) -> np.ndarray:
        """One message's layout for stamps of this size, with every constant byte filled in."""
        if stamp_size not in self._templates:
            fields: list[tuple] = []
            for b, frames in enumerate(self._frames):
                fields += [
                    (f"head{b}", "u1", (2,)),
                    (f"stamp{b}", f"V{stamp_size}"),
                    (f"frames{b}", f"V{len(frames)}"),
                    (f"vec{b}", "u1", (2,)),
                    (f"t{b}", self._DOUBLE, (3,)),
                    (f"quat{b}", "u1", (2,)),
                    (f"r{b}", self._DOUBLE, (4,)),
                ]
            template = np.zeros(1, dtype=np.dtype(fields))
            for b, frames in enumerate(self._frames):
                body_size = stamp_size + len(frames) + 2 + 27 + 2 + 36
                assert body_size < 128  # one-byte lengths
                template[f"head{b}"] = (0x0A, body_size)
                template[f"frames{b}"] = np.void(frames)
                template[f"vec{b}"] = (0x22, 27)
                template[f"quat{b}"] = (0x2A, 36)
                template[f"t{b}"]["tag"] = (0x09, 0x11, 0x19)
                template[f"r{b}"]["tag"] = (0x09, 0x11, 0x19, 0x21)
            self._templates[stamp_size] = template
        return self._templates[stamp_size]

    def encode(self, pos: np.ndarray, quat_wxyz: np.ndarray, t_ns: np.ndarray) -> list[bytes]:
        """Messages for n instants: pos (n, bodies, 3), quat_wxyz (n, bodies, 4), t_ns (n,)."""
        stamps = [_stamp_field(t) for t in t_ns]
        out: list[bytes] = [b""] * len(stamps)
        sizes = np.array([len(s) for s in stamps])
        xyzw = quat_wxyz[:, :, [1, 2, 3, 0]]
        for size in np.unique(sizes):
            rows = np.flatnonzero(sizes == size)
            block = np.repeat(self._template(int(size)), len(rows))
            stamp_bytes = np.frombuffer(b"".join(stamps[r] for r in rows), dtype=f"V{size}")
            for b in range(len(self._frames)):
                block[f"stamp{b}"] = stamp_bytes
                block[f"t{b}"]["value"] = pos[rows, b]
                block[f"r{b}"]["value"] = xyzw[rows, b]
            raw = block.tobytes()
            width = block.dtype.itemsize
            for i, r in enumerate(rows):
                out[r] = raw[i * width : (i + 1) * width]
        return out


def _first_subscription(event: threading.Event):
    """A server listener that sets `event` when a client subscribes to a topic (is ready to
    receive); foxglove is imported with the server, not with this module."""
    from foxglove.websocket import ServerListener

    class FirstSubscription(ServerListener):
        def on_subscribe(self, client, channel) -> None:
            event.set()

    return FirstSubscription()


class FoxgloveServer:
    """A live Foxglove WebSocket server for one run: the same topics, schemas and messages as
    the run's MCAP file (`recording.McapRecorder`), sent block by block as the run goes.

    The app joins at ws://127.0.0.1:PORT ("Open connection" > "Foxglove WebSocket"). A client
    that joins late sees the run from then on; `/scene` is sent again with every block so
    that its 3D panel has the geometry whenever it joins.
    """

    FINAL_GRACE = 0.5  # s the server stays up after the final status, so clients receive it
    STOP_TIMEOUT = 5.0  # s to wait for the server to stop; a client that reads nothing blocks it

    def __init__(
        self,
        port: int,
        config: RecordingSettings,
        layout: Layout,
        controller_groups: tuple[tuple[str, int], ...],
        mjcf: dict[str, str],
    ) -> None:
        import json

        import foxglove

        from puma_contact.recording.protobuf_schema import FixedEncoder, file_descriptor_set, message_name
        from puma_contact.robot.geometry import BodyPoses, scene_from_files, shapes

        # A block (1 s of simulated time) arrives in one burst of ticks x topics messages; the
        # server drops what does not fit in a client's queue, so it holds a few blocks.
        topics = topic_groups(layout, config.controller, controller_groups)
        backlog = 4 * config.block_ticks * (len(topics) + 1)
        self._subscribed = threading.Event()
        try:
            self.server = foxglove.start_server(
                name="puma_contact",
                host="127.0.0.1",
                port=port,
                message_backlog_size=backlog,
                server_listener=_first_subscription(self._subscribed),
            )
        except Exception as exc:  # the port is taken, or not ours to bind
            from puma_contact.settings import SettingsError

            raise SettingsError(f"--foxglove-serve {port}: cannot serve on 127.0.0.1:{port} ({exc})") from None
        self.url = f"ws://127.0.0.1:{self.server.port}"
        self._layout = layout
        self._channels = []
        for topic, fields in topics.items():
            name = message_name(topic)
            schema = foxglove.Schema(
                name=f"puma_contact.{name}", encoding="protobuf", data=file_descriptor_set(name, fields)
            )
            self._channels.append(
                (foxglove.Channel(topic, schema=schema, message_encoding="protobuf"), FixedEncoder(fields))
            )
        self._status = foxglove.Channel(
            STATUS_TOPIC,
            message_encoding="json",
            schema=foxglove.Schema(
                name="puma_contact.RunStatus", encoding="jsonschema", data=json.dumps(STATUS_SCHEMA).encode()
            ),
        )

        def channel(topic: str, message_class) -> foxglove.Channel:
            schema = foxglove.Schema(
                name=message_class.DESCRIPTOR.full_name, encoding="protobuf", data=schema_data(message_class)
            )
            return foxglove.Channel(topic, schema=schema, message_encoding="protobuf")

        self._tf = channel(TF_TOPIC, FrameTransforms)
        self._scene = channel(SCENE_TOPIC, SceneUpdate)
        model = scene_from_files(mjcf)
        self._scene_data = scene_update(shapes(model))
        self._poses = BodyPoses(model, config.wall, with_tcp=True)
        self._transforms = FrameTransformsEncoder(self._poses.frames)
        self._period = config.control_period
        self._view_every = config.view_every
        self._last = 0
        self._scene.log(self._scene_data, log_time=0)

    def wait_for_client(self, poll: float = 0.1) -> bool:
        """Block until a client subscribes to a topic (True), or SIGINT or SIGTERM asks the
        run to stop (False)."""
        from puma_contact.interfaces import StopRequest

        while not self._subscribed.wait(poll):
            if StopRequest.signal_name:
                return False
        return True

    def __call__(self, rows: np.ndarray) -> None:
        if len(rows) == 0:
            return
        values = self._layout.split(rows)
        t = values["t"]
        stamps = np.round(t * 1e9).astype(np.int64)
        for channel, encoder in self._channels:
            for stamp, data in zip(stamps.tolist(), encoder.encode(t, values), strict=False):
                channel.log(data, log_time=stamp)
        view = every_nth_tick(t, self._period, self._view_every)
        if len(view):
            pos, quat = self._poses(values["q"][view], values["deflection"][view])
            for stamp, data in zip(
                stamps[view].tolist(), self._transforms.encode(pos, quat, stamps[view]), strict=False
            ):
                self._tf.log(data, log_time=stamp)
        self._last = int(stamps[-1])
        self._scene.log(self._scene_data, log_time=self._last)

    def close(self, status: RunStatus) -> str | None:
        """Send the final status (as on /run/status in the MCAP file) and stop the server;
        a warning if a client kept it from stopping (the process then exits without it)."""
        import time

        from puma_contact.recording.targets import close_within

        stamp = max(self._last, round(status.sim_time * 1e9))
        message = {"status": status.status, "reason": status.reason, "sim_time": status.sim_time, "ticks": status.ticks}
        self._status.log(message, log_time=stamp)
        time.sleep(self.FINAL_GRACE)
        if close_within(self.server.stop, self.STOP_TIMEOUT, "foxglove"):
            return None
        return f"a Foxglove client stopped reading; dropped it after {self.STOP_TIMEOUT:g} s"


__all__ = ["FoxgloveServer", "FrameTransforms", "FrameTransformsEncoder", "SceneUpdate", "scene_update", "schema_data"]
