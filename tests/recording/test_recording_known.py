"""Recording and readback with known answers: every /tf frame against forward kinematics of the
recorded (q, deflection); a file cut inside its summary, garbled after its status or finished
without a status reads as incomplete; rows are the first ticks present on every topic."""

from __future__ import annotations

import json
from collections import Counter

import mujoco
import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap_files import records, rewrite

from puma_contact.experiment.runner import run_recorded
from puma_contact.recording.readback import read_recording
from puma_contact.recording.recorder import STATUS_TOPIC
from puma_contact.settings import resolve

FRAMES = ["link1", "link2", "link3", "link4", "link5", "link6", "plate", "tcp"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    # Slip on (d_scale 1) so every joint moves; the plate is pressed from the start.
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    settings = resolve(overrides={"controller": "pd", "duration": 0.3})
    result = run_recorded(settings, path)
    assert result.status == "completed"
    return path, settings


def _tf_messages(path):
    with path.open("rb") as f:
        reader = make_reader(f)
        return [(m.log_time, FrameTransforms.FromString(m.data)) for _, _, m in reader.iter_messages(topics=["/tf"])]


def _joint_rows(path):
    """t (ns) -> (q, deflection), decoded from /joint_states and /force by the readback."""
    rec = read_recording(path)
    a = rec.arrays()
    return {round(float(t) * 1e9): (q, dfl) for t, q, dfl in zip(a["t"], a["q"], a["deflection"], strict=True)}, rec


def test_every_tf_frame_is_forward_kinematics_of_q_and_deflection(recording):
    path, settings = recording
    rows, rec = _joint_rows(path)
    files = rec.attachments_text()
    model = mujoco.MjModel.from_xml_string(files["scene.xml"], {"puma560.xml": files["puma560.xml"].encode()})
    model.body_pos[model.body("plate").id, 2] = settings["wall"]["x_e"]
    data = mujoco.MjData(model)
    plate_qpos = model.joint("plate_z").qposadr[0]
    messages = _tf_messages(path)
    assert len(messages) == 30  # 0.3 s at recording.view_rate 100 Hz
    deflections = []
    for stamp, msg in messages:
        q, deflection = rows[stamp]
        deflections.append(deflection)
        data.qpos[:3] = q
        data.qpos[plate_qpos] = deflection
        mujoco.mj_kinematics(model, data)
        assert [tf.child_frame_id for tf in msg.transforms] == FRAMES
        for tf in msg.transforms:
            assert tf.parent_frame_id == "world"
            assert tf.timestamp.seconds * 10**9 + tf.timestamp.nanos == stamp
            got_p = np.array([tf.translation.x, tf.translation.y, tf.translation.z])
            got_q = np.array([tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z])
            if tf.child_frame_id == "tcp":
                want_p = data.site("tcp").xpos
                want_q = np.empty(4)
                mujoco.mju_mat2Quat(want_q, data.site("tcp").xmat)
            else:
                want_p, want_q = data.body(tf.child_frame_id).xpos, data.body(tf.child_frame_id).xquat
            np.testing.assert_allclose(got_p, want_p, atol=1e-12)
            assert min(np.abs(got_q - want_q).max(), np.abs(got_q + want_q).max()) < 1e-12
        plate = next(tf for tf in msg.transforms if tf.child_frame_id == "plate")
        # The plate's frame is its lower face: x_e plus the deflection straight up.
        assert (plate.translation.x, plate.translation.y) == (0.0, 0.0)
        assert plate.translation.z == pytest.approx(settings["wall"]["x_e"] + deflection, abs=1e-12)
    assert np.ptp(deflections) > 1e-4  # the plate moves, so a frozen plate frame would fail


def test_a_file_cut_inside_its_summary_reads_incomplete(recording, tmp_path):
    path, _ = recording
    data = path.read_bytes()
    with path.open("rb") as f:
        summary_start = make_reader(f).get_summary()  # the reader seeks the footer for it
    assert summary_start is not None
    full = read_recording(path)
    assert full.complete
    # The summary section starts after the last data record, which holds /run/status.
    footer_offset = len(data) - 8 - 29  # magic (8) and the footer record (1 + 8 + 20)
    summary_offset = int.from_bytes(data[footer_offset + 9 : footer_offset + 17], "little")
    assert 0 < summary_offset < footer_offset
    for cut_at in (summary_offset + 5, (summary_offset + footer_offset) // 2, len(data) - 3):
        cut = tmp_path / f"cut{cut_at}.mcap"
        cut.write_bytes(data[:cut_at])
        rec = read_recording(cut)
        assert rec.complete is False, cut_at
        assert rec.status == full.status and json.dumps(rec.status)  # the status message is before the cut
        np.testing.assert_array_equal(rec.rows, full.rows)


def test_a_garbled_record_after_the_status_reads_incomplete(recording, tmp_path):
    """A whole record that cannot be parsed after /run/status (a summary channel whose topic
    is not UTF-8): incomplete, with the status and every row before it."""
    path, _ = recording
    full = read_recording(path)
    data = bytearray(path.read_bytes())
    after_data = list(records(bytes(data)))
    after_data = after_data[[op for op, _, _ in after_data].index(Opcode.DATA_END) :]
    body = next(start for op, start, _ in after_data if op == Opcode.CHANNEL)
    data[body + 8] = 0xFF  # the topic's first byte, after channel id (2), schema id (2), length (4)
    garbled = tmp_path / "garbled.mcap"
    garbled.write_bytes(bytes(data))
    rec = read_recording(garbled)
    assert rec.complete is False
    assert rec.status == full.status is not None
    np.testing.assert_array_equal(rec.rows, full.rows)


def test_a_finished_file_without_a_status_reads_incomplete(recording, tmp_path):
    """Footer and summary written, but no /run/status message: the run never said it ended."""
    path, _ = recording
    bare = tmp_path / "no_status.mcap"
    rewrite(path, bare, message=lambda topic, data: None if topic == STATUS_TOPIC else data)
    with bare.open("rb") as f:
        assert make_reader(f).get_summary() is not None  # finished: the footer points at a summary
    rec = read_recording(bare)
    assert rec.status is None
    assert rec.complete is False
    np.testing.assert_array_equal(rec.rows, read_recording(path).rows)


def test_rows_are_the_first_ticks_present_on_every_topic(recording, tmp_path):
    """Unequal counts per topic (as another tool, or a cut between topics, leaves them): as
    many rows as the smallest count, and they are the first ticks of every topic."""
    path, _ = recording
    full = read_recording(path)
    kept = {"/tcp": 250, "/force": 270}
    seen: Counter[str] = Counter()

    def first_only(topic: str, data: bytes) -> bytes | None:
        seen[topic] += 1
        return data if seen[topic] <= kept.get(topic, len(full.rows)) else None

    uneven = tmp_path / "uneven.mcap"
    rewrite(path, uneven, message=first_only)
    rec = read_recording(uneven)
    counts = {topic: len(messages) for topic, messages in rec.messages.items()}
    assert counts["/tcp"] == 250 and counts["/force"] == 270 and counts["/joint_states"] == len(full.rows) == 300
    assert rec.complete
    assert len(rec.rows) == 250
    np.testing.assert_array_equal(rec.rows, full.rows[:250])
