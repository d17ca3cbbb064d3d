"""The scene's visible geometry and body poses, read from the MJCF (for Rerun and Foxglove).

Viewers get the shapes once (static, in body coordinates) and the body poses over time.
Poses are a function of the recorded joint angles and plate deflection, so a live run and a
replay of its recording compute them the same way, from the MJCF attached to the recording.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from puma_contact.robot.model import N_JOINTS, no_log_file

SCENE_FILE = "scene.xml"
PLANE_THICKNESS = 0.002  # m, planes are drawn as thin boxes


@dataclass(frozen=True)
class Shape:
    """One geom in its body's frame: kind is box | sphere | capsule | cylinder."""

    body: str
    name: str
    kind: str
    size: np.ndarray  # box: half sizes; sphere: (r,); capsule, cylinder: (r, half length)
    pos: np.ndarray
    quat_wxyz: np.ndarray
    rgba: np.ndarray

    def axis(self) -> np.ndarray:
        """The geom's z axis in its body's frame (capsules and cylinders run along it)."""
        w, x, y, z = self.quat_wxyz
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def scene_from_files(files: dict[str, str]) -> mujoco.MjModel:
    """Compile the scene from MJCF texts (the recording's attachments or the package's files);
    a copy of its own."""
    return copy.copy(_scene(tuple(sorted(files.items()))))


@functools.lru_cache(maxsize=8)  # a run's recorder and viewer compile the same texts: 1.5 ms each
def _scene(files: tuple[tuple[str, str], ...]) -> mujoco.MjModel:
    no_log_file()
    texts = dict(files)
    assets = {name: text.encode() for name, text in texts.items() if name != SCENE_FILE}
    return mujoco.MjModel.from_xml_string(texts[SCENE_FILE], assets)


_KINDS = {
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_PLANE: "box",
}


def shapes(m: mujoco.MjModel) -> list[Shape]:
    """Every drawable geom of the model, grouped by the body that carries it."""
    out = []
    for g in range(m.ngeom):
        kind = _KINDS.get(int(m.geom_type[g]))
        if kind is None:
            continue
        size = m.geom_size[g].copy()
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            size = np.array([size[0], size[1], PLANE_THICKNESS])
        elif kind == "sphere":
            size = size[:1]
        elif kind in ("capsule", "cylinder"):
            size = size[:2]
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        out.append(Shape(body, name, kind, size, m.geom_pos[g].copy(), m.geom_quat[g].copy(), m.geom_rgba[g].copy()))
    return out


class Wall(Protocol):
    """Where the wall is and how it moves (settings.WallSettings has these)."""

    @property
    def x_e(self) -> float: ...  # m

    @property
    def model(self) -> str: ...  # plate | spring

    @property
    def side(self) -> str: ...  # above | below

    @property
    def into(self) -> float: ...  # +1 above, -1 below


def plate_origin_z(m: mujoco.MjModel, wall: Wall) -> float:
    """Height of the plate body's origin: its face at x_e on the robot's side (below the
    plate when the wall is above, on top of it for a table)."""
    if wall.side == "above":
        return float(wall.x_e)
    return float(wall.x_e - 2.0 * m.geom_size[m.geom("plate").id, 2])


class BodyPoses:
    """World poses of the moving bodies (and, with_tcp, of the TCP frame, last) from
    (q, wall deflection) samples. The plate moves into the wall by the deflection; with the
    `spring` environment there is no plate in the loop and it stays at rest."""

    def __init__(self, m: mujoco.MjModel, wall: Wall, with_tcp: bool = False) -> None:
        self._m, self._d = m, mujoco.MjData(m)
        m.body_pos[m.body("plate").id, 2] = plate_origin_z(m, wall)
        self._plate_travel = 0.0 if wall.model == "spring" else wall.into
        self._plate_qpos = int(m.joint("plate_z").qposadr[0])
        self._tcp = m.site("tcp").id if with_tcp else None
        self.bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
        self.frames = self.bodies + (["tcp"] if with_tcp else [])

    def __call__(self, q: np.ndarray, deflection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions (n, frames, 3), quaternions wxyz (n, frames, 4)) for n samples."""
        n, nb = len(q), len(self.bodies)
        pos = np.empty((n, len(self.frames), 3))
        quat = np.empty((n, len(self.frames), 4))
        for i in range(n):
            self._d.qpos[:N_JOINTS] = q[i]
            self._d.qpos[self._plate_qpos] = self._plate_travel * deflection[i]
            mujoco.mj_kinematics(self._m, self._d)
            pos[i, :nb] = self._d.xpos[1:]
            quat[i, :nb] = self._d.xquat[1:]
            if self._tcp is not None:
                pos[i, nb] = self._d.site_xpos[self._tcp]
                mujoco.mju_mat2Quat(quat[i, nb], self._d.site_xmat[self._tcp])
        return pos, quat


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternions are wxyz, Rerun's and Foxglove's xyzw."""
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
