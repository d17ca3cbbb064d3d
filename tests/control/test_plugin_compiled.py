"""Compiled plugins (control/plugin_compiled.py, experiment/plugin_loop.py): a controller
from outside the package whose tick runs inside the compiled loop.

examples/my_compiled_controller.py is examples/my_controller.py's gravity-compensated PD
written as numba functions; the two give the same rows, byte for byte (the same float
operations in the same order, as the built-in PD and a Python PD do in test_loop.py).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import cli, cli_process

import puma_contact
from puma_contact.experiment.loop import Experiment
from puma_contact.experiment.ticks import run_ticks
from puma_contact.plugins import register_controller
from puma_contact.recording.readback import read_recording
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import resolve

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
COMPILED = EXAMPLES / "my_compiled_controller.py"
GRAVITY = "st.gravity[i] = nom.G[i]"  # the line of the example an edit changes
COMPILE_TIMEOUT = 900.0  # a first compile of the specialised loop, with both cores busy
# One pytest-xdist worker runs them all, one after another: the first compiles the plugin's
# loop, the later ones find it in this process or in the disk cache (only the edited plugin
# compiles again; the broken ones stop at typing), where two workers would each compile it
# at once.
pytestmark = pytest.mark.xdist_group("compiled-plugin")


def load(path: Path, name: str):  # type: ignore[no-untyped-def]
    """The module at `path`, imported as `name` (the examples are not installed)."""
    sys.path.insert(0, str(EXAMPLES))  # my_compiled_controller's own `from my_controller import`
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def site_env(site: Path, source: str) -> dict:
    """A site folder holding the compiled example (as `source`) and the metadata
    `pip install ./examples` would write, put on PYTHONPATH."""
    site.mkdir(exist_ok=True)
    (site / "my_compiled_controller.py").write_text(source)
    info = site / "my_controller-0.1.0.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controller\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(
        "[puma_contact.controllers]\ngravity_pd_compiled = my_compiled_controller:GravityPDCompiled\n"
    )
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))


@pytest.fixture(scope="module")
def examples():  # type: ignore[no-untyped-def]
    return load(EXAMPLES / "my_controller.py", "my_controller"), load(COMPILED, "my_compiled_controller")


def test_the_compiled_plugin_gives_the_python_plugins_rows(examples):
    python, compiled = examples
    runs = [
        puma_contact.run(controller=cls, duration=1.0, scenario=3, keep_rows=True)
        for cls in (python.GravityPD, compiled.GravityPDCompiled)
    ]
    assert [r.status for r in runs] == ["completed", "completed"]
    assert runs[0].layout.groups == runs[1].layout.groups
    assert runs[0].rows.tobytes() == runs[1].rows.tobytes()
    assert np.abs(runs[1].arrays()["gravity"]).max() > 1.0


def test_the_compiled_plugin_runs_in_its_own_compiled_loop(examples):
    _, compiled = examples
    name = register_controller(compiled.GravityPDCompiled)
    exp = Experiment(resolve(scenario=1, overrides={"controller": name, "duration": 0.1}))
    assert exp._run_ticks is not run_ticks  # not the Python path, nor the built-ins' loop
    assert exp.simulate().status == "completed"
    assert exp._run_ticks.signatures  # compiled (or loaded) for the plugin's own types


def test_the_compiled_plugin_runs_through_run_and_compare(tmp_path):
    env = site_env(tmp_path / "site", COMPILED.read_text())
    run = cli_process(
        "run", "--controller", "gravity_pd_compiled", "--duration", "0.5", "--set", "d_scale=0", "--out", "g.mcap",
        cwd=tmp_path, env=env, timeout=COMPILE_TIMEOUT,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    a = read_recording(tmp_path / "g.mcap").arrays()
    nominal = NominalModel()
    nominal.update(a["q"][100], a["qd"][100])
    assert np.allclose(a["gravity"][100], nominal.G, rtol=1e-9, atol=1e-9)  # the plugin's term, recorded
    compare = cli_process(
        "compare", "--no-figures", "--controllers", "gravity_pd_compiled,pd", "--scenarios", "1", "--duration", "0.3",
        "--jobs", "2", "--out", "c", cwd=tmp_path, env=env, timeout=COMPILE_TIMEOUT,
    )  # fmt: skip
    assert compare.returncode == 0, compare.stderr
    assert "| gravity_pd_compiled |" in (tmp_path / "c" / "table.md").read_text()


BROKEN = {  # each: the edits of the example's source, (old, new)
    # compute takes one argument too few
    "signature": [("def compute(fns, nom, par, st, q, qd, force, q_d, qd_d, qdd_d, tcp_d, force_d, out):",
                   "def compute(fns, nom, par, st, q, qd, force, q_d, qd_d, qdd_d, tcp_d, force_d):")],
    # a field its params do not have: a typing error
    "typing": [("-par.pd_kp * b.x1_err[i]", "-par.no_such_gain * b.x1_err[i]")],
    # a plain Python function where an njit one belongs
    "python": [("compute, advance, internals\n", "compute, advance, internals.py_func\n")],
    # a global list: it types, and numba refuses it only in a pass after the typing
    "global_list": [("INTERNALS = SHARED_INTERNALS", "GAINS = [1.0, 1.0, 1.0]\nINTERNALS = SHARED_INTERNALS"),
                    (GRAVITY + "\n", GRAVITY + " * GAINS[i]\n")],
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_compiled_function_that_does_not_compile_is_one_line_and_exit_2(tmp_path, case):
    source = COMPILED.read_text()
    for old, new in BROKEN[case]:
        assert source.count(old) == 1, old
        source = source.replace(old, new)
    (tmp_path / f"broken_{case}.py").write_text(source)
    module = load(tmp_path / f"broken_{case}.py", f"broken_{case}")
    name = register_controller(module.GravityPDCompiled, f"broken_{case}")
    proc = cli("run", "--controller", name, "--duration", "0.1", "--out", "b.mcap", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"puma-contact: error: controller {name}: "), proc.stderr
    assert not (tmp_path / "b.mcap").exists()


def test_an_edited_plugin_compiles_again(tmp_path):
    """The specialised loop's cache is keyed by the plugin's source: after an edit, the run
    records the edited law, not the cached one."""
    source = COMPILED.read_text()
    assert GRAVITY in source
    site = tmp_path / "site"
    env = site_env(site, source)

    def gravity_ratio() -> float:
        proc = cli_process(
            "run", "--controller", "gravity_pd_compiled", "--duration", "0.2", "--set", "d_scale=0", "--out", "g.mcap",
            "--force", cwd=tmp_path, env=env, timeout=COMPILE_TIMEOUT,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        a = read_recording(tmp_path / "g.mcap").arrays()
        nominal = NominalModel()
        nominal.update(a["q"][100], a["qd"][100])
        return float(a["gravity"][100][1] / nominal.G[1])

    assert gravity_ratio() == pytest.approx(1.0, rel=1e-9)
    (site / "my_compiled_controller.py").write_text(source.replace(GRAVITY, "st.gravity[i] = 0.5 * nom.G[i]"))
    assert gravity_ratio() == pytest.approx(0.5, rel=1e-9)
