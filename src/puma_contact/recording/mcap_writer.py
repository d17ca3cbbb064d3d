"""An MCAP writer that writes a block of control ticks as one chunk, built with numpy.

The `mcap` package's Writer costs about 3 us per message; at six 1 kHz topics that alone is
five times the physics. Here every fixed-layout message of a block (one per topic and tick)
is laid out at once through a numpy structured dtype: the records of a tick follow each
other, ticks follow each other, and the message index of each channel is computed, not
collected. Variable messages (transforms, the scene, the status) go into the same chunk as
ordinary records. The rest of the file (header, schemas, channels, metadata, attachments,
summary with chunk/attachment/metadata indexes and statistics, footer) is written with the
`mcap` package's own record classes, so the official reader, Foxglove and
`rerun mcap convert` read the files as before.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Sequence
from typing import BinaryIO, Protocol

import lz4.frame
import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MCAP0_MAGIC = struct.pack("<8B", 137, 77, 67, 65, 80, 48, 13, 10)
_HEADER = [
    ("op", "u1"),
    ("length", "<u8"),
    ("channel", "<u2"),
    ("sequence", "<u4"),
    ("log_time", "<u8"),
    ("publish_time", "<u8"),
]
_HEADER_SIZE = 31  # opcode, record length, channel id, sequence, log and publish time
_MESSAGE = struct.Struct("<BQHIQQ")  # the same header, for one message
_INDEX_HEADER = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("records_length", "<u4")])


class FixedLayout(Protocol):
    """A fixed-size message layout (protobuf_schema.FixedEncoder): a template message and
    how to fill copies of it with a block's values."""

    @property
    def template(self) -> np.ndarray: ...

    def fill(self, block: np.ndarray, t: np.ndarray, values: dict[str, np.ndarray]) -> None: ...


def _compress(data: bytes, compression: str) -> bytes:
    if compression == "lz4":
        # LZ4F's "fast acceleration" 1: on a block of recorded ticks 0.84 ms against the
        # default level's 1.13, and 2 % smaller (issue 24); any LZ4 frame reader reads it.
        return lz4.frame.compress(data, compression_level=-1)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=1).compress(data)
    return data


