"""Compile the control loop once, before any test and before pytest-xdist starts its workers:
numba caches it on disk, so the workers and the CLI runs that tests start as subprocesses
(with time limits) find it compiled, and no two processes compile it at the same time."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

import pytest


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: the controller compiled it already
        return
    compile_once()


def compile_once() -> None:
    """The compiled loop, and beside it, in a process of its own, the Python path (a Python
    controller's ticks, experiment/loop.py `TickByTick`) with a built-in controller called
    from Python, at one and at two physics steps per tick: on a cold cache each of the last
    two compiled for about a minute in the first test that needed it, in both workers at
    once (the env, the plugins, the reference checks). The two compiles share no function
    that takes long, so the second core takes one of them."""
    from puma_contact.experiment.loop import Experiment
    from puma_contact.settings import resolve

    python_path = subprocess.Popen(
        [sys.executable, "-c", "import conftest; conftest.compile_python_path()"], cwd=Path(__file__).parent
    )
    try:
        Experiment(resolve(overrides={"duration": 0.001})).simulate()
    finally:
        if python_path.wait() != 0:
            raise RuntimeError(f"the Python path's compile exited with {python_path.returncode}")


def compile_python_path() -> None:
    """The Python path's compiled functions, at one and at two physics steps per tick."""
    from puma_contact.experiment.env import ContactEnv

    for extra in ({}, {"dt": 0.0005, "scenario": 3}):
        env = ContactEnv(controller="pd", overrides={"duration": 0.002, **extra})
        env.reset()
        env.step(None)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """A module's tests that use one of its module-scoped fixtures (a real compare, a grid, a
    recording) run in one pytest-xdist worker (--dist loadgroup), so that the fixture is made
    once rather than once in each worker. A test that names a group of its own keeps it."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None or item.get_closest_marker("xdist_group"):
            continue
        if any(defs[-1].scope == "module" for defs in info.name2fixturedefs.values() if defs):
            item.add_marker(pytest.mark.xdist_group(f"module-{item.nodeid.split('::')[0]}"))


# ------------------------------------------------------------------ the command line, for tests
# Tests import these two (`from conftest import cli, cli_process`): `cli` runs the command
# in this process, which saves the second of imports and cache loading that each subprocess
# pays; `cli_process` is for what needs a process of its own: an environment variable read
# at import, a signal, a kill, an exit that skips Python's own shutdown, the program's start.


def cli(*args: str, cwd: str | Path | None = None) -> subprocess.CompletedProcess:
    """`puma-contact ARGS` run in this process: its exit code, and all that was written to
    file descriptors 1 and 2 meanwhile (its worker processes' output too). An exception that
    escapes the command is a traceback on stderr and exit 1, as in a process of its own."""
    from puma_contact import cli as command_line
    from puma_contact._runtime import early as _early
    from puma_contact.interfaces import StopRequest

    argv = [str(a) for a in args]
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    here = os.getcwd()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
        streams = sys.stdout, sys.stderr
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        sys.stdout = open(1, "w", buffering=1, closefd=False)
        sys.stderr = open(2, "w", buffering=1, closefd=False)
        try:
            os.chdir(cwd or here)
            code = command_line.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.close()
            sys.stderr.close()
            sys.stdout, sys.stderr = streams
            for fd, copy in zip((1, 2), saved, strict=True):
                os.dup2(copy, fd)
                os.close(copy)
            os.chdir(here)
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            StopRequest.signal_name = None
            _early.NOTED.clear()
        out.seek(0)
        err.seek(0)
        stdout, stderr = (f.read().decode(errors="replace") for f in (out, err))
    return subprocess.CompletedProcess(["puma-contact", *argv], code, stdout, stderr)


def cli_process(
    *args: str,
    cwd: str | Path | None = None,
    env: dict | None = None,
    timeout: float = 180.0,
    preexec_fn: Any = None,
) -> subprocess.CompletedProcess:
    """`python -m puma_contact ARGS` in a process of its own (preexec_fn: a limit set in it, such
    as a file-size rlimit)."""
    return subprocess.run(
        [sys.executable, "-m", "puma_contact", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=preexec_fn,
    )


# ------------------------------------------------------------------ offscreen rendering


@functools.cache
def _gl_problem() -> str | None:
    from puma_contact.recording.video import gl_backend
    from puma_contact.settings import SettingsError

    try:
        gl_backend()
    except SettingsError as exc:
        return str(exc)
    return None


@pytest.fixture(scope="module")
def short_recording(tmp_path_factory) -> Path:
    """A finished 0.3 s recording (no mismatched disturbance), made once per module, for the
    tests that damage or cut copies of it."""
    folder = tmp_path_factory.mktemp("short")
    proc = cli("run", "--duration", "0.3", "--set", "d_scale=0", "--out", str(folder / "run.mcap"), cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "run.mcap"


@pytest.fixture
def needs_gl() -> None:
    """For tests that draw frames. A machine without a headless GL driver (a fresh one may have
    none) skips them, saying what to install; with PUMA_CONTACT_REQUIRE_GL=1, as in CI, whose
    .ci/run installs the drivers, they fail instead."""
    problem = _gl_problem()
    if problem is not None:
        if os.environ.get("PUMA_CONTACT_REQUIRE_GL") == "1":
            pytest.fail(problem)
        pytest.skip(problem)


@pytest.fixture(autouse=True)
def _plugin_registry():
    """Controllers a test registers in this process (`register_controller`, a class given to
    `run`) end with it: the registry is process-wide, and the next test in the worker would
    see them in every list of controllers."""
    from puma_contact import plugins

    saved = dict(plugins._registered)
    yield
    plugins._registered.clear()
    plugins._registered.update(saved)
