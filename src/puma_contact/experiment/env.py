"""A Gymnasium environment: the experiment one 1 ms control tick per `step()` (docs/api.md).

    from puma_contact.experiment.env import ContactEnv
    env = ContactEnv(scenario=1, controller="arhfpc", d_scale=0.0, duration=1.0)
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(None)  # the controller's torque alone

`step(action)` runs one control tick on the run's own plant, saturation (9), disturbances
and fault checks: the loop's Python path (experiment/loop.py `TickByTick`), which gives the
compiled loop's rows bit for bit (tests/experiment/test_env.py). Without a controller the action is
the commanded torque [N m] of joints 1-3; with one (a kind of control/kinds.py or a plugin),
the action is added to its torque before the saturation, and may be None.

Observations are the measurement and the references the next tick's controller gets:
`OBSERVED`, groups of the record row (recording/signals.py). The reward is minus the tick's
term of I_RSE (68), so an episode's return is -ticks * I_RSE. `terminated`: the tick ended in
a fault (as `run` reports it: `info["fault"]`); `truncated`: the run's duration is over.
`info["record"]` is the tick's record row, {group: values}, as a recording holds it.

Needs gymnasium (`pip install "puma-contact[env]"`); importing this module registers
"PumaContact-v0", so `gymnasium.make("puma_contact.experiment.env:PumaContact-v0", scenario=2)` works.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError:  # the optional extra
    raise ImportError('puma_contact.experiment.env needs gymnasium: pip install "puma-contact[env]"') from None

from puma_contact import settings as settings_mod
from puma_contact.control import make_controller
from puma_contact.control.base import HybridController
from puma_contact.experiment.loop import Experiment, TickByTick
from puma_contact.experiment.metrics import rse_terms
from puma_contact.interfaces import Measurement
from puma_contact.plugins import register_controller
from puma_contact.recording.signals import BASE_GROUPS
from puma_contact.recording.video import DEFAULT_CAMERA, DEFAULT_SIZE, FrameRenderer, check_camera
from puma_contact.robot.model import N_JOINTS
from puma_contact.tasks.tasks import Reference

ENV_ID = "PumaContact-v0"
# The observation: record groups that the next tick's controller may see (the measurement,
# the TCP, the references); sizes and units from recording/signals.py.
OBSERVED = ("t", "q", "qd", "force", "tcp", "q_d", "qd_d", "qdd_d", "tcp_d", "force_d")
_SIZES = dict(BASE_GROUPS)


class _Poked(HybridController):
    """The loop's controller in the env: the built-in or plugin controller's torque (if
    there is one) plus the step's action; it is told the applied torque as usual."""

    name = "env"

    def __init__(self, inner: HybridController | None) -> None:
        self.inner = inner
        self.action: np.ndarray | None = None
        self.internal_groups = inner.internal_groups if inner is not None else ()

    def reset(self) -> None:
        if self.inner is not None:
            self.inner.reset()

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        if self.inner is None:
            return self.action if self.action is not None else np.zeros(N_JOINTS)
        tau = self.inner.compute(meas, ref)
        return tau if self.action is None else tau + self.action  # None adds nothing, not even -0.0 + 0.0

    def advance(self, applied: np.ndarray) -> None:
        if self.inner is not None:
            self.inner.advance(applied)

    def internals(self) -> np.ndarray:
        return self.inner.internals() if self.inner is not None else np.zeros(0)


