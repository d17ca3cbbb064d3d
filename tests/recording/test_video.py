"""Issue 26, video: frames drawn offscreen (mujoco.Renderer through EGL or OSMesa) from a real
recording, a real H.264 file read back with imageio, and the one-line exit 2 without a GL
backend. .ci/run installs the Mesa drivers these tests need."""

from __future__ import annotations

import dataclasses
import itertools
import os
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import cli_process

import puma_contact
from puma_contact.recording import video
from puma_contact.recording.readback import read_recording

DURATION = 1.5  # s simulated: the arm sweeps along the plate from the first tick
SIZE = (160, 120)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("video") / "v.mcap"
    puma_contact.run(controller="pd", duration=DURATION, out=path, keep_rows=False)
    return path


def test_frame_times_take_the_last_tick_at_or_before_each_frame():
    t = np.arange(1500) * 0.001  # 1 kHz ticks from 0 to 1.499 s
    rows = video.frame_rows(t, 8.0)
    assert rows.tolist() == [0, 125, 250, 375, 500, 625, 750, 875, 1000, 1125, 1250, 1375]


@pytest.mark.usefixtures("needs_gl")
def test_frames_show_the_recorded_motion(recording):
    source = video.read_source(recording, fps=2.0)
    frames = source.frames
    assert len(frames) == 3  # t = 0, 0.5, 1.0 s
    assert np.ptp(frames.q, axis=0).max() > 0.05  # the arm moves between them (rad)
    # The plate held still: only the recorded joint angles change between the frames.
    arm_only = dataclasses.replace(frames, deflection=np.full(len(frames), frames.deflection[0]))
    backend = video.gl_backend()
    shown = list(video.render_frames(source.mjcf, source.wall, arm_only, SIZE, video.DEFAULT_CAMERA, 2, backend))
    again = list(
        video.render_frames(source.mjcf, source.wall, arm_only.part(0, 1), SIZE, video.DEFAULT_CAMERA, 1, backend)
    )
    assert all(f.shape == (SIZE[1], SIZE[0], 3) and f.dtype == np.uint8 for f in shown)
    assert np.array_equal(shown[0], again[0])  # the same recorded state draws the same pixels
    scene = slice(0, SIZE[1] // 2)  # the upper half: the arm and the plate, no overlay
    for a, b in itertools.pairwise(shown):
        assert np.abs(a[scene].astype(int) - b[scene].astype(int)).mean() > 0.5
    for frame in shown:
        assert frame[scene].std() > 5  # a scene, not a blank buffer


def test_overlay_writes_its_lines_into_the_frame():
    blank = np.zeros((120, 160, 3), np.uint8)
    one = video.overlay(blank, ["t  0.500 s", "force   1.00 N", "lambda_d  20.00 N"])
    other = video.overlay(blank, ["t  1.000 s", "force   1.00 N", "lambda_d  20.00 N"])
    assert one.shape == blank.shape and one.max() > 200  # white text
    assert not np.array_equal(one, other)
    assert not one[:60].any()  # the text sits at the bottom, below the scene's upper half


@pytest.mark.usefixtures("needs_gl")
def test_replay_video_has_the_frame_count_and_size(recording, tmp_path):
    out = tmp_path / "v.mp4"
    done = cli_process(
        "replay", str(recording), "--video", str(out), "--fps", "8", "--jobs", "2", cwd=tmp_path, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (f"wrote {out}: 12 frames at 8 fps (1.50 s), 320x240, camera {video.DEFAULT_CAMERA}")
    assert "progress: 100 % (12 of 12 frames)" in done.stderr
    with imageio.get_reader(out) as reader:
        frames = [np.asarray(f) for f in reader]
        assert reader.get_meta_data()["fps"] == 8
    assert len(frames) == 12
    assert frames[0].shape == (240, 320, 3)
    assert not any(p.name.startswith(".v.mp4") for p in tmp_path.iterdir())  # no temporary file left


def test_no_gl_backend_is_one_line_and_exit_2_before_the_run(tmp_path):
    # libglvnd without a vendor file is what a machine without libegl-mesa0 has.
    env = dict(os.environ, MUJOCO_GL="egl", __EGL_VENDOR_LIBRARY_DIRS=str(tmp_path / "none"))
    done = cli_process(
        "run", "--duration", "0.1", "--out", "r.mcap", "--video", "r.mp4", cwd=tmp_path, env=env, timeout=600
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "--video: no OpenGL backend for offscreen rendering (MUJOCO_GL=egl:" in done.stderr
    assert "apt-get install libegl-mesa0" in done.stderr and "apt-get install libosmesa6" in done.stderr
    assert not (tmp_path / "r.mcap").exists() and not (tmp_path / "r.mp4").exists()


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--size", "321x240", "--size 321x240: each side must be even"),
        ("--size", "big", "--size big: allowed WIDTHxHEIGHT in pixels"),
        ("--camera", "top", "--camera top: allowed oblique | side | front"),
        ("--fps", "0", "--fps 0: allowed more than 0 to 120"),
        ("--jobs", "0", "--jobs 0: must be >= 1"),
    ],
)
def test_bad_video_options_are_one_line(recording, tmp_path, capsys, option, value, message):
    from puma_contact.cli import main

    assert main(["replay", str(recording), "--video", str(tmp_path / "x.mp4"), option, value]) == 2
    err = capsys.readouterr().err
    assert err == f"puma-contact: error: {message}" + err.split(message, 1)[1]
    assert len(err.strip().splitlines()) == 1


@pytest.mark.usefixtures("needs_gl")
def test_run_video_renders_the_new_recording(tmp_path):
    done = cli_process(
        "run", "--controller", "pd", "--duration", "0.5", "--out", "r.mcap", "--video", "r.mp4", "--fps", "6",
        "--size", "160x120", cwd=tmp_path, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "wrote r.mp4: 3 frames at 6 fps (0.50 s), 160x120" in done.stdout
    assert len(read_recording(tmp_path / "r.mcap").rows) == 500
    with imageio.get_reader(tmp_path / "r.mp4") as reader:
        assert sum(1 for _ in reader) == 3
