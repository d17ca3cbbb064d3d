"""Issue 25: the third reliability round. Real processes, real files, real sockets on
loopback; each test failed on the code before its fix (see the issue's closing note)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli, cli_process
from mcap_files import chunk_data_span

import puma_contact
from puma_contact.robot.resources import assets_dir, experiments_dir

EXIT_USAGE = 2

# ============================================================ 2-4. numba's cache of compiled code

# Two compiled functions in two files of the package, the first calling the second: the
# shape of the loop calling saturation.py, at a compile of a second.
_CALLER = """from numba import njit

from puma_contact.probe_callee import value


@njit(cache=True)
def probe() -> float:
    return value()
"""
_CALLEE = """from numba import njit


@njit(cache=True)
def value() -> float:
    return {value}
"""
_PROBE = "from puma_contact.probe_caller import probe; print(probe())"


@pytest.fixture
def installed(tmp_path) -> Path:
    return _install(tmp_path)


def _install(tmp_path: Path) -> Path:
    """A copy of the package laid out as a wheel installs it (data inside), plus the probe."""
    site = tmp_path / "site"
    package = site / "puma_contact"
    shutil.copytree(Path(puma_contact.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    # An installed wheel carries its data folders inside the package already; a checkout has them beside it.
    shutil.copytree(assets_dir(), package / "assets", dirs_exist_ok=True)
    shutil.copytree(experiments_dir(), package / "experiments", dirs_exist_ok=True)
    (package / "probe_caller.py").write_text(_CALLER)
    (package / "probe_callee.py").write_text(_CALLEE.format(value=1.0))
    return site


def python(site: Path, code: str, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_") and k != "XDG_CACHE_HOME"}
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**clean, "PYTHONPATH": str(site), **env},
        capture_output=True,
        text=True,
        timeout=120,
        cwd=site,
    )


def test_an_edited_callee_never_runs_old_code_from_numba_cache_dir(installed, tmp_path):
    """Item 4: with NUMBA_CACHE_DIR, editing only the callee's file once ran the old code."""
    cache = str(tmp_path / "cache")
    first = python(installed, _PROBE, NUMBA_CACHE_DIR=cache)
    assert first.stdout.strip() == "1.0", first.stderr
    (installed / "puma_contact" / "probe_callee.py").write_text(_CALLEE.format(value=2.0))
    second = python(installed, _PROBE, NUMBA_CACHE_DIR=cache)
    assert second.stdout.strip() == "2.0", second.stderr


def test_a_plain_module_that_compiled_code_imports_is_in_the_key(installed, tmp_path):
    """The key covers what numba modules import, not only the numba modules themselves."""
    cache = str(tmp_path / "cache")
    package = installed / "puma_contact"
    (package / "probe_value.py").write_text("VALUE = 1.0\n")
    (package / "probe_callee.py").write_text(
        _CALLEE.format(value="VALUE").replace("from numba", "from puma_contact.probe_value import VALUE\nfrom numba")
    )
    assert python(installed, _PROBE, NUMBA_CACHE_DIR=cache).stdout.strip() == "1.0"
    (package / "probe_value.py").write_text("VALUE = 2.0\n")
    second = python(installed, _PROBE, NUMBA_CACHE_DIR=cache)
    assert second.stdout.strip() == "2.0", second.stderr


def test_an_edit_outside_the_compiled_code_keeps_its_cache(installed, tmp_path):
    """Editing the command line (which no compiled function reaches) must not cost a compile."""
    cache = tmp_path / "cache"
    assert python(installed, _PROBE, NUMBA_CACHE_DIR=str(cache)).stdout.strip() == "1.0"
    before = sorted(p.name for p in cache.iterdir())
    cli = installed / "puma_contact" / "cli" / "__init__.py"
    cli.write_text(cli.read_text() + "\n# an edit\n")
    assert python(installed, _PROBE, NUMBA_CACHE_DIR=str(cache)).stdout.strip() == "1.0"
    assert sorted(p.name for p in cache.iterdir()) == before


@pytest.fixture(scope="module")
def compiled_probe(tmp_path_factory) -> tuple[Path, Path]:
    """One installed copy whose probe is compiled into a cache folder, shared by the damage
    cases: each damages a copy of that folder (numba finds an entry by the source's path and
    stamp, both the same here), so that each case compiles once, not twice."""
    folder = tmp_path_factory.mktemp("probe")
    site, cache = _install(folder), folder / "cache"
    assert python(site, _PROBE, NUMBA_CACHE_DIR=str(cache)).stdout.strip() == "1.0"
    return site, cache


