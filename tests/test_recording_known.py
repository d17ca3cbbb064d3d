"""Recording and readback with known answers: every /tf frame against forward kinematics of the
recorded (q, deflection), and a file cut inside its summary reads as incomplete."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.reader import make_reader

from puma_contact.experiment.runner import run_recorded
from puma_contact.recording.readback import read_recording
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
