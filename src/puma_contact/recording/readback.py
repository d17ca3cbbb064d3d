"""Read a puma_contact MCAP recording back into rows, also when it was cut short."""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass, field
from functools import cached_property
from io import BytesIO
from pathlib import Path

import lz4.frame
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Message, Metadata
from numba import njit

from puma_contact.recording.mcap_writer import MCAP0_MAGIC
from puma_contact.recording.protobuf_schema import FixedEncoder
from puma_contact.recording.signals import CONTROLLER_TOPIC, STATUS_TOPIC, Layout, topic_groups
from puma_contact.settings import SettingsError

_RECORD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE = struct.Struct("<HIQ")  # channel id, sequence, log time (publish time follows)
_MESSAGE_SIZE = _MESSAGE.size + 8
# Records read past: indexes, statistics and the summary's copies of schemas and channels.
_SKIPPED = {
    Opcode.MESSAGE_INDEX,
    Opcode.CHUNK_INDEX,
    Opcode.ATTACHMENT_INDEX,
    Opcode.METADATA_INDEX,
    Opcode.STATISTICS,
    Opcode.SUMMARY_OFFSET,
    Opcode.DATA_END,
    Opcode.SCHEMA,
    Opcode.HEADER,
}


@dataclass
class Segment:
    """One chunk's messages of one topic: log times and payloads, as a (n, size) byte array
    when they all have one size (the 1 kHz topics), else a list."""

    times: np.ndarray
    payloads: np.ndarray | list[bytes]

    def pairs(self) -> list[tuple[int, bytes]]:
        payloads = self.payloads if isinstance(self.payloads, list) else [row.tobytes() for row in self.payloads]
        return list(zip(self.times.tolist(), payloads, strict=True))


@dataclass
class Recording:
    """A recording's rows (one per control tick), layout, metadata and final status."""

    layout: Layout
    rows: np.ndarray
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    status: dict | None
    complete: bool
    segments: dict[str, list[Segment]] = field(repr=False, default_factory=dict)

    @cached_property
    def messages(self) -> dict[str, list[tuple[int, bytes]]]:
        """{topic: [(log time ns, payload), ...]} in file order."""
        return {topic: [m for segment in parts for m in segment.pairs()] for topic, parts in self.segments.items()}

    @property
    def settings(self) -> dict:
        """The run's resolved settings, flat with dotted keys ({'wall.k_e': 100.0, ...})."""
        return {k: json.loads(v) for k, v in self.metadata["settings"].items()}

    def attachments_text(self) -> dict[str, str]:
        """The attached files as text: the exact MJCF of the run ({'scene.xml': ..., 'puma560.xml': ...})."""
        return {name: data.decode() for name, data in self.attachments.items()}

    def arrays(self) -> dict[str, np.ndarray]:
        """{group: array} with one row per control tick: (n,) for one-value groups such as
        't' [s] and 'force' [N], (n, 3) for per-joint ones such as 'q' [rad] and 'tau' [N m];
        the groups are the record layout (docs/api.md), the controller's internals included."""
        return self.layout.split(self.rows)


class RecordingError(SettingsError):
    """The file is not a puma_contact recording that can be read."""


class _DamagedChunk(ValueError):
    """A chunk read whole whose bytes differ from those written: damage, not a file cut short."""


def _chunk_data(chunk: Chunk) -> bytes:
    """The chunk's records, checked against its CRC (0: the writer computed none)."""
    if chunk.compression == "lz4":
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _DamagedChunk(
            f"the chunk of the messages from t={chunk.message_start_time / 1e9:.3f} s fails its CRC check"
        )
    return data