@pytest.mark.parametrize("damage", ["truncated", "zeroed", "garbled", "empty"])
@pytest.mark.parametrize("suffix", [".nbi", ".nbc"])
def test_a_damaged_cache_entry_is_compiled_again_with_one_line(compiled_probe, tmp_path, damage, suffix):
    """Item 3: a damaged .nbi or .nbc once raised UnpicklingError or EOFError in every run."""
    installed, compiled = compiled_probe
    cache = tmp_path / "cache"
    shutil.copytree(compiled, cache)
    files = sorted(cache.rglob(f"probe_caller.probe-*{suffix}"))
    assert files, sorted(cache.rglob("*"))
    for path in files:
        data = path.read_bytes()
        path.write_bytes(
            {
                "truncated": data[: len(data) // 2],
                "zeroed": bytes(len(data)),
                "garbled": bytes(b ^ 0x5A for b in data),
                "empty": b"",
            }[damage]
        )
    again = python(installed, _PROBE, NUMBA_CACHE_DIR=str(cache))
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip() == "1.0"
    assert "Traceback" not in again.stderr
    lines = again.stderr.strip().splitlines()
    assert len(lines) == 1 and "damaged compile cache" in lines[0], again.stderr
    healed = python(installed, _PROBE, NUMBA_CACHE_DIR=str(cache))  # the entry was written anew
    assert (healed.stdout.strip(), healed.stderr) == ("1.0", "")


def _mount_read_only(folder: Path) -> None:
    proc = subprocess.run(["mount", "--bind", str(folder), str(folder)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"no bind mount here ({proc.stderr.strip()})")
    subprocess.run(["mount", "-o", "remount,bind,ro", str(folder)], check=True)


@pytest.fixture
def read_only(installed, tmp_path):
    """The installed copy and a HOME, both on read-only mounts (root ignores file modes)."""
    home = tmp_path / "home"
    home.mkdir()
    mounted = []
    try:
        for folder in (installed, home):
            _mount_read_only(folder)
            mounted.append(folder)
        yield installed, home
    finally:
        for folder in mounted:
            subprocess.run(["umount", "-l", str(folder)], check=False)


def test_a_read_only_install_with_unwritable_home_still_runs(read_only, tmp_path):
    """Item 2: 'cannot cache function ...: no locator available' at import, for every command."""
    site, home = read_only
    env = {"HOME": str(home), "TMPDIR": str(tmp_path)}
    for command in ("--version", "settings"):
        proc = python(site, f"import sys; from puma_contact.cli import main; sys.exit(main([{command!r}]))", **env)
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr == "", proc.stderr
    proc = python(site, _PROBE, **env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "1.0"
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"using {tmp_path}" in lines[0], proc.stderr


# ============================================================ 1. a Foxglove client that reads nothing

# Subscribes to every channel with a 1 KiB receive buffer, says so, and then (SIGSTOPped by
# the test) reads nothing more: the server's sends to it block.
_STALLED_CLIENT = """
import asyncio, json, socket, sys, time
import websockets

async def main(port, ready):
    deadline = time.monotonic() + 120
    while True:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
        try:
            sock.connect(("127.0.0.1", port))
            break
        except OSError:
            sock.close()
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)
    ws = await websockets.connect(
        f"ws://127.0.0.1:{port}",
        sock=sock,
        subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
        max_size=None,
        max_queue=1,
    )
    while True:
        frame = await ws.recv()
        msg = json.loads(frame) if isinstance(frame, str) else {}
        if msg.get("op") == "advertise":
            ids = [c["id"] for c in msg["channels"]]
            subs = [{"id": i, "channelId": i} for i in ids]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            open(ready, "w").close()
            await asyncio.sleep(3600)

asyncio.run(main(int(sys.argv[1]), sys.argv[2]))
"""


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(predicate, timeout: float, what: str) -> None:
    import time

    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def test_a_foxglove_client_that_reads_nothing_cannot_hold_the_process(tmp_path):
    """Item 1: the run finished, but the server's stop waited on the client forever: no
    summary, and SIGINT or SIGTERM did nothing."""
    import signal

    port, ready = _free_port(), tmp_path / "subscribed"
    run = subprocess.Popen(
        [sys.executable, "-m", "puma_contact", "run", "--duration", "30", "--set", "d_scale=0"]
        + ["--foxglove-serve", str(port), "--out", str(tmp_path / "run.mcap")],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    client = subprocess.Popen([sys.executable, "-c", _STALLED_CLIENT, str(port), str(ready)], start_new_session=True)
    try:
        _wait_for(lambda: ready.exists() or run.poll() is not None, 120, "the client to subscribe")
        client.send_signal(signal.SIGSTOP)
        out, err = run.communicate(timeout=180)
    finally:
        for proc in (run, client):
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)
                proc.kill()
                proc.wait()
    assert run.returncode == 0, err
    assert "verdict:" in out and "recording:" in out, out
    assert "Traceback" not in err, err


# ============================================================ 5-6. grid rows that lie


def _small_files() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (1500 * 512, 1500 * 512))  # `ulimit -f 1500`


def test_a_grid_whose_recordings_cannot_be_written_tables_no_metrics_and_exits_3(tmp_path):
    """Item 5: both rows said 'fault, writing the recording failed', the table showed the
    fragment's I_RSE and 'contact lost: no', and the exit was 0."""
    out = tmp_path / "gf"
    proc = cli_process(
        "compare", "--controllers", "pd", "--scenarios", "1", "--duration", "3", "--set", "d_scale=0",
        "--jobs", "1", "--out", str(out), cwd=tmp_path, preexec_fn=_small_files, timeout=300)  # fmt: skip
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    table = (out / "table.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| pd | failed: writing the recording failed"))
    assert row
    diagnostics = next(line for line in table.splitlines() if line.startswith("| pd | 1 | failed"))
    assert set(diagnostics.split("|")[4:-1]) == {" n/a "}, diagnostics
    import csv

    with (out / "results.csv").open() as f:
        (result,) = list(csv.DictReader(f))
    assert result["status"] == "failed" and result["i_rse"] == "nan"


def test_a_run_within_the_grace_time_does_not_claim_contact_held(tmp_path):
    """Item 6: `run --duration 0.5` said 'contact: held' and 'verdict: contact held', and
    grids tabled contact_lost=False."""
    run = cli("run", "--duration", "0.5", "--out", str(tmp_path / "short.mcap"), cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "contact: not assessed" in run.stdout, run.stdout
    assert "held" not in run.stdout
    grid = cli(
        "compare", "--no-figures", "--controllers", "pd", "--scenarios", "1", "--duration", "0.5", "--jobs", "1",
        "--out", str(tmp_path / "grid"), cwd=tmp_path)  # fmt: skip
    assert grid.returncode == 0, grid.stderr
    diagnostics = next(
        line for line in (tmp_path / "grid" / "table.md").read_text().splitlines() if line.startswith("| pd | 1 |")
    )
    from puma_contact.grid.compare import DIAGNOSTICS

    column = 4 + [key for key, _ in DIAGNOSTICS].index("contact_lost")  # after controller, scenario, status
    assert diagnostics.split("|")[column].strip() == "not assessed", diagnostics


# ============================================================ 8. --rerun-serve on a port in use


@pytest.mark.parametrize("wait", [False, True])
def test_rerun_serve_on_a_port_in_use_is_one_line_and_exit_2(tmp_path, wait):
    """Item 8: it printed the join URL, logged 'Address already in use' and exited 0 (with
    --rerun-serve-wait it waited forever)."""
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        args = ["run", "--duration", "0.1", "--rerun-serve", str(port), "--out", str(tmp_path / "x.mcap")]
        proc = cli_process(*args, *(["--rerun-serve-wait"] if wait else []), cwd=tmp_path, timeout=120)
    assert proc.returncode == EXIT_USAGE, (proc.stdout, proc.stderr)
    assert proc.stderr.strip().splitlines() == [
        f"puma-contact: error: --rerun-serve {port}: cannot serve on 127.0.0.1:{port} (Address already in use)"
    ]
    assert not (tmp_path / "x.mcap").exists()


# ============================================================ 7. flipped bits in a chunk


@pytest.mark.parametrize("where", [0.2, 0.4, 0.6, 0.8])
def test_a_flipped_bit_in_a_chunk_is_one_line_and_exit_2(short_recording, tmp_path, where):
    """Item 7: 3 of 4 single-bit flips replayed as 'run completed', exit 0, changed values."""
    from puma_contact.recording.readback import RecordingError, read_recording

    data = bytearray(short_recording.read_bytes())
    start, size = chunk_data_span(bytes(data))
    data[start + int(where * size)] ^= 0x10
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="damaged"):
        read_recording(damaged)
    proc = cli_process("replay", str(damaged), "--save", str(tmp_path / "out.rrd"), cwd=tmp_path, timeout=120)
    assert proc.returncode == EXIT_USAGE, (proc.stdout, proc.stderr)
    (line,) = proc.stderr.strip().splitlines()
    assert "damaged" in line and "Traceback" not in proc.stderr
    assert not (tmp_path / "out.rrd").exists()


# ============================================================ 10-11. plugins that fail or are slow

_PLUGINS = """
import os, signal
import numpy as np
from puma_contact.control.base import HybridController


class Base(HybridController):
    def position_law(self, meas, ref):
        return -100.0 * self.x1_err - 10.0 * self.x1_err_rate


class RaisesInInit(Base):
    def __init__(self, settings):
        raise RuntimeError("boom in init")


class RaisesInCompute(Base):
    def compute(self, meas, ref):
        raise RuntimeError("boom in compute")


class WrongShape(Base):
    def compute(self, meas, ref):
        return np.zeros(4)


class Scalar(Base):
    def compute(self, meas, ref):
        return 1.0


class BadInternals(Base):
    def internals(self):
        return np.zeros(2)


class RaisesInReset(Base):
    def reset(self):
        raise RuntimeError("boom in reset")


class StopsItself(Base):
    # SIGINT to its own process at the 10th tick: the run must end at the next tick
    calls = 0

    def compute(self, meas, ref):
        StopsItself.calls += 1
        if StopsItself.calls == 10:
            os.kill(os.getpid(), signal.SIGINT)
        return super().compute(meas, ref)
"""
_ENTRY_POINTS = {
    "raises_init": "bad_plugins:RaisesInInit",
    "no_such_class": "bad_plugins:NoSuchClass",
    "no_such_module": "no_such_module_here:Controller",
    "raises_compute": "bad_plugins:RaisesInCompute",
    "wrong_shape": "bad_plugins:WrongShape",
    "scalar": "bad_plugins:Scalar",
    "bad_internals": "bad_plugins:BadInternals",
    "stops_itself": "bad_plugins:StopsItself",
    "raises_reset": "bad_plugins:RaisesInReset",
}


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> dict:
    site = tmp_path_factory.mktemp("plugins")
    (site / "bad_plugins.py").write_text(_PLUGINS)
    info = site / "bad_plugins-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-plugins\nVersion: 0.1.0\n")
    lines = "".join(f"{name} = {target}\n" for name, target in _ENTRY_POINTS.items())
    (info / "entry_points.txt").write_text(f"[puma_contact.controllers]\n{lines}")
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))


