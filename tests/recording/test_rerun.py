"""Rerun and MCAP features, end to end with real files and processes: the CLI in a subprocess
(bad input refused before Rerun starts: in the test's process),
.rrd files read back with rerun's RrdReader, the real `rerun` binary as a headless gRPC server
(or as a client of `--rerun-serve`), `rerun mcap convert`, killed and truncated recordings."""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
from conftest import cli as cli_here
from mcap.reader import make_reader
from mcap.writer import Writer
from rerun_helpers import (
    RERUN_EXE,
    HeadlessServer,
    Rrd,
    cli,
    cli_args,
    communicate_or_dump,
    dumping_run,
    free_port,
    join_as_viewer,
    wait_for_port,
    wait_until_stable,
)

from puma_contact.recording.readback import read_recording
from puma_contact.recording.rerun_log import FORCE_SERIES, TORQUE_SERIES
from puma_contact.robot.resources import assets_dir

BODIES = ("link1", "link2", "link3", "link4", "link5", "link6", "plate")
MS = 1_000_000  # ns


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("rerun")


@pytest.fixture(scope="module", autouse=True)
def background(work):
    """Slow or independent runs started at once, in parallel with the rest of the module."""
    dead_port = free_port()  # nobody listens there
    procs = {
        "dead_connect": subprocess.Popen(
            cli_args(
                "run",
                "--controller",
                "pd",
                "--duration",
                "0.5",
                "--out",
                "dead.mcap",
                "--rerun-connect",
                f"rerun+http://127.0.0.1:{dead_port}/proxy",
            ),
            cwd=work,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        ),
        "two_blocks": subprocess.Popen(
            cli_args("run", "--controller", "pd", "--duration", "2", "--out", "T.mcap"),
            cwd=work,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        ),
    }
    results: dict[str, subprocess.CompletedProcess] = {}

    def result(name: str) -> subprocess.CompletedProcess:
        if name not in results:
            out, err = procs[name].communicate(timeout=60)
            results[name] = subprocess.CompletedProcess(procs[name].args, procs[name].returncode, out, err)
        return results[name]

    yield result
    for p in procs.values():
        if p.poll() is None:
            p.kill()
            p.communicate()


@pytest.fixture(scope="module")
def live(work):
    """`run --controller arhfpc --duration 1 --out X.mcap --rerun-save X.rrd`."""
    proc = cli("run", "--controller", "arhfpc", "--duration", "1", "--out", "X.mcap", "--rerun-save", "X.rrd", cwd=work)
    assert proc.returncode == 0, proc.stderr
    return work / "X.mcap", work / "X.rrd"


@pytest.fixture(scope="module")
def x_rec(live):
    return read_recording(live[0])


@pytest.fixture(scope="module")
def x_rrd(live):
    return Rrd(live[1])


def two_blocks_mcap(background, work) -> Path:
    proc = background("two_blocks")
    assert proc.returncode == 0, proc.stderr
    return work / "T.mcap"


def content(rrd: Rrd) -> dict:
    """entity -> component -> sorted [(sim_time ns or None for static, value)], every component
    except the wall-clock `log_time`-only bookkeeping; used to compare two .rrd files."""
    out: dict = {}
    for c in rrd.chunks:
        if c.entity_path == "/__properties":
            continue
        batch = c.to_record_batch()
        times = [None] * c.num_rows if c.is_static else batch.column("sim_time").cast(pa.int64()).to_pylist()
        for name in batch.schema.names:
            if ":" not in name:
                continue
            values = batch.column(name).to_pylist()
            out.setdefault(c.entity_path, {}).setdefault(name, []).extend(zip(times, values, strict=False))
    for comps in out.values():
        for rows in comps.values():
            rows.sort(key=lambda r: (-1 if r[0] is None else r[0], repr(r[1])))
    return out


