"""puma_contact.experiment.env: the Gymnasium environment steps the run's own loop, tick for tick."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym  # the [env] extra's ([test] includes it)
import mujoco
import numpy as np
import pytest

import puma_contact
from puma_contact.control.base import HybridController
from puma_contact.control.pd import pd_law
from puma_contact.experiment.env import ENV_ID, OBSERVED, ContactEnv
from puma_contact.recording.readback import read_recording

# Scenario 1 at the paper's full disturbance (the slip and tau_d in every step); 300 ticks
# cross three recorded blocks (block_ticks 100) and so three reference chunks of the run.
RUN = {"duration": 0.3, "recording.block_ticks": 100}


def episode(env: ContactEnv, action=None) -> tuple[list[dict], list[dict], list[float], dict]:
    """Step to the episode's end: the observations (the reset's first), records, rewards, last info."""
    obs, _ = env.reset(seed=0)
    observations, records, rewards = [obs], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
        observations.append(obs)
        records.append(info["record"])
        rewards.append(reward)
    if not terminated:
        records.append(info["record"])
        rewards.append(reward)
    return observations, records, rewards, {"terminated": terminated, "reward": reward, **info}


@pytest.mark.parametrize(
    ("controller", "extra"),
    [("arhfpc", {}), ("pd", {"dt": 0.0005, "scenario": 3})],  # pd: two physics steps per tick
)
def test_env_ticks_are_the_runs_ticks(tmp_path, controller, extra):
    """The env with the built-in controller and no action gives the MCAP rows of `run`,
    bit for bit: the env takes the Python path (Plant.step with the tick in MuJoCo's control
    callback), the run the compiled loop; both call the same compiled plant parts, controller
    and saturation in the same order, and tests/experiment/test_loop.py holds the two paths to
    identical rows. So the tolerance is zero."""
    settings = {**RUN, **extra}
    path = tmp_path / "run.mcap"
    result = puma_contact.run(settings, controller=controller, out=path)
    assert result.status == "completed"
    rows = read_recording(path).arrays()
    observations, records, rewards, last = episode(ContactEnv(controller=controller, overrides=settings))
    n = len(rows["t"])
    assert n == len(records) == round(0.3 / 0.001) and not last["terminated"]
    for name in rows:  # every group, the controller's internals too
        np.testing.assert_array_equal(np.array([r[name] for r in records]), rows[name], err_msg=name)
    # Each observation is what the next tick records as its measurement and references.
    for name in OBSERVED:
        seen = np.array([o[name] for o in observations]).reshape(rows[name].shape)
        np.testing.assert_array_equal(seen, rows[name], err_msg=name)
    # The reward is minus the tick's term of I_RSE (68): the return is -n * the run's I_RSE,
    # to the rounding of summing n positive terms in another order (n * 2^-53 relative).
    assert -sum(rewards) / n == pytest.approx(result.metrics["i_rse"], rel=1e-12)


def test_action_is_added_to_the_controllers_torque_before_the_saturation():
    """At the first tick both envs are in the same state: the action adds to tau_cmd, and the
    applied torque is the saturated sum."""
    push = np.array([5.0, -200.0, 0.0])
    env = ContactEnv(controller="pd", duration=0.01)
    env.reset()
    alone = env.step(None)[4]["record"]
    env.reset()
    pushed = env.step(push)[4]["record"]
    np.testing.assert_array_equal(pushed["tau_cmd"], alone["tau_cmd"] + push)
    np.testing.assert_array_equal(pushed["tau"], np.clip(pushed["tau_cmd"], [-50, -50, -30], [50, 50, 30]))
    assert pushed["tau_cmd"][1] < -50.0 and pushed["tau"][1] == -50.0  # the saturation took part


def test_without_a_controller_the_action_is_the_torque():
    env = ContactEnv(duration=0.01)
    env.reset()
    record = env.step(np.array([1.0, 2.0, 40.0]))[4]["record"]
    np.testing.assert_array_equal(record["tau_cmd"], [1.0, 2.0, 40.0])
    np.testing.assert_array_equal(record["tau"], [1.0, 2.0, 30.0])
    with pytest.raises(ValueError, match="action: expected 3 joint torques"):
        env.step(np.zeros(6))
    np.testing.assert_array_equal(env.action_space.high, [50.0, 50.0, 30.0])  # the torque limits
    truncated = [env.step(None)[3] for _ in range(9)]
    assert truncated == [False] * 8 + [True]  # tick 10 of the 10 ms
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(None)


def test_a_fault_terminates_the_episode():
    """No torque: the arm falls off the wall; with max_contact_loss set, that is the run's fault."""
    settings = {"duration": 1.0, "metrics.contact_grace": 0.0, "faults.max_contact_loss": 0.05}
    env = ContactEnv(overrides=settings)
    _, records, _, last = episode(env)
    assert last["terminated"], "the episode ran to its duration"
    assert last["reward"] == 0.0  # the faulting tick is not completed
    assert last["fault"].startswith("contact lost for more than 0.05 s at t=")
    assert 50 < len(records) < 1000
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(None)


