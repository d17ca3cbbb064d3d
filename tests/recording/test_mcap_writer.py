"""The block MCAP writer and the hand-serialized /tf messages, read back with the official
`mcap` reader and decoded with protobuf's own classes."""

from __future__ import annotations

import io

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from mcap.reader import NonSeekingReader, make_reader

from puma_contact.recording.foxglove import WORLD_FRAME, FrameTransformsEncoder
from puma_contact.recording.mcap_writer import McapWriter
from puma_contact.recording.protobuf_schema import FixedEncoder


def protobuf_frame_transforms(bodies, pos, quat_wxyz, t_ns: int) -> FrameTransforms:
    """The same message built with protobuf's classes."""
    msg = FrameTransforms()
    for b, body in enumerate(bodies):
        w, x, y, z = (float(v) for v in quat_wxyz[b])
        tf = msg.transforms.add(
            parent_frame_id=WORLD_FRAME,
            child_frame_id=body,
            translation=Vector3(x=float(pos[b, 0]), y=float(pos[b, 1]), z=float(pos[b, 2])),
            rotation=Quaternion(x=x, y=y, z=z, w=w),
        )
        tf.timestamp.seconds, tf.timestamp.nanos = divmod(int(t_ns), 1_000_000_000)
    return msg


def test_frame_transforms_decode_as_protobuf_builds_them():
    rng = np.random.default_rng(0)
    bodies = ["link1", "link2", "link3", "plate", "tcp"]
    stamps = np.array([0, 1, 127, 128, 999_999_999, 1_000_000_000, 5_123_456_789, 300_000_000_000, 10_000_000])
    pos, quat = rng.normal(size=(len(stamps), 5, 3)), rng.normal(size=(len(stamps), 5, 4))
    pos[0, 0] = 0.0  # zeros, which protobuf leaves out and the encoder writes
    messages = FrameTransformsEncoder(bodies).encode(pos, quat, stamps)
    for k, t in enumerate(stamps):
        assert FrameTransforms.FromString(messages[k]) == protobuf_frame_transforms(bodies, pos[k], quat[k], t)


def write_file(blocks: int = 3, n: int = 50) -> tuple[bytes, list]:
    """A file of `blocks` chunks: two fixed topics per tick plus a variable message per block."""
    stream = io.BytesIO()
    writer = McapWriter(stream, compression="lz4")
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "protobuf", b"")
    a = writer.register_channel("/a", "protobuf", schema)
    b = writer.register_channel("/b", "protobuf", schema)
    v = writer.register_channel("/v", "json", 0)
    writer.add_metadata("m", {"k": "v"})
    writer.add_attachment(1, 2, "x.xml", "application/xml", b"<x/>")
    enc_a, enc_b = FixedEncoder((("q", 3),)), FixedEncoder((("f", 1),))
    expected = []
    for block in range(blocks):
        t = (block * n + np.arange(n)) * 1e-3
        stamps = np.round(t * 1e9).astype(np.int64)
        q = np.column_stack([t, -t, 2 * t])
        writer.add_message(v, int(stamps[n // 2]), b'{"block": %d}' % block, int(stamps[n // 2]))
        writer.add_fixed_messages(stamps, [a, b], [enc_a, enc_b], t, {"q": q, "f": t})
        writer.flush()
        expected += [(int(s), "/a", r) for s, r in zip(stamps, enc_a.encode(t, {"q": q}), strict=False)]
        expected += [(int(s), "/b", r) for s, r in zip(stamps, enc_b.encode(t, {"f": t}), strict=False)]
        expected.append((int(stamps[n // 2]), "/v", b'{"block": %d}' % block))
    writer.finish()
    return stream.getvalue(), expected


def test_block_writer_file_reads_back_with_the_official_reader():
    data, expected = write_file()
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary.statistics.message_count == len(expected) == 303
    assert summary.statistics.chunk_count == 3
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[i]: n for i, n in summary.statistics.channel_message_counts.items()}
    assert counts == {"/a": 150, "/b": 150, "/v": 3}
    got = [(m.log_time, c.topic, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
    assert [g[0] for g in got] == sorted(g[0] for g in got)  # the index gives time order
    assert sorted(got) == sorted(expected)
    assert reader.get_summary().attachment_indexes[0].name == "x.xml"
    assert [m.name for m in reader.iter_metadata()] == ["m"]
    # and sequentially, as a file cut short is read
    sequential = [(m.log_time, c.topic, m.data) for _, c, m in NonSeekingReader(io.BytesIO(data)).iter_messages()]
    assert sorted(sequential) == sorted(expected)


@pytest.mark.parametrize("topic", ["/a", "/b", "/v"])
def test_block_writer_message_indexes_point_at_the_messages(topic):
    data, expected = write_file(blocks=2)
    reader = make_reader(io.BytesIO(data))
    got = [(m.log_time, m.data) for _, c, m in reader.iter_messages(topics=[topic])]
    assert got == sorted((s, r) for s, tp, r in expected if tp == topic)
