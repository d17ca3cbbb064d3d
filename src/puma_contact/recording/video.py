"""Offscreen frames of the scene and videos of recordings (`replay --video`, `run --video`).

`render_frame(model, data, camera, size)` draws one frame of an MjModel/MjData with
`mujoco.Renderer`; `overlay(frame, lines)` writes text into it. A video replays the
recorded joint positions and plate deflection through the recording's own MJCF
(`mj_forward` per frame, no physics), in worker processes: software rendering takes a few
tenths of a second per frame. MuJoCo picks its GL backend when it is imported, from
MUJOCO_GL, so frames are drawn only in processes that set it first (`gl_backend`).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

from puma_contact.settings import SettingsError

if TYPE_CHECKING:  # numpy on first use: the command line's --help reads this module's defaults
    import numpy as np

# Free cameras (lookat x, y, z in m; distance m; azimuth, elevation in degrees) that show the
# arm, its base and the plate's face at the default x_e = 1 m: from a little below the face,
# which is seen from underneath as a band at the top (from above, the plate would cover the arm).
CAMERAS: dict[str, tuple[tuple[float, float, float], float, float, float]] = {
    "oblique": ((0.3, 0.0, 0.65), 2.0, 120.0, 5.0),
    "side": ((0.3, 0.0, 0.6), 2.2, 90.0, 6.0),
    "front": ((0.3, 0.0, 0.6), 2.2, 180.0, 6.0),
}
# What the frames change in MuJoCo's scene (never in the model): the plate more opaque, and a
# brighter headlight, as the scene's one light is above the plate.
PLATE_RGBA = (0.3, 0.6, 1.0, 0.75)
HEADLIGHT = (0.35, 0.6)  # ambient, diffuse
DEFAULT_CAMERA = "oblique"
DEFAULT_SIZE = (320, 240)
DEFAULT_FPS = 24.0
MAX_SIDE = 1920  # px: MuJoCo's default offscreen buffer is smaller; the model's is enlarged to fit
BATCH = 8  # frames per task of a worker: small enough for a smooth progress bar
# The Debian package that provides each headless backend (MUJOCO_GL names).
GL_PACKAGES = {"egl": "libegl-mesa0", "osmesa": "libosmesa6"}
_PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """'320x240' -> (320, 240); each side 16 to MAX_SIDE px."""
    try:
        w, h = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise SettingsError(f"{option} {text}: allowed WIDTHxHEIGHT in pixels, e.g. 320x240") from None
    if not (16 <= w <= MAX_SIDE and 16 <= h <= MAX_SIDE) or w % 2 or h % 2:
        raise SettingsError(f"{option} {text}: each side must be even, 16 to {MAX_SIDE} px (H.264 halves the colours)")
    return w, h


def check_camera(name: str, option: str = "--camera") -> str:
    if name not in CAMERAS:
        raise SettingsError(f"{option} {name}: allowed {' | '.join(CAMERAS)}")
    return name


def require_encoder(option: str = "--video") -> None:
    """The encoder is an optional extra: without it, one line saying how to install it."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise SettingsError(
            f"{option}: the video encoder is not installed; pip install 'puma-contact[video]' (imageio, imageio-ffmpeg)"
        ) from None


