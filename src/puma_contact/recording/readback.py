"""Read a puma_contact MCAP recording back into rows, also when it was cut short."""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Message, Metadata
from numba import njit

from puma_contact.recording.mcap_writer import MCAP0_MAGIC
from puma_contact.recording.protobuf_schema import FixedEncoder
from puma_contact.recording.signals import CONTROLLER_TOPIC, CUT_METADATA, STATUS_TOPIC, Layout, topic_groups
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


class _RunRecord:
    """What a recording says about its run, read from its metadata and attachments."""

    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]

    @property
    def settings(self) -> dict:
        """The run's resolved settings, flat with dotted keys ({'wall.k_e': 100.0, ...})."""
        return {k: json.loads(v) for k, v in self.metadata["settings"].items()}

    def attachments_text(self) -> dict[str, str]:
        """The attached files as text: the exact MJCF of the run ({'scene.xml': ..., 'puma560.xml': ...})."""
        return {name: data.decode() for name, data in self.attachments.items()}


@dataclass
class Recording(_RunRecord):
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


class _Walk:
    """One pass over a file's records: iterating gives the (topic, Segment) of each chunk's
    messages (and of each message outside a chunk) in file order, and fills `metadata` and
    `attachments` on the way; afterwards `complete` is False if the file ended in a damaged
    record. A chunk whose CRC fails raises _DamagedChunk.

    A killed run leaves a file cut anywhere: everything before the first record that is cut
    or cannot be parsed is kept. Message index and summary records are skipped unread (the
    `mcap` package's stream reader parses every index entry, which costs more than the data).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.complete = False

    def __iter__(self) -> Iterator[tuple[str, Segment]]:
        channels: dict[int, str] = {}
        with Path(self.path).open("rb") as f:
            if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
                return
            try:
                while True:
                    at = f.tell()
                    head = f.read(_RECORD.size)
                    if len(head) < _RECORD.size:
                        return  # cut before the footer
                    opcode, length = _RECORD.unpack(head)
                    if opcode in _SKIPPED:
                        f.seek(length, 1)
                        continue
                    body = f.read(length)
                    if len(body) < length:
                        return
                    if opcode == Opcode.FOOTER:
                        self.complete = f.read(len(MCAP0_MAGIC)) == MCAP0_MAGIC
                        return
                    stream = ReadDataStream(BytesIO(body))
                    if opcode == Opcode.CHUNK:
                        # parsed whole before it is kept: a chunk whose CRC fails is damage; one that
                        # does not decompress or parse is where the file was cut or overwritten (a
                        # full disk leaves a partly written chunk and whatever came after it) if
                        # the file is not finished, or if it begins where the recorder said a
                        # write failed; otherwise it is damage too
                        try:
                            chunk = _chunk_messages(_chunk_data(Chunk.read(stream)), channels)
                        except _DamagedChunk:
                            raise
                        except Exception as exc:
                            cut = _cut_at(f)
                            if cut is not None and at < cut:
                                raise _DamagedChunk(f"a chunk does not decompress ({type(exc).__name__})") from None
                            return
                        yield from chunk.items()
                    elif opcode == Opcode.CHANNEL:
                        channel = Channel.read(stream)
                        channels[channel.id] = channel.topic
                    elif opcode == Opcode.MESSAGE:
                        message = Message.read(stream, length)
                        yield (
                            channels[message.channel_id],
                            Segment(np.array([message.log_time], dtype=np.uint64), [message.data]),
                        )
                    elif opcode == Opcode.METADATA:
                        record = Metadata.read(stream)
                        self.metadata[record.name] = dict(record.metadata)
                    elif opcode == Opcode.ATTACHMENT:
                        attachment = Attachment.read(stream)
                        self.attachments[attachment.name] = attachment.data
            except _DamagedChunk:
                raise
            except Exception:
                return


def _cut_at(f: BinaryIO) -> int | None:
    """Where a finished file may hold a partly written chunk: the offset its recorder wrote in
    the CUT_METADATA record after a failed write, or the file's end if it wrote none (every
    chunk is whole). None for a file that was not finished (no summary): it may be cut anywhere.
    The file position is kept."""
    from mcap.exceptions import McapError
    from mcap.reader import SeekingReader

    at = f.tell()
    try:
        f.seek(0)
        summary = SeekingReader(f).get_summary()
        if summary is None:
            return None
        for index in summary.metadata_indexes:
            if index.name == CUT_METADATA:
                f.seek(index.offset + _RECORD.size)
                body = ReadDataStream(BytesIO(f.read(index.length - _RECORD.size)))
                return int(Metadata.read(body).metadata["at"])
        return f.seek(0, 2)
    except (McapError, OSError, ValueError, KeyError, struct.error):
        return None
    finally:
        f.seek(at)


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


def _fixed_payloads(topic: str, parts: list[np.ndarray | list[bytes]], size: int) -> np.ndarray:
    """The payloads of a fixed-layout topic as one (n, size) byte array."""
    blocks = []
    for block in parts:
        if isinstance(block, list):
            sizes = {len(m) for m in block}
            if sizes != {size}:
                raise ValueError(f"a message on {topic} has {min(sizes - {size})} bytes, expected {size}")
            block = np.frombuffer(b"".join(block), np.uint8).reshape(len(block), size)
        elif block.shape[1] != size:
            raise ValueError(f"a message on {topic} has {block.shape[1]} bytes, expected {size}")
        blocks.append(block)
    return np.concatenate(blocks)


def _decode(topic: str, encoder: FixedEncoder, payloads: np.ndarray) -> np.ndarray:
    """Decode one topic's messages (rows of bytes); every one must have the field tags."""
    fields = encoder.fields
    decoded = np.ascontiguousarray(payloads).view(encoder.dtype)[:, 0]
    template = encoder.encode_block(np.zeros(1), {name: np.zeros((1, n) if n > 1 else 1) for name, n in fields})
    for name in encoder.dtype.names or ():
        if name.startswith(("tag_", "len_")) and (decoded[name] != template[name][0]).any():
            raise ValueError(f"garbled messages on {topic}")
    return decoded


