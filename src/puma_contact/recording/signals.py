"""The per-tick record: named column groups of one float64 row per control tick, and the
topics that carry them.

The same layout feeds the recorder (one MCAP channel per topic), the live Foxglove stream
(the same topics), the metrics and the in-memory result, so every number is computed from
what is recorded.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numpy as np

# (group, size), in column order. Units: s, rad, rad/s, N m, N, m.
BASE_GROUPS: tuple[tuple[str, int], ...] = (
    ("t", 1),
    ("q", 3),
    ("qd", 3),  # measured joints (encoder includes the slip)
    ("q_d", 3),
    ("qd_d", 3),
    ("qdd_d", 3),  # desired joints
    ("tau_cmd", 3),
    ("tau", 3),  # commanded and applied (saturated) torque
    ("force", 1),
    ("force_model", 1),
    ("force_d", 1),
    ("deflection", 1),
    ("tcp", 3),
    ("tcp_d", 3),
    ("d", 3),
    ("tau_d", 3),
    ("friction", 3),  # plant ground truth, never seen by controllers
    ("at_limit", 1),  # joints at a range stop (plant truth)
)

# Where each group of a row starts, then where the controller's internals start: a named
# tuple of ints (made by `columns`), so that compiled code can take it.
Columns: Any = namedtuple(  # type: ignore[misc]  # its fields are computed
    "Columns", [name for name, _ in BASE_GROUPS] + ["internals"]
)

# MCAP topics and the groups each carries ("/controller/<name>" gets the controller's internals).
TOPICS: dict[str, tuple[str, ...]] = {
    "/joint_states": ("q", "qd", "tau_cmd", "tau"),
    "/desired": ("q_d", "qd_d", "qdd_d"),
    "/force": ("force", "force_model", "force_d", "deflection"),
    "/tcp": ("tcp", "tcp_d"),
    "/plant/truth": ("d", "tau_d", "friction", "at_limit"),
}


CONTROLLER_TOPIC = "/controller/{name}"  # one topic per controller: its internals differ
STATUS_TOPIC = "/run/status"
# Metadata a recorder writes when it finishes a file after a failed write: {"at": the offset
# where the first unflushed chunk began}. A chunk from there on may be partly written (a cut);
# one before it that does not decompress is damage.
CUT_METADATA = "cut"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
STATUS_SCHEMA = {  # of the /run/status message: interfaces.RunStatus as JSON
    "type": "object",
    "properties": {
        "status": {"type": "string"},
        "reason": {"type": "string"},
        "sim_time": {"type": "number"},
        "ticks": {"type": "integer"},
        "traceback": {"type": "string"},  # of a Python controller that raised, if one did
    },
}


class Layout:
    """Column slices of the groups of one record row."""

    def __init__(self, groups: tuple[tuple[str, int], ...]) -> None:
        self.groups = tuple(groups)
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in self.groups:
            self.slices[name] = slice(start, start + size)
            start += size
        self.width = start

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def sizes(self) -> dict[str, int]:
        return dict(self.groups)

    def split(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Rows -> {group: (n, size) array}; size-1 groups become (n,)."""
        out = {}
        for name, size in self.groups:
            col = rows[:, self.slices[name]]
            out[name] = col[:, 0] if size == 1 else col
        return out


def columns(layout: Layout) -> Any:
    """The `Columns` of a layout whose base groups are BASE_GROUPS (the internals follow)."""
    base = Layout(BASE_GROUPS)
    assert layout.groups[: len(base.groups)] == base.groups
    return Columns._make([*(layout[name].start for name, _ in base.groups), base.width])


def topic_groups(layout: Layout, controller: str, controller_groups: tuple[tuple[str, int], ...]) -> dict[str, tuple]:
    """Topic -> ((group, size), ...) for every recorded topic of this layout."""
    sizes = layout.sizes()
    topics = {topic: tuple((g, sizes[g]) for g in groups) for topic, groups in TOPICS.items()}
    topics[CONTROLLER_TOPIC.format(name=controller)] = tuple(controller_groups)
    return topics


def every_nth_tick(t: np.ndarray, period: float, n: int) -> np.ndarray:
    """Indices of the rows at times `t` whose tick number (t / period) is a multiple of n:
    the rows a view samples (every sink samples the same ticks, whatever its blocks)."""
    return np.flatnonzero(np.round(t / period).astype(np.int64) % n == 0)
