"""run_recorded's outputs (experiment/runner.py): an output that cannot start leaves none
of the others behind (its ExitStack closes and removes what had started)."""

from __future__ import annotations

import socket

import pytest

from puma_contact.experiment.runner import run_recorded
from puma_contact.recording.outputs import OutputError
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import SettingsError, resolve

SETTINGS = {"duration": 0.1, "controller": "pd"}


def test_a_taken_foxglove_port_leaves_no_recording_behind(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        targets = RerunTargets(save=str(tmp_path / "a.rrd"), foxglove_port=port)
        with pytest.raises(SettingsError, match=f"--foxglove-serve {port}: cannot serve"):
            run_recorded(resolve(overrides=SETTINGS), tmp_path / "a.mcap", rerun=targets)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_taken_rrd_leaves_no_recording_behind_and_the_file_as_it_was(tmp_path):
    (tmp_path / "a.rrd").write_bytes(b"someone else's")
    with pytest.raises(OutputError, match="--rerun-save"):
        run_recorded(resolve(overrides=SETTINGS), tmp_path / "a.mcap", rerun=RerunTargets(save=str(tmp_path / "a.rrd")))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd"]
    assert (tmp_path / "a.rrd").read_bytes() == b"someone else's"