class _Rows:
    """Rows from the messages of every topic, as far as every topic has them: a cut-short
    block may be partial, and the rest of a topic waits for the next chunk."""

    def __init__(self, layout: Layout, topics: dict[str, tuple]) -> None:
        self._layout, self._topics = layout, topics
        self._encoders = {topic: FixedEncoder(fields) for topic, fields in topics.items()}
        self._pending: dict[str, list[np.ndarray | list[bytes]]] = {topic: [] for topic in topics}
        self.counts = dict.fromkeys(topics, 0)  # messages waiting, per topic

    def add(self, topic: str, segment: Segment) -> None:
        if topic in self._pending:
            self._pending[topic].append(segment.payloads)
            self.counts[topic] += len(segment.times)

    def take(self) -> np.ndarray:
        """The rows of the ticks every topic has now (maybe none)."""
        n = min(self.counts.values(), default=0)
        rows = np.empty((n, self._layout.width))
        if not n:
            return rows
        for topic, fields in self._topics.items():
            encoder = self._encoders[topic]
            payloads = _fixed_payloads(topic, self._pending[topic], encoder.dtype.itemsize)
            decoded = _decode(topic, encoder, payloads[:n])
            rows[:, self._layout["t"]] = decoded["t"][:, None]
            for name, _size in fields:
                rows[:, self._layout[name]] = decoded[name].reshape(n, -1)
            self._pending[topic] = [payloads[n:]] if len(payloads) > n else []
            self.counts[topic] -= n
        return rows


def _header(path: Path, metadata: dict[str, dict[str, str]]) -> tuple[Layout, dict[str, tuple]]:
    """The layout and topics of a recording's metadata, or a RecordingError."""
    run = metadata.get("run")
    if run is None or "layout" not in run or "settings" not in metadata:
        raise RecordingError(f"{path}: not a puma_contact recording (no run metadata)")
    try:
        return _layout(metadata)
    except Exception as exc:
        raise _damaged(path, exc) from None


def _damaged(path: Path, exc: Exception) -> RecordingError:
    return RecordingError(f"{path}: a damaged puma_contact recording ({type(exc).__name__}: {exc})".splitlines()[0])


