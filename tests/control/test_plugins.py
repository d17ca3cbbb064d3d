"""Issue 14: your own controller (examples/my_controller.py) through the real CLI as an entry
point plugin, and through the Python API as a class."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import cli, cli_process

import puma_contact
from puma_contact.recording.readback import read_recording

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_controller.py"


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory) -> dict:
    """A site folder holding the example and the metadata `pip install ./examples` would write
    (a dist-info with the entry point), put on PYTHONPATH: the real entry point machinery."""
    site = tmp_path_factory.mktemp("site")
    shutil.copy(EXAMPLE, site / "my_controller.py")
    info = site / "my_controller-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controller\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text("[puma_contact.controllers]\ngravity_pd = my_controller:GravityPD\n")
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))


def test_the_example_runs_through_run_as_a_plugin(tmp_path, plugin_env):
    proc = cli_process(
        "run",
        "--controller",
        "gravity_pd",
        "--duration",
        "0.5",
        "--set",
        "d_scale=0",
        "--out",
        "g.mcap",
        cwd=tmp_path,
        env=plugin_env,
    )
    assert proc.returncode == 0, proc.stderr
    assert "controller gravity_pd" in proc.stdout
    rec = read_recording(tmp_path / "g.mcap")
    assert "/controller/gravity_pd" in rec.messages
    a = rec.arrays()
    # The recorded gravity term is the nominal G(q) at the recorded q: the plugin really ran.
    from puma_contact.robot.nominal import NominalModel

    nominal = NominalModel()
    nominal.update(a["q"][100], a["qd"][100])
    assert np.allclose(a["gravity"][100], nominal.G, rtol=1e-9, atol=1e-9)
    assert np.abs(a["gravity"]).max() > 1.0


def test_the_example_runs_through_compare_as_a_plugin(tmp_path, plugin_env):
    proc = cli_process(
        "compare",
        "--controllers",
        "gravity_pd,pd",
        "--scenarios",
        "1",
        "--duration",
        "0.3",
        "--jobs",
        "2",
        "--out",
        "c",
        cwd=tmp_path,
        env=plugin_env,
    )
    assert proc.returncode == 0, proc.stderr
    assert "| gravity_pd |" in (tmp_path / "c" / "table.md").read_text()
    assert (tmp_path / "c" / "s1_gravity_pd.mcap").exists()


def test_without_the_plugin_the_name_is_refused(tmp_path):
    proc = cli("run", "--controller", "gravity_pd", "--duration", "0.2", "--out", "n.mcap", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "puma-contact: error: setting controller='gravity_pd': allowed values are arhfpc, pd, smc, backstepping"
    )


def test_a_class_given_to_the_python_api(tmp_path):
    sys.path.insert(0, str(EXAMPLE.parent))
    try:
        from my_controller import GravityPD
    finally:
        sys.path.pop(0)
    from puma_contact import plugins

    try:
        mine = puma_contact.run(controller=GravityPD, duration=0.5, d_scale=0.0)
    finally:  # the registry is process-wide: later tests must not see the plugin
        plugins._registered.pop("gravity_pd", None)
    pd = puma_contact.run(controller="pd", duration=0.5, d_scale=0.0)
    assert mine.settings["controller"] == "gravity_pd" and mine.status == "completed"
    a, b = mine.arrays(), pd.arrays()
    # Gravity compensation: the applied torques differ from the plain PD's by about G.
    assert not np.allclose(a["tau"], b["tau"])
    assert np.abs(a["gravity"]).max() > 1.0