def fk(q: np.ndarray, deflection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body positions and wxyz quaternions (n, 7, 3|4) from MuJoCo, straight from the package's MJCF."""
    m = mujoco.MjModel.from_xml_path(str(assets_dir() / "scene.xml"))
    d = mujoco.MjData(m)
    adr = [int(m.joint(f"joint{i}").qposadr[0]) for i in (1, 2, 3)]
    plate = int(m.joint("plate_z").qposadr[0])
    ids = [m.body(b).id for b in BODIES]
    pos, quat = np.empty((len(q), len(BODIES), 3)), np.empty((len(q), len(BODIES), 4))
    for k in range(len(q)):
        d.qpos[:] = 0
        d.qpos[adr] = q[k]
        d.qpos[plate] = deflection[k]
        mujoco.mj_kinematics(m, d)
        pos[k], quat[k] = d.xpos[ids], d.xquat[ids]
    return pos, quat


def one_line_error(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith("puma-contact: error:"), lines
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------- 1. a live .rrd


def test_live_rrd_has_one_puma_contact_recording_and_a_blueprint(x_rrd):
    assert len(x_rrd.recordings) == 1
    assert x_rrd.recordings[0].application_id == "puma_contact"
    assert len(x_rrd.blueprints) >= 1


def test_live_rrd_entities(x_rrd):
    rows = x_rrd.rows()
    for body in BODIES:
        assert rows[f"/world/{body}"][0] == 100, body  # Transform3D, temporal
    # geoms hang under their body, static
    for body in ("link1", "link2", "link3", "link5", "link6", "plate"):
        geoms = [e for e in rows if e.startswith(f"/world/{body}/")]
        assert geoms, body
        assert all(rows[g] == [0, 1] for g in geoms), {g: rows[g] for g in geoms}
    assert {"/world/link6/probe_shaft", "/world/link6/probe_tip", "/world/plate/plate"} <= set(rows)
    assert rows["/world/desired_path"] == [0, 1]
    assert "LineStrips3D:strips" in x_rrd.columns("/world/desired_path", static=True)
    for e in ("/world/tcp", "/world/tcp_d", "/world/contact_force"):
        assert rows[e][0] == 100, e
    assert "Arrows3D:vectors" in x_rrd.columns("/world/contact_force")
    torque_names = [n for n, _, _ in TORQUE_SERIES]
    for i in (1, 2, 3):
        series = [f"/signals/joint{i}/error", f"/signals/d/joint{i}/d", f"/signals/d/joint{i}/d_hat"]
        series += [f"/signals/joint{i}/torque/{n}" for n in torque_names]
        for e in series:
            assert rows[e] == [1000, 1], e
    for n, _, _ in FORCE_SERIES:
        assert rows[f"/signals/force/{n}"] == [1000, 1]
    assert rows["/signals/status"][0] == 1
    assert "TextLog:text" in x_rrd.columns("/signals/status")


def _name(x_rrd, entity: str):
    return x_rrd.static_values(entity)["SeriesLines:names"][0]


def test_live_rrd_series_shapes_and_names(x_rrd):
    """One scalar series per entity, each named."""
    for i in (1, 2, 3):
        assert x_rrd.scalars(f"/signals/joint{i}/error")[1].shape == (1000, 1)
        labels = [_name(x_rrd, f"/signals/joint{i}/torque/{n}") for n, _, _ in TORQUE_SERIES]
        assert labels == [[f"tau{i} commanded"], [f"tau{i} applied"], ["+limit"], ["-limit"]]
        for n, _, _ in TORQUE_SERIES:
            assert x_rrd.scalars(f"/signals/joint{i}/torque/{n}")[1].shape == (1000, 1)
        assert _name(x_rrd, f"/signals/d/joint{i}/d") == [f"d{i}"]
        assert _name(x_rrd, f"/signals/d/joint{i}/d_hat") == [f"d^{i}"]
    for n, _, _ in FORCE_SERIES:
        assert x_rrd.scalars(f"/signals/force/{n}")[1].shape == (1000, 1)


def test_live_rrd_joint_error_equals_mcap(x_rrd, x_rec):
    a = x_rec.arrays()
    assert len(a["t"]) == 1000
    for i in range(3):
        t, e = x_rrd.scalars(f"/signals/joint{i + 1}/error")
        np.testing.assert_array_equal(t, np.arange(1000, dtype=np.int64) * MS)
        np.testing.assert_allclose(e[:, 0], a["q"][:, i] - a["q_d"][:, i], rtol=0, atol=1e-12)


def test_live_rrd_force_torque_and_observer_equal_mcap(x_rrd, x_rec):
    a = x_rec.arrays()
    f = np.column_stack([x_rrd.scalars(f"/signals/force/{n}")[1][:, 0] for n, _, _ in FORCE_SERIES])
    np.testing.assert_allclose(f, np.column_stack([a["force"], a["force_model"], a["force_d"]]), rtol=0, atol=1e-12)
    limits = np.array(x_rec.settings["torque_limit"])
    for i in range(3):
        tq = np.column_stack([x_rrd.scalars(f"/signals/joint{i + 1}/torque/{n}")[1][:, 0] for n, _, _ in TORQUE_SERIES])
        np.testing.assert_allclose(tq[:, 0], a["tau_cmd"][:, i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tq[:, 1], a["tau"][:, i], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(tq[:, 2], limits[i])
        np.testing.assert_array_equal(tq[:, 3], -limits[i])
        dd = np.column_stack([x_rrd.scalars(f"/signals/d/joint{i + 1}/{n}")[1][:, 0] for n in ("d", "d_hat")])
        np.testing.assert_allclose(dd, np.column_stack([a["d"][:, i], a["d_hat"][:, i]]), rtol=0, atol=1e-12)


def test_live_rrd_link_transforms_match_mujoco_kinematics(x_rrd, x_rec):
    a = x_rec.arrays()
    view_rate = x_rec.settings["recording.view_rate"]
    every = round(1 / (view_rate * x_rec.settings["control_period"]))
    ticks = np.arange(0, 1000, every)
    assert len(ticks) == 1 * view_rate
    pos, quat = fk(a["q"][ticks], a["deflection"][ticks])
    for b, body in enumerate(BODIES):
        t, tr = x_rrd.array(f"/world/{body}", "Transform3D:translation")
        np.testing.assert_array_equal(t, ticks * MS)
        np.testing.assert_allclose(tr[:, 0], pos[:, b], rtol=0, atol=1e-6, err_msg=body)
        _, qx = x_rrd.array(f"/world/{body}", "Transform3D:quaternion")
        wxyz = np.concatenate([qx[:, 0, 3:], qx[:, 0, :3]], axis=1)
        sign = np.sign(np.sum(wxyz * quat[:, b], axis=1, keepdims=True))
        np.testing.assert_allclose(wxyz * sign, quat[:, b], rtol=0, atol=1e-6, err_msg=body)
    # the probe tip is the TCP: /world/tcp is the recorded TCP at the viewing ticks
    _, tcp = x_rrd.array("/world/tcp", "Points3D:positions")
    np.testing.assert_allclose(tcp[:, 0], a["tcp"][ticks], rtol=0, atol=1e-6)


def test_live_rrd_status_text(x_rrd):
    t, text = x_rrd.series("/signals/status", "TextLog:text")
    assert list(t) == [1000 * MS]
    assert text == [["run completed"]]


# --------------------------------------------------------------------------- 2. live streaming


def test_rerun_connect_streams_to_a_headless_server(work, x_rec):
    saved = work / "server_connect.rrd"
    with HeadlessServer(saved) as server:
        proc = cli("run", "--duration", "1", "--rerun-connect", server.url, "--out", "Y.mcap", cwd=work)
        assert proc.returncode == 0, proc.stderr[-2000:]
        wait_until_stable(saved)
    y = read_recording(work / "Y.mcap")
    assert y.complete and y.status["status"] == "completed"
    got = Rrd(saved)
    assert [r.application_id for r in got.recordings] == ["puma_contact"]
    t, e = got.scalars("/signals/joint1/error")
    a = y.arrays()
    np.testing.assert_array_equal(t, np.arange(1000, dtype=np.int64) * MS)
    np.testing.assert_allclose(e[:, 0], a["q"][:, 0] - a["q_d"][:, 0], rtol=0, atol=1e-12)
    # the same settings as X.mcap (arhfpc is the default): the run is deterministic
    np.testing.assert_array_equal(y.rows, x_rec.rows)


def test_rerun_serve_delivers_the_run_to_a_client(work):
    """`--rerun-serve P`: the real rerun binary joins as a client (`rerun URL --save`) while the
    run is going and gets the whole stream, history included."""
    port, client_port = free_port(), free_port()
    # 4 physics steps per tick so that the client has time to join
    run = dumping_run(
        "run", "--duration", "2", "--dt", "0.00025", "--out", "S.mcap", "--rerun-serve", str(port), cwd=work
    )
    client = None
    try:
        wait_for_port(port, run, timeout=120)  # the start (imports) took 20 s with both cores busy
        client = join_as_viewer(port, work / "S.rrd", client_port)
        out, err = communicate_or_dump(run, timeout=240)  # a bound for a stall, not the run's time (0.5 s)
        assert run.returncode == 0, err[-2000:]
        assert "status: completed" in out
        client.communicate(timeout=60)  # it stops when the stream disconnects
        assert client.returncode == 0
    finally:
        for p in (run, client):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()
    s = read_recording(work / "S.mcap")
    got = Rrd(work / "S.rrd")
    t, e = got.scalars("/signals/joint2/error")
    a = s.arrays()
    np.testing.assert_array_equal(t, np.arange(2000, dtype=np.int64) * MS)
    np.testing.assert_allclose(e[:, 0], a["q"][:, 1] - a["q_d"][:, 1], rtol=0, atol=1e-12)
    assert got.rows()["/world/link6"][0] == 200


def test_rerun_sim_time_is_the_tick_time_of_the_mcap(background, work):
    path = two_blocks_mcap(background, work)
    proc = cli("replay", str(path), "--save", "T.rrd", cwd=work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    log_times = np.array([t for t, _ in read_recording(path).messages["/joint_states"]], dtype=np.int64)
    np.testing.assert_array_equal(log_times, np.arange(2000, dtype=np.int64) * MS)  # holds
    t, _ = Rrd(work / "T.rrd").scalars("/signals/joint1/error")
    np.testing.assert_array_equal(t, log_times)


# --------------------------------------------------------------------------- 3. replay of an .mcap


def test_replay_mcap_gives_the_same_rerun_recording_as_the_live_run(work, live, x_rrd):
    proc = cli("replay", str(live[0]), "--save", "R.rrd", cwd=work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert re.fullmatch(r"replayed 1000 ticks \([\d.]+ s\), run completed\nwrote R\.rrd\n", proc.stdout), proc.stdout
    replayed = Rrd(work / "R.rrd")
    assert replayed.recordings[0].application_id == "puma_contact"
    assert replayed.recordings[0].recording_id == "X"
    assert replayed.blueprints
    live_c, replay_c = content(x_rrd), content(replayed)
    assert set(replay_c) == set(live_c)
    compared = 0
    for entity in live_c:
        if entity.startswith(("/signals", "/world")) and entity != "/signals/status":  # status: see below
            assert replay_c[entity] == live_c[entity], entity
            compared += 1
    assert compared >= 30
    assert replayed.series("/signals/status", "TextLog:text")[1] == [["run completed"]]


def test_replay_status_at_the_runs_end_time(work, live, x_rrd):
    proc = cli("replay", str(live[0]), "--save", "R_status.rrd", cwd=work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    t_live, _ = x_rrd.series("/signals/status", "TextLog:text")
    t_replay, _ = Rrd(work / "R_status.rrd").series("/signals/status", "TextLog:text")
    assert list(t_replay) == list(t_live) == [1000 * MS]
    assert "replayed 1000 ticks (1.000 s), run completed" in proc.stdout


def test_replay_refuses_to_overwrite_save(work, live):
    target = work / "exists.rrd"
    target.write_bytes(b"keep")
    one_line_error(cli("replay", str(live[0]), "--save", str(target), cwd=work))
    assert target.read_bytes() == b"keep"


# --------------------------------------------------------------------------- 4. a killed run


def test_killed_run_is_recovered_in_whole_blocks(work):
    """SIGKILL a long run once >= 3 blocks are on disk. The process is SIGSTOPped while its file
    is copied and read, so the copy is exactly what the kill leaves behind."""
    path, copy = work / "K.mcap", work / "K_copy.mcap"
    proc = subprocess.Popen(
        cli_args("run", "--controller", "pd", "--set", "d_scale=0", "--duration", "600", "--out", "K.mcap"),
        cwd=work,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    copied_rows = 0
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if not path.exists() or path.stat().st_size < 1_000_000:
                continue
            proc.send_signal(signal.SIGSTOP)
            shutil.copyfile(path, copy)
            try:
                copied_rows = len(read_recording(copy).rows)
            except Exception:  # caught mid-write (see the truncation tests): try again
                copied_rows = 0
            if copied_rows >= 3000:
                proc.send_signal(signal.SIGKILL)
                break
            proc.send_signal(signal.SIGCONT)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert copied_rows >= 3000

    k = read_recording(path)
    assert k.complete is False
    assert k.status is None
    n = len(k.rows)
    assert n >= copied_rows
    assert n % 1000 == 0  # block_ticks: every block is flushed whole
    assert np.isfinite(k.rows).all()
    np.testing.assert_allclose(k.rows[:, k.layout["t"]][:, 0], np.arange(n) * 1e-3, rtol=0, atol=1e-9)

    out = cli("replay", "K.mcap", "--save", "K.rrd", cwd=work)
    assert out.returncode == 0, out.stderr[-2000:]
    m = re.search(r"recovered (\d+) ticks \(([\d.]+) s simulated\) from a truncated recording", out.stdout)
    assert m, out.stdout
    assert int(m.group(1)) == n
    assert float(m.group(2)) == pytest.approx(n * 1e-3, abs=5e-4)  # the end of the last tick's period
    kr = Rrd(work / "K.rrd")
    t, e = kr.scalars("/signals/joint1/error")
    assert len(t) == n
    np.testing.assert_allclose(e[:, 0], k.arrays()["q"][:, 0] - k.arrays()["q_d"][:, 0], rtol=0, atol=1e-12)
    _, text = kr.series("/signals/status", "TextLog:text")
    assert text[-1][0].startswith("run truncated")


def test_truncated_recording_reads_only_whole_ticks(background, work):
    """Cut a complete 2-block recording inside and at the end of the chunk of its second block:
    every cut reads as truncated and gives a whole number of blocks of finite rows."""
    path = two_blocks_mcap(background, work)
    data = path.read_bytes()
    with path.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    cut = work / "cut.mcap"
    seen = []
    for ci in chunks:
        end = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
        if ci.message_end_time < 1_000_000_000 or ci.message_end_time >= 2_000_000_000:
            continue  # cuts inside block 1 are covered below; the last chunk has the status
        middle = (ci.chunk_start_offset + end) // 2  # a block is one chunk: cut inside it too
        for at in (middle, end):
            cut.write_bytes(data[:at])
            r = read_recording(cut)
            assert r.complete is False and r.status is None
            assert len(r.rows) % 1000 == 0 and np.isfinite(r.rows).all()
            seen.append(len(r.rows))
    assert seen == [1000, 2000]


def test_recording_cut_inside_a_message_index_is_still_read(background, work):
    path = two_blocks_mcap(background, work)
    data = path.read_bytes()
    with path.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    # a chunk of the second block, cut 20 bytes into the message index records that follow it
    ci = next(c for c in chunks if c.message_start_time >= 1_000_000_000 and c.message_index_length > 100)
    cut = work / "cut_index.mcap"
    cut.write_bytes(data[: ci.chunk_start_offset + ci.chunk_length + 20])
    r = read_recording(cut)  # raises struct.error
    assert r.complete is False and len(r.rows) >= 1000


def test_recording_killed_before_its_first_block(work):
    from puma_contact.experiment.loop import Experiment
    from puma_contact.experiment.runner import mjcf_files
    from puma_contact.interfaces import RunStatus
    from puma_contact.recording.recorder import McapRecorder
    from puma_contact.settings import recording_settings, resolve

    s = resolve(overrides={"duration": 1.0, "controller": "pd"})
    exp = Experiment(s)
    config = recording_settings(s)
    recorder = McapRecorder(work / "early_src.mcap", exp.layout, exp.controller.internal_groups, config, mjcf_files())
    # what a SIGKILL right after the recorder was opened leaves on disk
    shutil.copyfile(work / "early_src.mcap", work / "early.mcap")
    recorder.close(RunStatus("completed", "", 0.0, 0))
    proc = cli("replay", "early.mcap", "--save", "early.rrd", cwd=work)
    one_line_error(proc)
    assert "no complete control tick" in proc.stderr
    r = read_recording(work / "early.mcap")
    assert len(r.rows) == 0 and r.complete is False


# --------------------------------------------------------------------------- 5. rerun mcap convert


def test_rerun_mcap_convert_turns_tf_into_transforms(work, live, x_rec, x_rrd):
    out = work / "C.rrd"
    proc = subprocess.run(
        [RERUN_EXE, "mcap", "convert", str(live[0]), "-o", str(out), "-d", "foxglove", "-d", "protobuf"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    conv = Rrd(out)
    n_tf = len(x_rec.messages["/tf"])
    assert n_tf == 100
    frames = list(BODIES) + ["tcp"]  # the links, the plate and the TCP pose
    assert conv.rows()["/tf"][0] == n_tf * len(frames)
    _, child = conv.series("/tf", "Transform3D:child_frame", timeline="message_log_time")
    _, parent = conv.series("/tf", "Transform3D:parent_frame", timeline="message_log_time")
    assert {c[0] for c in child} == set(frames)
    assert {p[0] for p in parent} == {"world"}
    # the converted link2 frames are the live run's /world/link2 transforms
    _t, tr = conv.series("/tf", "Transform3D:translation", timeline="message_log_time")
    link2 = np.array([v[0] for v, c in zip(tr, child, strict=False) if c[0] == "link2"])
    _, live_tr = x_rrd.array("/world/link2", "Transform3D:translation")
    np.testing.assert_array_equal(link2, live_tr[:, 0])
    # the TCP frame's origin is the recorded TCP position at the viewing ticks (float32)
    tcp = np.array([v[0] for v, c in zip(tr, child, strict=False) if c[0] == "tcp"])
    np.testing.assert_allclose(tcp, x_rec.arrays()["tcp"][::10], rtol=0, atol=1e-6)


# --------------------------------------------------------------------------- 6. bad input

BAD = {
    "replay_missing": ["replay", "nosuch.mcap"],
    "replay_txt": ["replay", "X.txt"],
    "run_save_txt": ["run", "--duration", "0.5", "--out", "a.mcap", "--rerun-save", "out.txt"],
    "run_connect_http": ["run", "--duration", "0.5", "--out", "b.mcap", "--rerun-connect", "http://x"],
    "replay_no_target": ["replay", "X.mcap"],
    "replay_bad_rrd": ["replay", "J.rrd", "--connect", "rerun+http://127.0.0.1:9/proxy"],
    "replay_garbage_mcap": ["replay", "G.mcap", "--save", "G.rrd"],
    "replay_foreign_mcap": ["replay", "F.mcap", "--save", "F.rrd"],
    "run_save_missing_dir": ["run", "--duration", "0.5", "--out", "c.mcap", "--rerun-save", "nodir/c.rrd"],
}


@pytest.fixture(scope="module")
def bad_results(live, tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    shutil.copyfile(live[0], d / "X.mcap")
    (d / "X.txt").write_text("not a recording\n")
    (d / "J.rrd").write_text("not an rrd\n")
    (d / "G.mcap").write_bytes(b"not an mcap file\n")
    with (d / "F.mcap").open("wb") as f:  # a valid MCAP file that another program wrote
        w = Writer(f)
        w.start(profile="", library="other")
        sid = w.register_schema(name="Text", encoding="jsonschema", data=b"{}")
        ch = w.register_channel(topic="/chatter", message_encoding="json", schema_id=sid)
        w.add_message(ch, 0, b'{"a": 1}', 0)
        w.finish()
    # In this process (not `cli`'s own one each): each is refused before Rerun's SDK starts,
    # and what is checked is the exit code, the line and the files, not the process.
    return d, {k: cli_here(*v, cwd=d) for k, v in BAD.items()}


@pytest.mark.parametrize(
    "case", ["replay_missing", "replay_txt", "run_save_txt", "run_connect_http", "replay_no_target", "replay_bad_rrd"]
)
def test_bad_input_exits_2_with_one_line(bad_results, case):
    d, out = bad_results
    one_line_error(out[case])
    for name in ("a.mcap", "b.mcap", "out.txt"):
        assert not (d / name).exists()


@pytest.mark.parametrize(
    "case",
    [
        pytest.param("replay_garbage_mcap"),
        pytest.param("replay_foreign_mcap"),
    ],
)
def test_replay_of_a_foreign_mcap_exits_2(bad_results, case):
    one_line_error(bad_results[1][case])


def test_rerun_save_into_a_missing_folder(bad_results):
    d, out = bad_results
    one_line_error(out["run_save_missing_dir"])
    assert not (d / "c.mcap").exists() or read_recording(d / "c.mcap").complete


# --------------------------------------------------------------------------- unreachable viewer


def test_unreachable_rerun_connect_is_refused_before_the_run(background, work):
    # Issue 14: a dead viewer address is one line and exit 2 up front, not a warning after a run.
    proc = background("dead_connect")
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "no viewer at 127.0.0.1:" in proc.stderr
    assert not (work / "dead.mcap").exists()


# --------------------------------------------------------------------------- 7. replay of an .rrd


def test_replay_rrd_connect_delivers_the_recording(work, live, x_rrd):
    saved = work / "server_replay.rrd"
    with HeadlessServer(saved) as server:
        proc = cli("replay", str(live[1]), "--connect", server.url, cwd=work)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert f"1 recording(s) sent to {server.url}" in proc.stdout
        wait_until_stable(saved)
    rid = x_rrd.recordings[0].recording_id
    got = Rrd(saved, recording_id=rid)
    t, e = got.scalars("/signals/joint1/error")
    t0, e0 = x_rrd.scalars("/signals/joint1/error")
    assert len(t) == 1000
    np.testing.assert_array_equal(t, t0)
    np.testing.assert_array_equal(e, e0)