@njit(cache=True)
def record_spans(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(opcode, body offset, body length) of each record in a chunk's bytes; raises if a
    record runs past the end."""
    capacity = buf.size // 9 + 1
    ops = np.empty(capacity, np.uint8)
    starts = np.empty(capacity, np.int64)
    lengths = np.empty(capacity, np.int64)
    offset, count = np.int64(0), 0
    while offset < buf.size:
        if offset + 9 > buf.size:
            raise ValueError("a chunk record runs past its chunk")
        length = np.int64(0)
        for k in range(8):
            length |= np.int64(buf[offset + 1 + k]) << (8 * k)
        if length < 0 or offset + 9 + length > buf.size:
            raise ValueError("a chunk record runs past its chunk")
        ops[count], starts[count], lengths[count] = buf[offset], offset + 9, length
        offset += 9 + length
        count += 1
    return ops[:count], starts[:count], lengths[:count]


def _chunk_messages(data: bytes, channels: dict[int, str]) -> dict[str, Segment]:
    """The message records of one decompressed chunk, located by a compiled scan of the
    record headers and gathered per channel with numpy (the `mcap` package builds a Python
    object per record, which costs seconds for a 30 s run)."""
    buf = np.frombuffer(data, np.uint8)
    ops, starts, lengths = record_spans(buf)
    for k in np.flatnonzero(ops == Opcode.CHANNEL):
        channel = Channel.read(ReadDataStream(BytesIO(data[starts[k] : starts[k] + lengths[k]])))
        channels[channel.id] = channel.topic
    is_message = ops == Opcode.MESSAGE
    body, length = starts[is_message], lengths[is_message]
    if (length < _MESSAGE_SIZE).any():
        raise ValueError("a message record shorter than its header")
    ids = buf[body].astype(np.uint16) | (buf[body + 1].astype(np.uint16) << 8)
    times = buf[(body + 6)[:, None] + np.arange(8)].view("<u8")[:, 0]
    segments = {}
    for channel in np.unique(ids).tolist():
        if channel not in channels:
            raise ValueError(f"a message on the unknown channel {channel}")
        mine = ids == channel
        first, size = body[mine] + _MESSAGE_SIZE, length[mine] - _MESSAGE_SIZE
        if (size == size[0]).all():
            payloads: np.ndarray | list[bytes] = buf[first[:, None] + np.arange(size[0])]
        else:
            payloads = [data[b : b + n] for b, n in zip(first.tolist(), size.tolist(), strict=True)]
        segments[channels[channel]] = Segment(times[mine], payloads)
    return segments


def _read_file(
    path: Path,
    metadata: dict[str, dict[str, str]],
    attachments: dict[str, bytes],
    segments: dict[str, list[Segment]],
) -> bool:
    """One pass over the file's records; False if it ended in a damaged record.

    A killed run leaves a file cut anywhere: everything before the first record that is cut
    or cannot be parsed is kept. Message index and summary records are skipped unread (the
    `mcap` package's stream reader parses every index entry, which costs more than the data).
    """
    channels: dict[int, str] = {}
    with Path(path).open("rb") as f:
        if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            return False
        try:
            while True:
                head = f.read(_RECORD.size)
                if len(head) < _RECORD.size:
                    return False  # cut before the footer
                opcode, length = _RECORD.unpack(head)
                if opcode in _SKIPPED:
                    f.seek(length, 1)
                    continue
                body = f.read(length)
                if len(body) < length:
                    return False
                if opcode == Opcode.FOOTER:
                    return f.read(len(MCAP0_MAGIC)) == MCAP0_MAGIC
                stream = ReadDataStream(BytesIO(body))
                if opcode == Opcode.CHUNK:
                    # parsed whole before it is kept: a chunk whose CRC fails is damage; one that
                    # does not decompress or parse is where the file was cut or overwritten (a
                    # full disk leaves a partly written chunk and whatever came after it)
                    try:
                        chunk = _chunk_messages(_chunk_data(Chunk.read(stream)), channels)
                    except _DamagedChunk:
                        raise
                    except Exception:
                        return False
                    for topic, segment in chunk.items():
                        segments.setdefault(topic, []).append(segment)
                elif opcode == Opcode.CHANNEL:
                    channel = Channel.read(stream)
                    channels[channel.id] = channel.topic
                elif opcode == Opcode.MESSAGE:
                    message = Message.read(stream, length)
                    segments.setdefault(channels[message.channel_id], []).append(
                        Segment(np.array([message.log_time], dtype=np.uint64), [message.data])
                    )
                elif opcode == Opcode.METADATA:
                    record = Metadata.read(stream)
                    metadata[record.name] = dict(record.metadata)
                elif opcode == Opcode.ATTACHMENT:
                    attachment = Attachment.read(stream)
                    attachments[attachment.name] = attachment.data
        except _DamagedChunk:
            raise
        except Exception:
            return False


def _layout(metadata: dict[str, dict[str, str]]) -> tuple[Layout, dict[str, tuple]]:
    """The record layout and the topics of a recording, checked to be well formed."""
    groups = json.loads(metadata["run"]["layout"])
    controller_groups = json.loads(metadata["run"]["controller_groups"])
    for g in (groups, controller_groups):
        if not isinstance(g, list) or not all(
            isinstance(x, list) and len(x) == 2 and isinstance(x[0], str) and type(x[1]) is int and 0 < x[1] <= 1000
            for x in g
        ):
            raise ValueError(f"the layout {str(g)[:60]} is not a list of [name, size]")
    layout = Layout(tuple(tuple(g) for g in groups))
    if "t" not in layout.slices:
        raise ValueError("the layout has no time column")
    controller = json.loads(metadata["settings"]["controller"])
    if not isinstance(controller, str):
        raise ValueError(f"the controller {controller!r} is not a name")
    return layout, topic_groups(layout, controller, tuple(tuple(g) for g in controller_groups))


def _fixed_payloads(topic: str, segments: list[Segment], n: int, size: int) -> np.ndarray:
    """The first n payloads of a fixed-layout topic as one (n, size) byte array."""
    blocks = []
    for segment in segments:
        block = segment.payloads
        if isinstance(block, list):
            sizes = {len(m) for m in block}
            if sizes != {size}:
                raise ValueError(f"a message on {topic} has {min(sizes - {size})} bytes, expected {size}")
            block = np.frombuffer(b"".join(block), np.uint8).reshape(len(block), size)
        elif block.shape[1] != size:
            raise ValueError(f"a message on {topic} has {block.shape[1]} bytes, expected {size}")
        blocks.append(block)
    return np.concatenate(blocks)[:n]


def _decode(topic: str, encoder: FixedEncoder, payloads: np.ndarray) -> np.ndarray:
    """Decode one topic's messages (rows of bytes); every one must have the field tags."""
    fields = encoder.fields
    decoded = np.ascontiguousarray(payloads).view(encoder.dtype)[:, 0]
    template = encoder.encode_block(np.zeros(1), {name: np.zeros((1, n) if n > 1 else 1) for name, n in fields})
    for name in encoder.dtype.names or ():
        if name.startswith(("tag_", "len_")) and (decoded[name] != template[name][0]).any():
            raise ValueError(f"garbled messages on {topic}")
    return decoded


def read_recording(path: Path) -> Recording:
    """Decode every channel; stop at the first damaged record of a truncated file."""
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    segments: dict[str, list[Segment]] = {}
    try:
        complete = _read_file(path, metadata, attachments, segments)
    except _DamagedChunk as exc:
        raise RecordingError(f"{path}: a damaged recording ({exc})") from None
    run = metadata.get("run")
    if run is None or "layout" not in run or "settings" not in metadata:
        raise RecordingError(f"{path}: not a puma_contact recording (no run metadata)")
    try:
        layout, topics = _layout(metadata)
        status = None
        if STATUS_TOPIC in segments:
            last = segments[STATUS_TOPIC][-1].payloads[-1]
            status = json.loads(last if isinstance(last, bytes) else last.tobytes())
        if status is not None and not (isinstance(status, dict) and {"status", "reason", "sim_time"} <= set(status)):
            raise ValueError("the /run/status message is not a status")
        # Only ticks present on every topic make a row (a cut-short block may be partial).
        counts = {topic: sum(len(seg.times) for seg in segments.get(topic, [])) for topic in topics}
        n = min(counts.values(), default=0)
        rows = np.empty((n, layout.width))
        if n:
            for topic, fields in topics.items():
                encoder = FixedEncoder(fields)
                payloads = _fixed_payloads(topic, segments[topic], n, encoder.dtype.itemsize)
                decoded = _decode(topic, encoder, payloads)
                rows[:, layout["t"]] = decoded["t"][:, None]
                for name, _size in fields:
                    rows[:, layout[name]] = decoded[name].reshape(n, -1)
    except RecordingError:
        raise
    except Exception as exc:
        raise RecordingError(
            f"{path}: a damaged puma_contact recording ({type(exc).__name__}: {exc})".splitlines()[0]
        ) from None
    complete &= status is not None
    return Recording(layout, rows, metadata, attachments, status, complete, segments)


__all__ = ["CONTROLLER_TOPIC", "Recording", "RecordingError", "read_recording"]