def _status(payload: bytes | np.ndarray) -> dict:
    status = json.loads(payload if isinstance(payload, bytes) else payload.tobytes())
    if not (isinstance(status, dict) and {"status", "reason", "sim_time"} <= set(status)):
        raise ValueError("the /run/status message is not a status")
    return status


def read_recording(path: Path) -> Recording:
    """Decode every channel; stop at the first damaged record of a truncated file."""
    walk = _Walk(path)
    segments: dict[str, list[Segment]] = {}
    try:
        for topic, segment in walk:
            segments.setdefault(topic, []).append(segment)
    except _DamagedChunk as exc:
        raise RecordingError(f"{path}: a damaged recording ({exc})") from None
    layout, topics = _header(path, walk.metadata)
    try:
        status = _status(segments[STATUS_TOPIC][-1].payloads[-1]) if STATUS_TOPIC in segments else None
        rows = _Rows(layout, topics)
        for topic in topics:
            for segment in segments.get(topic, []):
                rows.add(topic, segment)
        table = rows.take()
    except Exception as exc:
        raise _damaged(path, exc) from None
    complete = walk.complete and status is not None
    return Recording(layout, table, walk.metadata, walk.attachments, status, complete, segments)


def _row_blocks(path: Path, walk: _Walk, last_status: list[bytes | np.ndarray]) -> Iterator[np.ndarray]:
    """The rows of a walk over the file, a chunk at a time; the final status's payload
    goes into last_status. The segments before the run's metadata wait for it (a
    puma_contact recording writes its metadata first)."""
    early: list[tuple[str, Segment]] = []
    rows: _Rows | None = None
    try:
        for topic, segment in walk:
            if topic == STATUS_TOPIC:
                last_status[:] = [segment.payloads[-1]]
            if rows is None:
                early.append((topic, segment))
                if "run" not in walk.metadata or "settings" not in walk.metadata:
                    continue
                rows = _Rows(*_header(path, walk.metadata))
                for item in early:
                    rows.add(*item)
                early.clear()
            else:
                rows.add(topic, segment)
            block = rows.take()
            if len(block):
                yield block
    except _DamagedChunk as exc:
        raise RecordingError(f"{path}: a damaged recording ({exc})") from None
    except RecordingError:
        raise
    except Exception as exc:  # garbled messages
        raise _damaged(path, exc) from None


@dataclass
class StreamedRecording(_RunRecord):
    """A recording read chunk by chunk, in memory that does not grow with the file: once when
    it is opened (metadata, final status, number of ticks and last time; every chunk checked
    and decoded, so damage is found before anything is shown) and again by `blocks()`."""

    path: Path
    layout: Layout
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    status: dict | None
    complete: bool
    ticks: int  # rows, as in read_recording
    t_last: float  # s: the time of the last row (nan without rows)

    def blocks(self) -> Iterator[np.ndarray]:
        """The rows (read_recording's, in pieces), as far as they were when it was opened."""
        left = self.ticks
        for block in _row_blocks(self.path, _Walk(self.path), []):
            yield block[:left]
            left -= len(block[:left])
            if not left:
                return


def stream_recording(path: Path) -> StreamedRecording:
    """Open a recording for reading chunk by chunk (StreamedRecording); a damaged one is a
    RecordingError here, as with read_recording."""
    walk = _Walk(path)
    last_status: list[bytes | np.ndarray] = []
    ticks, last_row = 0, None
    for block in _row_blocks(path, walk, last_status):
        ticks, last_row = ticks + len(block), block[-1]
    layout, _ = _header(path, walk.metadata)
    t_last = math.nan if last_row is None else float(last_row[layout["t"]][0])
    try:
        status = _status(last_status[0]) if last_status else None
    except Exception as exc:
        raise _damaged(path, exc) from None
    complete = walk.complete and status is not None
    return StreamedRecording(Path(path), layout, walk.metadata, walk.attachments, status, complete, ticks, t_last)


__all__ = ["CONTROLLER_TOPIC", "Recording", "RecordingError", "StreamedRecording", "read_recording", "stream_recording"]