class McapWriter:
    """Writes MCAP to a binary stream; `add_fixed_messages` takes whole blocks of ticks."""

    def __init__(self, stream: BinaryIO, compression: str = "lz4") -> None:
        self._stream = stream
        self._compression = compression
        self._builder = RecordBuilder()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._start_time: int | None = None
        self._end_time = 0
        self._pending: list[tuple[int, int, bytes]] = []  # variable messages of the open chunk
        self._fixed: list[tuple[np.ndarray, list[int]]] = []
        self._templates: dict[tuple[int, ...], np.ndarray] = {}  # per set of channels

    # ---------------------------------------------------------------- outside chunks

    def _write(self) -> None:
        self._stream.write(self._builder.end())

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._builder)
        self._write()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        schema.write(self._builder)
        self._write()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={}
        )
        self._channels.append(channel)
        channel.write(self._builder)
        self._write()
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        Metadata(name=name, metadata=data).write(self._builder)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._builder.count, name=name))
        self._write()

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        offset = self._stream.tell()
        Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data).write(
            self._builder
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=self._builder.count,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._write()

    # ---------------------------------------------------------------- messages

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        """A message of any size, into the open chunk."""
        self._pending.append((channel_id, log_time, data))
        del publish_time  # always the log time here

    def add_fixed_messages(
        self,
        stamps: np.ndarray,
        channels: list[int],
        encoders: Sequence[FixedLayout],
        t: np.ndarray,
        values: dict[str, np.ndarray],
    ) -> None:
        """One message per channel and tick: encoders[i] fills channel i's n payloads (one
        fixed size each) from t and values, straight into the chunk's records (no copy of
        the messages); stamps are the n log times (ns)."""
        template = self._record_template(tuple(channels), encoders)
        records = np.repeat(template, len(stamps))
        for i, encoder in enumerate(encoders):
            r = records[f"m{i}"]
            r["log_time"] = stamps
            r["publish_time"] = stamps
            encoder.fill(r["data"], t, values)
        self._fixed.append((records, channels))

    def _record_template(self, channels: tuple[int, ...], encoders: Sequence[FixedLayout]) -> np.ndarray:
        """The records of one tick, one message per channel, with every constant byte set."""
        if channels not in self._templates:
            fields = [(f"m{i}", np.dtype(_HEADER + [("data", e.template.dtype)])) for i, e in enumerate(encoders)]
            template = np.zeros(1, dtype=np.dtype(fields))
            for i, (channel, encoder) in enumerate(zip(channels, encoders, strict=True)):
                r = template[f"m{i}"]
                r["op"] = int(Opcode.MESSAGE)
                r["length"] = _HEADER_SIZE - 9 + encoder.template.dtype.itemsize
                r["channel"] = channel
                r["data"] = encoder.template
            self._templates[channels] = template
        return self._templates[channels]

    def _messages_bytes(self) -> tuple[bytes, dict[int, list[np.ndarray]]]:
        """The open chunk's records, and per channel the (log time, offset) pairs."""
        parts: list[bytes] = []
        index: dict[int, list[np.ndarray]] = defaultdict(list)
        offset = 0
        for records, channels in self._fixed:
            size = records.dtype.itemsize
            starts = offset + size * np.arange(len(records), dtype=np.uint64)
            for i, channel in enumerate(channels):
                field_offset = records.dtype.fields[f"m{i}"][1]  # type: ignore[index]  # a structured dtype
                index[channel].append(np.column_stack([records[f"m{i}"]["log_time"], starts + field_offset]))
                self._counts[channel] += len(records)
            parts.append(records.tobytes())
            offset += len(parts[-1])
        # The other messages one by one, packed here: mcap's Message.write costs about 12 us each.
        for channel, log_time, data in self._pending:
            index[channel].append(np.array([[log_time, offset]], dtype=np.uint64))
            self._counts[channel] += 1
            parts.append(_MESSAGE.pack(Opcode.MESSAGE, _HEADER_SIZE - 9 + len(data), channel, 0, log_time, log_time))
            parts.append(data)
            offset += _HEADER_SIZE + len(data)
        return b"".join(parts), index

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and flush the stream."""
        if self._fixed or self._pending:
            self._write_chunk()
        self._stream.flush()

    def _write_chunk(self) -> None:
        data, index = self._messages_bytes()
        times = np.concatenate([np.concatenate(pairs)[:, 0] for pairs in index.values()])
        start, end = int(times.min()), int(times.max())
        self._start_time = start if self._start_time is None else min(self._start_time, start)
        self._end_time = max(self._end_time, end)
        compressed = _compress(data, self._compression)
        chunk_offset = self._stream.tell()
        Chunk(
            compression=self._compression,
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        ).write(self._builder)
        chunk_length = self._builder.count
        self._write()
        index_start = self._stream.tell()
        offsets, parts, position = {}, [], index_start
        for channel, pairs in index.items():
            entries = np.concatenate(pairs)
            entries = entries[np.argsort(entries[:, 0], kind="stable")].astype("<u8")
            header = np.zeros(1, dtype=_INDEX_HEADER)
            header["op"] = int(Opcode.MESSAGE_INDEX)
            header["length"] = 2 + 4 + entries.nbytes
            header["channel"] = channel
            header["records_length"] = entries.nbytes
            offsets[channel] = position
            parts.append(header.tobytes() + entries.tobytes())
            position += len(parts[-1])
        self._stream.write(b"".join(parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=position - index_start,
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._fixed, self._pending = [], []

    # ---------------------------------------------------------------- the end

    def finish(self) -> None:
        """Close the open chunk, write the summary and the footer."""
        if self._fixed or self._pending:
            self._write_chunk()
        DataEnd(0).write(self._builder)
        self._write()
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets = []

        def group(opcode: Opcode, records: list) -> None:
            begin = summary.count
            for record in records:
                record.write(summary)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode, group_start=summary_start + begin, group_length=summary.count - begin
                )
            )

        statistics = Statistics(
            message_count=sum(self._counts.values()),
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time or 0,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._counts),
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), zlib.crc32(data))
        self._stream.write(data)
        Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc).write(self._builder)
        self._write()
        self._stream.write(MCAP0_MAGIC)
