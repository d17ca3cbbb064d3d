"""The real command line in a subprocess, and its recording read back with independent tools:
the `mcap` package's reader and the protobuf runtime built from the schemas in the file."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import cli
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from puma_contact.recording.readback import read_recording
from puma_contact.robot.nominal import NominalModel
from puma_contact.robot.resources import assets_dir
from puma_contact.settings import flatten, resolve
from puma_contact.tasks.tasks import make_task

PROTOBUF_TOPICS = ("/joint_states", "/desired", "/force", "/tcp", "/plant/truth", "/controller/pd")
TOPICS = PROTOBUF_TOPICS + ("/run/status", "/tf", "/scene")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cli_run")


@pytest.fixture(scope="module")
def first_run(run_dir):
    proc = cli("run", "--controller", "pd", "--duration", "0.5", "--out", "X.mcap", cwd=run_dir)
    return proc, run_dir / "X.mcap"


@pytest.fixture(scope="module")
def decoded(first_run):
    """Every message of X.mcap, protobuf channels decoded with classes built from the file."""
    _, path = first_run
    out: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
        classes = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf"
                if schema.id not in classes:
                    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                    pool = descriptor_pool.DescriptorPool()
                    for fd in fds.file:
                        pool.Add(fd)
                    desc = pool.FindMessageTypeByName(schema.name)
                    classes[schema.id] = message_factory.GetMessageClass(desc)
                value = classes[schema.id].FromString(message.data)
            else:
                assert channel.message_encoding == "json"
                value = json.loads(message.data)
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, value))
    return {"messages": out, "summary": summary, "metadata": metadata, "attachments": attachments}


# --------------------------------------------------------------------------- a good run


def test_run_exits_0_and_prints_a_summary(first_run):
    proc, path = first_run
    assert proc.returncode == 0, proc.stderr
    assert path.is_file() and path.stat().st_size > 10_000
    out = proc.stdout
    assert "controller pd" in out
    assert "status: completed" in out
    assert "simulated 0.500 s" in out
    assert "I_RSE" in out and "saturation" in out
    assert "recording: X.mcap" in out


def test_recording_has_all_topics(decoded):
    messages = decoded["messages"]
    assert set(messages) == set(TOPICS)
    channels = {c.topic: c for c in decoded["summary"].channels.values()}
    assert set(channels) == set(TOPICS)
    for topic in PROTOBUF_TOPICS + ("/tf", "/scene"):
        assert channels[topic].message_encoding == "protobuf"
    assert channels["/run/status"].message_encoding == "json"
    # Link poses at the viewing rate (100 Hz), the geometry once.
    assert len(messages["/tf"]) == 50
    assert len(messages["/scene"]) == 1


@pytest.mark.parametrize("topic", PROTOBUF_TOPICS)
def test_protobuf_channels_have_500_messages_at_1_kHz(decoded, topic):
    msgs = decoded["messages"][topic]
    assert len(msgs) == 500
    log_times = [m[0] for m in msgs]
    assert log_times == [k * 1_000_000 for k in range(500)]
    assert [m[1] for m in msgs] == log_times
    np.testing.assert_allclose([m[2].t for m in msgs], np.arange(500) * 1e-3, atol=1e-12)
    stats = decoded["summary"].statistics
    channel_id = next(c.id for c in decoded["summary"].channels.values() if c.topic == topic)
    assert stats.channel_message_counts[channel_id] == 500


@pytest.mark.parametrize("topic", PROTOBUF_TOPICS)
def test_decoded_values_equal_readback(decoded, first_run, topic):
    _, path = first_run
    rec = read_recording(path)
    arrays = rec.arrays()
    msgs = [m[2] for m in decoded["messages"][topic]]
    fields = [f.name for f in msgs[0].DESCRIPTOR.fields]
    assert fields[0] == "t" and len(fields) >= 2
    for name in fields:
        got = np.array([np.array(getattr(m, name), dtype=float) for m in msgs])
        want = arrays[name]
        assert got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)


def test_decoded_joint_states_are_physical(decoded):
    msgs = [m[2] for m in decoded["messages"]["/joint_states"]]
    tau = np.array([list(m.tau) for m in msgs])
    tau_cmd = np.array([list(m.tau_cmd) for m in msgs])
    limit = np.array([50.0, 50.0, 30.0])
    assert tau.shape == (500, 3)
    np.testing.assert_array_equal(tau, np.clip(tau_cmd, -limit, limit))
    q = np.array([list(m.q) for m in msgs])
    q0 = make_task(resolve(overrides={"controller": "pd"})).initial_q()
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    force = np.array([value.force for _, _, value in decoded["messages"]["/force"]])
    assert (force >= 0).all() and force.max() > 0


def test_metadata_has_the_resolved_settings(decoded):
    stored = {k: json.loads(v) for k, v in decoded["metadata"]["settings"].items()}
    want = flatten(resolve(overrides={"controller": "pd", "duration": 0.5}))
    assert stored == want
    assert stored["controller"] == "pd"
    assert stored["duration"] == 0.5
    assert stored["scenario"] == 1
    assert "versions" in decoded["metadata"] and "mujoco" in decoded["metadata"]["versions"]


def test_mjcf_is_attached(decoded):
    att = decoded["attachments"]
    for name in ("scene.xml", "puma560.xml"):
        assert att[name] == (assets_dir() / name).read_bytes()


def test_final_status_is_completed(decoded):
    status = decoded["messages"]["/run/status"]
    assert len(status) == 1
    log_time, _, value = status[-1]
    assert value["status"] == "completed"
    assert value["ticks"] == 500
    assert value["sim_time"] == pytest.approx(0.5)
    assert log_time >= 499 * 1_000_000


# --------------------------------------------------------------------------- overwrite


def test_existing_output_needs_force(first_run, run_dir):
    proc, path = first_run
    assert proc.returncode == 0
    before = path.read_bytes()
    again = cli("run", "--controller", "pd", "--duration", "0.2", "--out", "X.mcap", cwd=run_dir)
    assert again.returncode == 2
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1, again.stderr
    assert "X.mcap" in lines[0] and "--force" in lines[0]
    assert again.stdout == ""
    assert path.read_bytes() == before  # untouched
    forced = cli("run", "--controller", "pd", "--duration", "0.2", "--out", "X.mcap", "--force", cwd=run_dir)
    assert forced.returncode == 0, forced.stderr
    rec = read_recording(path)
    assert rec.status["status"] == "completed"
    assert len(rec.rows) == 200  # the new, shorter run replaced the old one


# --------------------------------------------------------------------------- bad values

BAD = [
    (["--scenario", "7"], "scenario"),
    (["--duration", "-1"], "duration"),
    (["--set", "nosuch=1"], "nosuch"),
    (["--set", "wall.k_e=abc"], "wall.k_e"),
    (["--dt", "0.002"], "dt"),
    (["--controller", "foo"], "controller"),
]


@pytest.mark.parametrize("args, setting", BAD, ids=[a[-1] for a, _ in BAD])
def test_bad_values_exit_2_with_one_line(tmp_path, args, setting):
    base = [] if "--controller" in args else ["--controller", "pd"]
    base += [] if "--duration" in args else ["--duration", "0.2"]
    proc = cli("run", *base, *args, cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.search(rf"(?<![\w.]){re.escape(setting)}(?![\w])", lines[0]), lines[0]
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.rglob("*.mcap")) == []


@pytest.mark.parametrize("args, setting", BAD, ids=[a[-1] for a, _ in BAD])
def test_bad_values_with_out_write_nothing(tmp_path, args, setting):
    base = [] if "--controller" in args else ["--controller", "pd"]
    proc = cli("run", *base, *args, "--out", "bad.mcap", cwd=tmp_path)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.mcap").exists()
    assert list(tmp_path.rglob("*.mcap")) == []


# --------------------------------------------------------------------------- default output


def test_default_output_is_a_new_file_under_recordings(tmp_path):
    first = cli("run", "--controller", "pd", "--duration", "0.2", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    files = sorted((tmp_path / "recordings").glob("*.mcap"))
    assert len(files) == 1
    assert list(tmp_path.rglob("*.mcap")) == files
    assert f"recording: {Path('recordings') / files[0].name}" in first.stdout
    second = cli("run", "--controller", "pd", "--duration", "0.2", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    files2 = sorted((tmp_path / "recordings").glob("*.mcap"))
    assert len(files2) == 2
    assert files[0] in files2
    new = next(f for f in files2 if f != files[0])
    assert new.name.startswith("s1_pd_")
    for f in files2:
        rec = read_recording(f)
        assert rec.status["status"] == "completed" and len(rec.rows) == 200
    # Both runs had the same settings: same rows, two files.
    np.testing.assert_array_equal(read_recording(files2[0]).rows, read_recording(files2[1]).rows)


# --------------------------------------------------------------------------- info


def test_info_prints_masses_and_inertia(tmp_path):
    proc = cli("info", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for body, mass in (
        ("link2", "17.4"),
        ("link3", "4.8"),
        ("link4", "0.82"),
        ("link5", "0.34"),
        ("link6", "0.09"),
        ("plate", "0.2"),
    ):
        assert re.search(rf"body {body}\s+mass {re.escape(mass)} kg", out), body
    assert "M(q0)" in out
    # Parse the 3x3 matrix printed after "M(q0)" and compare with the nominal model.
    after = out.split("M(q0)", 1)[1].splitlines()[1:4]
    printed = np.array([[float(x) for x in re.findall(r"-?\d+\.\d*(?:e[-+]\d+)?", line)] for line in after])
    assert printed.shape == (3, 3)
    nominal = NominalModel()
    nominal.update(make_task(resolve()).initial_q(), np.zeros(3))
    np.testing.assert_allclose(printed, nominal.M, atol=1e-4)
    assert list(tmp_path.rglob("*.mcap")) == []


def test_info_follows_settings(tmp_path):
    proc = cli("info", "--set", "wall.k_e=300", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "k_e = 300.0 N/m" in proc.stdout
    bad = cli("info", "--set", "wall.k_e=-3", cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "wall.k_e" in bad.stderr
