"""Recordings made or changed by hand for the readback tests: copied through the `mcap`
package's own reader and writer, or walked record by record."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

MAGIC_SIZE = 8
RECORD = struct.Struct("<BQ")  # opcode, record length (MCAP's record prefix)


def rewrite(src: Path, dst: Path, metadata=None, attachment=None, message=None) -> None:
    """Copy a recording record by record, passing metadata, attachments and messages through
    the given functions (each returns the new value; `message` returns None to drop one)."""
    with src.open("rb") as f:
        reader = make_reader(f)
        metas = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        atts = [(a.name, a.data) for a in reader.iter_attachments()]
        msgs = list(reader.iter_messages(log_time_order=False))
    with dst.open("wb") as f:
        w = Writer(f)
        w.start()
        schemas, channels = {}, {}
        for schema, channel, msg in msgs:
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, schemas[schema.id])
            data = message(channel.topic, msg.data) if message else msg.data
            if data is not None:
                w.add_message(channels[channel.id], msg.log_time, data, msg.publish_time)
        for name, values in metas:
            w.add_metadata(name, metadata(name, values) if metadata else values)
        for name, data in atts:
            w.add_attachment(0, 0, name, "application/xml", attachment(name, data) if attachment else data)
        w.finish()


def records(data: bytes) -> Iterator[tuple[int, int, int]]:
    """(opcode, offset of the body, body length) of every record of a whole MCAP file."""
    offset = MAGIC_SIZE
    while offset < len(data) - MAGIC_SIZE:
        opcode, length = RECORD.unpack_from(data, offset)
        yield opcode, offset + RECORD.size, length
        offset += RECORD.size + length


def chunk_data_span(data: bytes) -> tuple[int, int]:
    """(offset, length) of the first chunk's compressed records in an MCAP file."""
    at = MAGIC_SIZE
    while True:
        opcode, length = RECORD.unpack_from(data, at)
        body = at + RECORD.size
        if opcode == 0x06:  # CHUNK: start, end, uncompressed size, crc, compression, records
            (name_length,) = struct.unpack_from("<I", data, body + 28)
            records = body + 32 + name_length
            (size,) = struct.unpack_from("<Q", data, records)
            return records + 8, size
        at = body + length