def _plugin_run(name: str, folder: Path, env: dict) -> subprocess.CompletedProcess:
    args = ["run", "--controller", name, "--duration", "0.5", "--set", "d_scale=0", "--out", str(folder / "p.mcap")]
    return cli_process(*args, cwd=folder, env=env, timeout=120)


@pytest.mark.parametrize(
    "name, code, needle",
    [
        ("raises_init", 2, "cannot be built (RuntimeError: boom in init)"),
        ("no_such_class", 2, "cannot be loaded (AttributeError"),
        ("no_such_module", 2, "cannot be loaded (ModuleNotFoundError"),
        ("raises_compute", 3, "(RuntimeError: boom in compute)"),
        ("wrong_shape", 3, "returned shape (4,), expected (3,)"),
        ("scalar", 3, "returned shape (), expected (3,)"),
        ("bad_internals", 3, "internals() returned shape (2,)"),
    ],
)
def test_a_failing_plugin_is_one_line_naming_it(plugin_site, tmp_path, name, code, needle):
    """Item 10: a 25-35 line traceback and exit 1."""
    proc = _plugin_run(name, tmp_path, plugin_site)
    assert proc.returncode == code, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stdout + proc.stderr
    text = proc.stderr if code == 2 else proc.stdout
    line = next(line for line in text.splitlines() if needle in line)
    assert name in line, line
    if code == 2:
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert not (tmp_path / "p.mcap").exists()
    else:
        from puma_contact.recording.readback import read_recording

        status = read_recording(tmp_path / "p.mcap").status
        assert status["status"] == "fault" and "Traceback (most recent call last)" in status["traceback"]


