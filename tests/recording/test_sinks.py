"""The sink contract (interfaces.Sink) of the three recorders and viewers, and the one
view-subsampling rule they share (recording.signals.every_nth_tick)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from puma_contact.recording.foxglove import FoxgloveServer
from puma_contact.recording.recorder import McapRecorder
from puma_contact.recording.rerun_log import RerunSink
from puma_contact.recording.signals import every_nth_tick


@pytest.mark.parametrize("cls", [McapRecorder, RerunSink, FoxgloveServer])
def test_every_sink_takes_blocks_and_closes_with_one_status(cls):
    assert list(inspect.signature(cls.__call__).parameters)[1:] == ["rows"]
    close = inspect.signature(cls.close)
    assert list(close.parameters) == ["self", "status"]
    assert close.parameters["status"].annotation == "RunStatus"
    assert close.return_annotation == "str | None"


def test_the_views_sample_the_same_ticks_however_the_blocks_fall():
    period, every = 0.001, 10
    t = np.arange(1, 3001) * period  # the ticks' times, as the loop records them (from t = period)
    whole = t[every_nth_tick(t, period, every)]
    parts = np.concatenate([b[every_nth_tick(b, period, every)] for b in np.array_split(t, 7)])
    np.testing.assert_array_equal(whole, parts)
    np.testing.assert_array_equal(np.round(whole / period), np.arange(10, 3001, 10))