class ContactEnv(gym.Env):
    """The PUMA 560 (joints 1-3) pressing the wall, one control tick per step.

    - config, scenario, overrides and keyword settings: as for `puma_contact.run`
      (`duration=2.0`, `d_scale=0.0`, `overrides={"wall.k_e": 300}`).
    - controller: None (the action is the torque), a built-in or plugin name, or a
      controller class (registered under its `name`, as `puma_contact.run` does).
    - render_mode: "rgb_array" (`render()` returns an (height, width, 3) uint8 frame of
      width x height pixels from `camera`, one of recording/video.py's CAMERAS; needs an
      OpenGL backend, e.g. `MUJOCO_GL=egl` set before mujoco is imported).

    The plant is deterministic: `reset(seed=...)` seeds `self.np_random` for a policy's use;
    the disturbances' phases are the `disturbance_seed` setting.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"]}  # noqa: RUF012  # gymnasium reads it from the class

    def __init__(
        self,
        config: str | None = None,
        scenario: int | None = None,
        controller: str | type | None = None,
        *,
        render_mode: str | None = None,
        overrides: dict[str, Any] | None = None,
        width: int = DEFAULT_SIZE[0],
        height: int = DEFAULT_SIZE[1],
        camera: str = DEFAULT_CAMERA,
        **settings: Any,
    ) -> None:
        chosen = dict(overrides or {}, **settings)
        if isinstance(controller, type):
            controller = register_controller(controller)
        if controller is not None:
            chosen["controller"] = controller
        self.settings = settings_mod.resolve(scenario, chosen, config=config)
        self.controller_name = controller
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        # A frame per step is a frame per control tick.
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.settings["control_period"])}
        self._size, self._camera = (width, height), check_camera(camera)
        self._renderer: FrameRenderer | None = None
        limit = np.array(self.settings["torque_limit"], dtype=float)
        self.action_space = spaces.Box(-limit, limit, dtype=np.float64)
        self.observation_space = spaces.Dict(
            {name: spaces.Box(-np.inf, np.inf, (_SIZES[name],), dtype=np.float64) for name in OBSERVED}
        )
        self._new_episode()

    def _new_episode(self) -> None:
        """A fresh experiment (plant, task, controller, fault counters) at its first tick."""
        inner = make_controller(self.settings) if self.controller_name is not None else None
        self._poked = _Poked(inner)
        self.experiment = Experiment(self.settings, controller=self._poked)
        self._ticks = TickByTick(self.experiment)
        self._over = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        self._new_episode()
        return self._observe(), {}

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        if self._over:
            raise RuntimeError("the episode is over: call reset()")
        if action is not None:
            action = np.asarray(action, dtype=np.float64).reshape(-1)
            if action.shape != (N_JOINTS,):
                raise ValueError(f"action: expected {N_JOINTS} joint torques [N m], got shape {action.shape}")
        elif self.controller_name is None:
            action = np.zeros(N_JOINTS)
        self._poked.action = action
        fault = self._ticks.tick()
        layout = self.experiment.layout
        info: dict[str, Any] = {}
        if fault:  # as in `run`, the tick that faults is not a completed tick: no reward
            self._over = True
            info["fault"] = fault
            return self._observe(), 0.0, True, False, info
        # A copy: the row is the next tick's buffer.
        record = {name: values[0] for name, values in layout.split(self._ticks.row.copy()).items()}
        info["record"] = record
        reward = -float(rse_terms(record["q"] - record["q_d"], record["force"] - record["force_d"]))
        self._over = self._ticks.done
        return self._observe(), reward, False, self._over, info

    def _observe(self) -> dict[str, np.ndarray]:
        """What the next tick's controller is given, and the TCP (MuJoCo's kinematics at
        the current q: the next physics step computes them again from the same state)."""
        plant = self.experiment.plant
        meas, ref = plant.measure(), self._ticks.reference()
        mujoco.mj_kinematics(plant.model, plant.data)
        values = (
            [meas.t],
            meas.q,
            meas.qd,
            [meas.force],
            plant.tcp_position(),
            ref.q,
            ref.qd,
            ref.qdd,
            ref.tcp,
            [ref.force],
        )
        return {name: np.array(v, dtype=np.float64) for name, v in zip(OBSERVED, values, strict=True)}

    def render(self) -> np.ndarray | None:
        """The scene now, from `camera` (the videos' cameras, recording/video.py), as an RGB frame."""
        if self.render_mode != "rgb_array":
            return None
        plant = self.experiment.plant
        if self._renderer is None:
            self._renderer = FrameRenderer(plant.model, self._size, self._camera)
        return self._renderer(plant.data)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


gym.register(id=ENV_ID, entry_point="puma_contact.experiment.env:ContactEnv")