# Its advice, not failures: the actions keep their unit (N m), the observations have no bounds.
@pytest.mark.filterwarnings("ignore:.*(symmetric and normalized|infinity):UserWarning")
def test_gymnasium_checks_and_makes_the_env():
    from gymnasium.utils.env_checker import check_env

    env = ContactEnv(controller="arhfpc", duration=0.05)
    check_env(env, skip_render_check=True)
    made = gym.make(f"puma_contact.experiment.env:{ENV_ID}", controller="pd", duration=0.02)
    obs, _ = made.reset(seed=1)
    assert made.observation_space.contains(obs)
    assert set(obs) == set(OBSERVED)
    assert mujoco.get_mjcb_control() is None  # the env's callback is installed per step only


RENDER = """
import numpy as np
from puma_contact.experiment.env import ContactEnv
env = ContactEnv(duration=0.5, render_mode="rgb_array")
env.reset()
first = env.render()
for _ in range(300):
    env.step(None)  # no torque: the arm falls
later = env.render()
assert first.shape == (240, 320, 3) and first.dtype == np.uint8, (first.shape, first.dtype)
assert first.std() > 5, "a blank frame"
print(f"{(first != later).any(axis=2).mean():.4f}")
"""


@pytest.mark.usefixtures("needs_gl")
def test_render_returns_a_frame_that_follows_the_arm():
    """Headless through EGL (MUJOCO_GL is read when mujoco is imported: a fresh process)."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run([sys.executable, "-c", RENDER], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert float(done.stdout.split()[-1]) > 0.01  # the falling arm moved some pixels


class PythonPD(HybridController):
    """The PD law (61) written in Python: a controller class, as a plugin would be."""

    name = "env_test_pd"

    def position_law(self, meas, ref):
        return pd_law(self.x1_err, self.x1_err_rate, 200.0, 150.0)


def test_a_controller_class_runs_in_the_env_as_in_run():
    settings = {"duration": 0.1}
    result = puma_contact.run(settings, controller=PythonPD)
    _, records, _, last = episode(ContactEnv(controller=PythonPD, overrides=settings))
    assert not last["terminated"] and len(records) == result.ticks == 100
    for name, values in result.arrays().items():
        np.testing.assert_array_equal(np.array([r[name] for r in records]), values, err_msg=name)


class Failing(PythonPD):
    name = "env_test_failing"

    def position_law(self, meas, ref):
        if meas.t >= 0.005:
            raise np.linalg.LinAlgError("singular matrix")
        return super().position_law(meas, ref)


def test_a_controller_that_raises_ends_the_episode_as_it_ends_a_run():
    result = puma_contact.run({"duration": 0.1}, controller=Failing)
    _, records, _, last = episode(ContactEnv(controller=Failing, duration=0.1))
    assert last["terminated"] and last["fault"] == result.reason
    assert last["fault"].startswith("the controller env_test_failing failed at t=0.005 s (LinAlgError: singular")
    assert len(records) == result.ticks == 5