def gl_backend(option: str = "--video") -> str:
    """The first headless GL backend that opens a context here, tried in a subprocess (MuJoCo
    reads MUJOCO_GL once, at import): MUJOCO_GL if it is set, else egl, then osmesa. None
    works: a SettingsError that names the Debian package to install."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    tried = []
    for backend in [chosen] if chosen else list(GL_PACKAGES):
        env = dict(os.environ, MUJOCO_GL=backend)
        probe = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=False)
        if probe.returncode == 0:
            return backend
        last = (probe.stderr.strip().splitlines() or ["it exited with " + str(probe.returncode)])[-1]
        tried.append(f"MUJOCO_GL={backend}: {last}")
    hint = " or ".join(f"apt-get install {package} (MUJOCO_GL={name})" for name, package in GL_PACKAGES.items())
    reasons = "; ".join(tried)
    raise SettingsError(f"{option}: no OpenGL backend for offscreen rendering ({reasons}); install one: {hint}")


# ------------------------------------------------------------------ one frame


class FrameRenderer:
    """Draws frames of one model at one size from a named camera (CAMERAS). Creating it opens a
    GL context (MUJOCO_GL must be set before mujoco is imported on a headless machine)."""

    def __init__(self, model: Any, size: tuple[int, int] = DEFAULT_SIZE, camera: str = DEFAULT_CAMERA) -> None:
        import mujoco

        width, height = size
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        lookat, distance, azimuth, elevation = CAMERAS[check_camera(camera)]
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.lookat[:] = lookat
        self._camera.distance, self._camera.azimuth, self._camera.elevation = distance, azimuth, elevation
        self._plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "plate")

    def __call__(self, data: Any) -> np.ndarray:
        """The frame of `data` as it is (its kinematics computed): (height, width, 3) uint8."""
        import mujoco

        self._renderer.update_scene(data, camera=self._camera)
        scene = self._renderer.scene
        for i in range(scene.ngeom):
            geom = scene.geoms[i]
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and geom.objid == self._plate:
                geom.rgba[:] = PLATE_RGBA
        for i in range(scene.nlight):
            if scene.lights[i].headlight:
                scene.lights[i].ambient[:], scene.lights[i].diffuse[:] = HEADLIGHT
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


_RENDERERS: dict[tuple[int, tuple[int, int], str], tuple[Any, FrameRenderer]] = {}


def render_frame(
    model: Any, data: Any, camera: str = DEFAULT_CAMERA, size: tuple[int, int] = DEFAULT_SIZE
) -> np.ndarray:
    """One frame of `data` (after mj_forward or mj_kinematics), (height, width, 3) uint8; the
    renderer of each model, size and camera is kept for the next frame."""
    key = (id(model), size, camera)
    if key not in _RENDERERS or _RENDERERS[key][0] is not model:
        _RENDERERS[key] = (model, FrameRenderer(model, size, camera))  # the model kept alive with its key
    return _RENDERERS[key][1](data)


def overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """The frame with `lines` of text at its bottom left, white on a dark band."""
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image, "RGBA")
    size = max(10, frame.shape[0] // 20)
    font = ImageFont.load_default(size=size)
    pad, step = 4, size + 3
    width = max(draw.textlength(line, font=font) for line in lines) if lines else 0
    top = frame.shape[0] - len(lines) * step - pad
    draw.rectangle((0, top, width + 2 * pad, frame.shape[0]), fill=(0, 0, 0, 150))
    for i, line in enumerate(lines):
        draw.text((pad, top + pad + i * step), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(image)


# ------------------------------------------------------------------ a recording's video


@dataclass(frozen=True)
class Frames:
    """What each frame of a video shows: the recorded state at the tick nearest its time."""

    q: np.ndarray  # (n, 3) rad
    deflection: np.ndarray  # (n,) m
    t: np.ndarray  # (n,) s
    force: np.ndarray  # (n,) N
    force_d: np.ndarray  # (n,) N

    def __len__(self) -> int:
        return len(self.t)

    def labels(self, i: int) -> list[str]:
        return [f"t {self.t[i]:6.3f} s", f"force {self.force[i]:7.2f} N", f"lambda_d {self.force_d[i]:6.2f} N"]

    def part(self, start: int, stop: int) -> Frames:
        return Frames(*(a[start:stop] for a in (self.q, self.deflection, self.t, self.force, self.force_d)))


def frame_rows(t: np.ndarray, fps: float) -> np.ndarray:
    """The rows to show at fps: for each frame time k / fps from the first tick to the last,
    the last tick at or before it."""
    import numpy as np

    count = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
    times = t[0] + np.arange(count) / fps
    return np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, len(t) - 1)


def recorded_frames(arrays: dict[str, np.ndarray], fps: float) -> Frames:
    rows = frame_rows(arrays["t"], fps)
    return Frames(*(arrays[k][rows] for k in ("q", "deflection", "t", "force", "force_d")))


_WORKER: dict[str, Any] = {}


def _start_worker(mjcf: dict[str, str], wall: Any, size: tuple[int, int], camera: str) -> None:
    import mujoco

    from puma_contact.robot.geometry import plate_origin_z, scene_from_files

    m = scene_from_files(mjcf)
    m.body_pos[m.body("plate").id, 2] = plate_origin_z(m, wall)
    _WORKER.update(
        model=m,
        data=mujoco.MjData(m),
        render=FrameRenderer(m, size, camera),
        plate=int(m.joint("plate_z").qposadr[0]),
        travel=0.0 if wall.model == "spring" else wall.into,
    )


def _render_part(frames: Frames) -> list[np.ndarray]:
    import mujoco

    from puma_contact.robot.model import N_JOINTS

    w = _WORKER
    out = []
    for i in range(len(frames)):
        w["data"].qpos[:N_JOINTS] = frames.q[i]
        w["data"].qpos[w["plate"]] = w["travel"] * frames.deflection[i]
        mujoco.mj_forward(w["model"], w["data"])
        out.append(overlay(w["render"](w["data"]), frames.labels(i)))
    return out


def render_frames(
    mjcf: dict[str, str], wall: Any, frames: Frames, size: tuple[int, int], camera: str, jobs: int, backend: str
) -> Iterator[np.ndarray]:
    """The video's frames in order, drawn by `jobs` worker processes with MUJOCO_GL=backend."""
    parts = [frames.part(i, i + BATCH) for i in range(0, len(frames), BATCH)]
    previous = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = backend  # the workers import mujoco with it (this process may have already)
    try:
        with ProcessPoolExecutor(
            max_workers=max(1, min(jobs, len(parts))),
            mp_context=get_context("spawn"),
            initializer=_start_worker,
            initargs=(mjcf, wall, size, camera),
        ) as pool:
            batches = pool.map(_render_part, parts)  # submits every part: the workers start now
            _restore_gl(previous)
            for batch in batches:
                yield from batch
    finally:
        _restore_gl(previous)


