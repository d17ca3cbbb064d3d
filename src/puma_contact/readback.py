"""Read a puma_contact MCAP recording back into rows, also when it was cut short."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import NonSeekingReader

from puma_contact.protobuf_schema import FixedEncoder
from puma_contact.recording import CONTROLLER_TOPIC, STATUS_TOPIC, topic_groups
from puma_contact.settings import SettingsError
from puma_contact.signals import Layout


@dataclass
class Recording:
    """A recording's rows (one per control tick), layout, metadata and final status."""

    layout: Layout
    rows: np.ndarray
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    status: dict | None
    complete: bool
    messages: dict[str, list[tuple[int, bytes]]] = field(repr=False, default_factory=dict)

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


def _read_records(path: Path, records: str, keep) -> bool:
    """Feed every record of one kind to `keep`; False if the file ended in a damaged record.

    A killed run leaves a file cut anywhere, and the mcap reader then raises whatever its
    parser meets (McapError, EOFError, struct.error, ...): everything before is kept.
    """
    with Path(path).open("rb") as f:
        reader = NonSeekingReader(f)
        items = {
            "metadata": reader.iter_metadata,
            "attachments": reader.iter_attachments,
            "messages": lambda: reader.iter_messages(log_time_order=False),
        }[records]()
        try:
            for item in items:
                keep(item)
        except Exception:
            return False
    return True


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


def _decode(topic: str, fields: tuple, messages: list[bytes]) -> np.ndarray:
    """Decode one topic's messages; every one must have the exact size and field tags."""
    encoder = FixedEncoder(fields)
    size = encoder.dtype.itemsize
    bad = next((k for k, m in enumerate(messages) if len(m) != size), None)
    if bad is not None:
        raise ValueError(f"message {bad} on {topic} has {len(messages[bad])} bytes, expected {size}")
    decoded = encoder.decode(messages)
    template = encoder.decode(
        encoder.encode(np.zeros(1), {name: np.zeros((1, n) if n > 1 else 1) for name, n in fields})
    )
    for name in encoder.dtype.names or ():
        if name.startswith(("tag_", "len_")) and (decoded[name] != template[name][0]).any():
            raise ValueError(f"garbled messages on {topic}")
    return decoded


def read_recording(path: Path) -> Recording:
    """Decode every channel; stop at the first damaged record of a truncated file."""
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    messages: dict[str, list[tuple[int, bytes]]] = {}
    complete = _read_records(path, "metadata", lambda m: metadata.__setitem__(m.name, dict(m.metadata)))
    complete &= _read_records(path, "attachments", lambda a: attachments.__setitem__(a.name, a.data))
    complete &= _read_records(
        path, "messages", lambda item: messages.setdefault(item[1].topic, []).append((item[2].log_time, item[2].data))
    )
    run = metadata.get("run")
    if run is None or "layout" not in run or "settings" not in metadata:
        raise RecordingError(f"{path}: not a puma_contact recording (no run metadata)")
    try:
        layout, topics = _layout(metadata)
        status = json.loads(messages[STATUS_TOPIC][-1][1]) if STATUS_TOPIC in messages else None
        if status is not None and not (isinstance(status, dict) and {"status", "reason", "sim_time"} <= set(status)):
            raise ValueError("the /run/status message is not a status")
        # Only ticks present on every topic make a row (a cut-short block may be partial).
        n = min((len(messages.get(topic, [])) for topic in topics), default=0)
        rows = np.empty((n, layout.width))
        if n:
            for topic, fields in topics.items():
                decoded = _decode(topic, fields, [data for _, data in messages[topic][:n]])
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
    return Recording(layout, rows, metadata, attachments, status, complete, messages)


__all__ = ["CONTROLLER_TOPIC", "Recording", "RecordingError", "read_recording"]