def test_a_python_controller_stops_at_the_next_tick(plugin_site, tmp_path):
    """Item 11: the Python path looked for a stop once per 1000-tick chunk."""
    from puma_contact.recording.readback import read_recording

    proc = _plugin_run("stops_itself", tmp_path, plugin_site)
    assert proc.returncode == 130, (proc.stdout, proc.stderr)
    status = read_recording(tmp_path / "p.mcap").status
    assert status["status"] == "interrupted" and status["ticks"] <= 11, status


# ============================================================ 9. Dask keeps the first error


def test_a_failing_run_on_dask_keeps_its_own_error(plugin_site, tmp_path):
    """Item 9: the retry met the first attempt's recording, and 'the file exists' replaced
    RuntimeError('boom ...') as the reason."""
    pytest.importorskip("dask.distributed")
    out = tmp_path / "grid"
    args = ["compare", "--controllers", "raises_reset", "--scenarios", "1", "--duration", "0.2"]
    args += ["--backend", "dask", "--scheduler", "local:1", "--out", str(out)]
    proc = cli_process(*args, cwd=tmp_path, env=plugin_site, timeout=300)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    import csv

    with (out / "results.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["status"] == "lost" and "boom in reset" in row["reason"], row


# ============================================================ 12. a signal during the first compile


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_during_the_first_compile_stops_it(tmp_path, sig, code):
    """Item 12: the stop waited for the whole compile (SIGINT 15 s in exited 35 s later)."""
    import signal
    import time

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))  # a first compile
    args = ["run", "--duration", "0.1", "--set", "d_scale=0", "--out", str(tmp_path / "x.mcap")]
    proc = subprocess.Popen(
        [sys.executable, "-m", "puma_contact", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        line = ""
        end = time.monotonic() + 120
        while "compiling the control loop" not in line and time.monotonic() < end:
            line = proc.stderr.readline()
        assert "compiling the control loop" in line
        proc.send_signal(getattr(signal, sig))
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, (out, err)
    assert "compiled in" not in err and "Traceback" not in err, err
    assert f"status: interrupted ({sig} during the compile)" in out, out


# ============================================================ 14. smaller points


def test_one_completed_run_of_several_has_no_spread():
    """Item 14: a cell with one completed run of several showed '17.7 ± 0'."""
    from puma_contact.grid.compare import DIAGNOSTICS, compare_table

    def row(status: str, value: float) -> dict:
        metrics = {key: value for key, _ in DIAGNOSTICS}
        return dict(metrics, controller="pd", scenario=1, status=status, reason="", contact_lost=False)

    table = compare_table([row("completed", 17.7), row("fault", 3.0)], "test")
    line = next(line for line in table.splitlines() if line.startswith("| pd | 17.7"))
    assert "±" not in line and "(1 of 2 failed)" in line, line


def test_out_in_a_missing_folder_says_it_creates_it(tmp_path):
    """Item 14: `--out /nonexistent/x.mcap` created the folders silently."""
    target = tmp_path / "new" / "deeper" / "x.mcap"
    proc = cli("run", "--duration", "0.1", "--set", "d_scale=0", "--out", str(target), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"created the folder {target.parent} for --out" in proc.stdout


# ============================================================ 14. MuJoCo's log file


def test_a_mujoco_warning_writes_no_log_file_into_the_users_folder(tmp_path):
    """MuJoCo appends each warning to MUJOCO_LOG.TXT in the current folder by default; the run
    reports it as its fault instead."""
    args = ["run", "--controller", "pd", "--set", "torque_limit=[1e11,1e11,1e11]", "--set", "pd.kp=1e13"]
    proc = cli_process(*args, "--duration", "0.5", "--out", "w.mcap", cwd=tmp_path)
    assert proc.returncode == 3 and "MuJoCo warning: bad ctrl" in proc.stdout, proc.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.mcap"]