def _restore_gl(previous: str | None) -> None:
    if previous is None:
        os.environ.pop("MUJOCO_GL", None)
    else:
        os.environ["MUJOCO_GL"] = previous


@dataclass(frozen=True)
class Source:
    """A recording as a video sees it: its MJCF, its wall and its frames."""

    path: Path
    mjcf: dict[str, str]
    wall: Any  # settings.WallSettings
    frames: Frames


def read_source(recording: Path, fps: float) -> Source:
    """The frames at fps of a recording (also of one cut short)."""
    from puma_contact.recording.readback import RecordingError, read_recording
    from puma_contact.settings import WallSettings, unflatten, validate

    rec = read_recording(recording)
    if len(rec.rows) == 0:
        raise SettingsError(f"{recording}: no complete control tick could be read from this recording")
    try:
        wall = WallSettings.of(validate(unflatten(rec.settings))["wall"])
    except (SettingsError, KeyError, TypeError) as exc:
        raise RecordingError(f"{recording}: the recorded settings are damaged ({exc})") from None
    return Source(recording, rec.attachments_text(), wall, recorded_frames(rec.arrays(), fps))


def write_video(
    source: Source,
    out: Path,
    fps: float = DEFAULT_FPS,
    camera: str = DEFAULT_CAMERA,
    size: tuple[int, int] = DEFAULT_SIZE,
    jobs: int = 1,
    force: bool = False,
    progress: Callable[[int], None] | None = None,
) -> str:
    """Render a recording's frames (read_source, at the same fps) to an H.264 video; returns a
    line saying what was written. The file is written under a temporary name and linked into
    place at the end, so a failure or a stop leaves none behind."""
    import imageio.v2 as imageio

    from puma_contact.recording.outputs import describe, link_into_place, temporary_beside

    backend = gl_backend()
    try:
        tmp = temporary_beside(out, out.suffix)
    except OSError as exc:
        raise SettingsError(f"--video {out}: cannot write into {out.parent} ({describe(exc)})") from None
    frames = render_frames(source.mjcf, source.wall, source.frames, size, camera, jobs, backend)
    try:
        # macro_block_size 1: the size as asked (parse_size keeps both sides even for yuv420p).
        writer: Any = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1)
        with writer:
            for n, frame in enumerate(frames, 1):
                writer.append_data(frame)
                if progress:
                    progress(n)
        try:
            link_into_place(tmp, out, force)
        except FileExistsError:
            raise SettingsError(f"--video {out}: the file exists (use --force to overwrite)") from None
    finally:
        tmp.unlink(missing_ok=True)
    count = len(source.frames)
    return f"wrote {out}: {count} frames at {fps:g} fps ({count / fps:.2f} s), {size[0]}x{size[1]}, camera {camera}"
