"""Protobuf schemas for the recorded signals, and a fixed-layout encoder built on numpy.

Each topic's message is `double t = 1` followed by one field per signal group: `double`
for a scalar, packed `repeated double` for a vector. With field numbers below 16 and
vectors shorter than 16 every message of a topic has the same bytes layout, so a block of
rows is encoded at once through a numpy structured dtype; any protobuf decoder reads it.
"""

from __future__ import annotations

import numpy as np
from google.protobuf import descriptor_pb2

PACKAGE = "puma_contact"
_WIRE_FIXED64 = 1
_WIRE_LENGTH = 2


def message_name(topic: str) -> str:
    """'/plant/truth' -> 'PlantTruth'."""
    return "".join(part.capitalize() for part in topic.strip("/").replace("_", "/").split("/"))


def file_descriptor_set(name: str, fields: tuple[tuple[str, int], ...]) -> bytes:
    """Serialized FileDescriptorSet of one message: t, then the fields in order."""
    f = descriptor_pb2.FieldDescriptorProto
    proto = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE}/{name}.proto", package=PACKAGE, syntax="proto3")
    msg = proto.message_type.add(name=name)
    msg.field.add(name="t", number=1, type=f.TYPE_DOUBLE, label=f.LABEL_OPTIONAL)
    for number, (field, size) in enumerate(fields, start=2):
        label = f.LABEL_OPTIONAL if size == 1 else f.LABEL_REPEATED
        msg.field.add(name=field, number=number, type=f.TYPE_DOUBLE, label=label)
    return descriptor_pb2.FileDescriptorSet(file=[proto]).SerializeToString()


def record_dtype(fields: tuple[tuple[str, int], ...]) -> np.dtype:
    """The packed byte layout of one message."""
    if len(fields) + 1 >= 16 or any(size >= 16 for _, size in fields):
        raise ValueError("fixed-layout encoding needs < 15 fields of < 16 values each")
    layout: list[tuple] = [("tag_t", "u1"), ("t", "<f8")]
    for name, size in fields:
        layout.append((f"tag_{name}", "u1"))
        if size == 1:
            layout.append((name, "<f8"))
        else:
            layout.append((f"len_{name}", "u1"))
            layout.append((name, "<f8", (size,)))
    return np.dtype(layout)


class FixedEncoder:
    """Encodes blocks of (t, fields...) into one protobuf message per row."""

    def __init__(self, fields: tuple[tuple[str, int], ...]) -> None:
        self.fields = fields
        self.dtype = record_dtype(fields)
        self._template = np.zeros(1, dtype=self.dtype)
        self._template["tag_t"] = (1 << 3) | _WIRE_FIXED64
        for number, (name, size) in enumerate(fields, start=2):
            if size == 1:
                self._template[f"tag_{name}"] = (number << 3) | _WIRE_FIXED64
            else:
                self._template[f"tag_{name}"] = (number << 3) | _WIRE_LENGTH
                self._template[f"len_{name}"] = 8 * size

    @property
    def template(self) -> np.ndarray:
        """One message with its constant bytes (tags, lengths) set, as a 1-element array."""
        return self._template

    def fill(self, block: np.ndarray, t: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Writes the values of a block of rows into `block`, copies of `template` (a
        structured array or a field view of one, as the MCAP writer's records are)."""
        block["t"] = t
        for name, _ in self.fields:
            block[name] = values[name]

    def encode_block(self, t: np.ndarray, values: dict[str, np.ndarray]) -> np.ndarray:
        """The messages of a block of rows as one structured array (a message per element)."""
        block = np.repeat(self._template, len(t))
        self.fill(block, t, values)
        return block

    def encode(self, t: np.ndarray, values: dict[str, np.ndarray]) -> list[bytes]:
        """One serialized message per row."""
        raw = self.encode_block(t, values).tobytes()
        size = self.dtype.itemsize
        return [raw[i : i + size] for i in range(0, len(raw), size)]

    def decode(self, messages: list[bytes]) -> np.ndarray:
        """Inverse of encode for messages of this exact layout."""
        return np.frombuffer(b"".join(messages), dtype=self.dtype)
