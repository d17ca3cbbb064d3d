"""Issue 13, classes 1-3 and 6-9: outputs that two writers never share, --resume that trusts
only what it checked, a real full disk (a small tmpfs), one line instead of a traceback,
damaged recordings, bad input that leaves nothing behind, sweeps the grid would mislabel.

Every test drives the real CLI: in a process of its own, or, where only the exit code, the
line and the files are checked, in the test's process (`conftest.cli`)."""

from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import subprocess
import time
import warnings
from pathlib import Path

import pytest
from conftest import cli, cli_process
from mcap_files import rewrite
from processes import EXIT_FAULT, EXIT_USAGE, all_at_once, finish, one_error_line, rejected, start, wait_for

from puma_contact.recording.readback import RecordingError, read_recording
from puma_contact.recording.recorder import STATUS_TOPIC
from puma_contact.settings import resolve


def wait_growing(path: Path, timeout: float = 60.0) -> None:
    """Until more than two blocks of a PD run are on disk (about 0.63 MB each): the first
    block is then flushed whole."""
    wait_for(lambda: path.exists() and path.stat().st_size > 1_500_000, timeout, f"{path} to grow")


@pytest.fixture
def tmpfs(tmp_path):
    """mount(size, ro=False) -> a real small tmpfs folder, unmounted afterwards."""
    mounted = []

    def mount(size: str, ro: bool = False) -> Path:
        folder = tmp_path / f"disk{len(mounted)}"
        folder.mkdir()
        proc = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}" + (",ro" if ro else ""), "tmpfs", str(folder)],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            pytest.skip(f"no tmpfs mount here ({proc.stderr.strip()})")
        mounted.append(folder)
        return folder

    yield mount
    for folder in mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fill(folder: Path) -> None:
    """Take every free byte of the disk, as another process would."""
    fd = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, b"\0" * 65536)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


# ==================================================================== 1. two writers, one file


def test_two_writers_of_one_file_one_gets_exit_2(tmp_path):
    runs = ("run", "--controller", "pd", "--duration", "0.5")
    procs = all_at_once(
        [
            (*runs, "--out", "same.mcap"),
            (*runs, "--out", "same.mcap"),
            (*runs, "--out", "a.mcap", "--rerun-save", "same.rrd"),
            (*runs, "--out", "b.mcap", "--rerun-save", "same.rrd"),
        ],
        tmp_path,
    )
    for pair, path in ((procs[:2], "same.mcap"), (procs[2:], "same.rrd")):
        assert sorted(p.returncode for p in pair) == [0, EXIT_USAGE], [(p.stdout, p.stderr) for p in pair]
        loser = next(p for p in pair if p.returncode == EXIT_USAGE)
        assert path in one_error_line(loser) and "exists" in one_error_line(loser)
    rec = read_recording(tmp_path / "same.mcap")
    assert rec.complete and len(rec.rows) == 500
    # The loser of the .rrd claim left no recording of its own behind.
    assert sorted(p.name for p in tmp_path.iterdir()) in (
        ["a.mcap", "same.mcap", "same.rrd"],
        ["b.mcap", "same.mcap", "same.rrd"],
    )


def test_force_replaces_a_recording_atomically(tmp_path):
    assert cli("run", "--controller", "pd", "--duration", "0.3", "--out", "x.mcap", cwd=tmp_path).returncode == 0
    path = tmp_path / "x.mcap"
    old = path.read_bytes()
    with path.open("rb") as reader:  # a reader of the old file keeps all of it
        again = cli("run", "--controller", "smc", "--duration", "0.2", "--out", "x.mcap", "--force", cwd=tmp_path)
        assert again.returncode == 0, again.stderr
        assert reader.read() == old
    rec = read_recording(path)
    assert rec.complete and len(rec.rows) == 200 and rec.settings["controller"] == "smc"
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.mcap"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("values", ["0.5,0.5", "1,1.0"])
def test_sweep_refuses_two_cells_of_one_run(tmp_path, values):
    proc = cli(
        "sweep",
        "--param",
        "d_scale",
        "--values",
        values,
        "--controllers",
        "pd",
        "--duration",
        "0.2",
        "--out",
        "g",
        cwd=tmp_path,
    )
    rejected(proc, "--values", "same run")
    assert list(tmp_path.iterdir()) == []


def test_junit_report_is_never_overwritten_and_checked_before_the_runs(tmp_path):
    (tmp_path / "r.xml").write_text("old report\n")
    proc = cli("smoke", "--duration", "0.2", "--junit", "r.xml", cwd=tmp_path)
    rejected(proc, "r.xml", "exists")
    assert [p.name for p in tmp_path.iterdir()] == ["r.xml"]  # refused before its runs, not after
    assert (tmp_path / "r.xml").read_text() == "old report\n"


# ==================================================================== 2. --resume and --force


GRID = ("compare", "--no-figures", "--controllers", "pd,smc", "--scenarios", "1", "--jobs", "1", "--out", "g")


@pytest.fixture(scope="module")
def finished_grid(tmp_path_factory) -> Path:
    cwd = tmp_path_factory.mktemp("grid")
    proc = cli(*GRID, "--duration", "0.2", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return cwd / "g"


@pytest.fixture
def grid_copy(finished_grid, tmp_path) -> Path:
    """A copy of a finished 0.2 s grid at tmp_path/g (the tests change it)."""
    shutil.copytree(finished_grid, tmp_path / "g")
    return tmp_path / "g"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.glob("*.mcap")}


def test_resume_with_other_settings_refuses_and_overwrites_nothing(tmp_path, grid_copy):
    before = _snapshot(tmp_path / "g")
    proc = cli(*GRID, "--duration", "0.3", "--resume", cwd=tmp_path)
    rejected(proc, "s1_pd.mcap", "other settings", "--force")
    assert _snapshot(tmp_path / "g") == before


def test_force_then_resume_never_reports_a_replaced_run(tmp_path, grid_copy):
    assert cli(*GRID, "--duration", "0.3", "--force", cwd=tmp_path).returncode == 0
    rows = rows_of(tmp_path / "g" / "results.csv")
    assert len(rows) == 2  # the rows of the replaced runs are gone
    proc = cli(*GRID, "--duration", "0.2", "--resume", cwd=tmp_path)
    rejected(proc, "other settings")
    assert all(len(read_recording(p).rows) == 300 for p in (tmp_path / "g").glob("*.mcap"))


def test_resume_never_trusts_a_row_whose_recording_was_replaced(tmp_path, grid_copy):
    replaced = cli("run", "--controller", "pd", "--duration", "0.3", "--force", "--out", "g/s1_pd.mcap", cwd=tmp_path)
    assert replaced.returncode == 0, replaced.stderr
    rejected(cli(*GRID, "--duration", "0.2", "--resume", cwd=tmp_path), "s1_pd.mcap", "other settings")
    assert len(read_recording(tmp_path / "g" / "s1_pd.mcap").rows) == 300


def test_the_recording_itself_is_claimed_exclusively(tmp_path):
    from puma_contact.experiment.runner import run_recorded
    from puma_contact.recording.outputs import OutputError

    path = tmp_path / "x.mcap"
    path.write_bytes(b"another writer's file")  # created after every check had passed
    with pytest.raises(OutputError, match="exists"):
        run_recorded(resolve(overrides={"controller": "pd", "duration": 0.1}), path)
    assert path.read_bytes() == b"another writer's file"


def test_resume_reruns_a_damaged_recording_and_a_torn_row(tmp_path, grid_copy):
    folder = tmp_path / "g"
    cut = folder / "s1_pd.mcap"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    results = folder / "results.csv"
    text = results.read_text()
    results.write_text(text[: len(text) - 40])  # the last row (smc) torn, as by a killed client
    os.utime(folder / "s1_smc.mcap", ns=(1_000_000_000, 1_000_000_000))
    proc = cli(*GRID, "--duration", "0.2", "--resume", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert read_recording(cut).complete and len(read_recording(cut).rows) == 200
    rows = rows_of(results)
    assert sorted(r["controller"] for r in rows) == ["pd", "smc"]
    assert all(None not in r and None not in r.values() and r["status"] == "completed" for r in rows)
    assert len({r["settings_hash"] for r in rows}) == 2


def test_resume_reruns_a_finished_recording_without_a_status(tmp_path, grid_copy):
    """A recording with its footer but no /run/status (the run never said how it ended) is
    not trusted: --resume runs that cell again, and leaves the other one alone."""
    folder = tmp_path / "g"
    bare = folder / "s1_pd.mcap"
    rewrite(bare, tmp_path / "bare.mcap", message=lambda topic, data: None if topic == STATUS_TOPIC else data)
    os.replace(tmp_path / "bare.mcap", bare)
    assert read_recording(bare).status is None
    other = (folder / "s1_smc.mcap").read_bytes()
    proc = cli(*GRID, "--duration", "0.2", "--resume", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rerun = read_recording(bare)
    assert rerun.complete and rerun.status["status"] == "completed" and len(rerun.rows) == 200
    assert (folder / "s1_smc.mcap").read_bytes() == other
    assert sorted(r["controller"] for r in rows_of(folder / "results.csv")) == ["pd", "smc"]


def test_results_file_without_settings_hash_is_one_line(tmp_path, grid_copy):
    (tmp_path / "g" / "results.csv").write_text("controller,status\npd,completed\n")
    rejected(cli(*GRID, "--duration", "0.2", "--resume", cwd=tmp_path), "results.csv", "settings_hash")


# ==================================================================== 3. a full disk (real tmpfs)


def test_space_estimate_covers_view_rate_and_the_rrd(tmp_path):
    from puma_contact.experiment.runner import recording_bytes

    procs = all_at_once(
        [
            (
                "run",
                "--duration",
                "2",
                "--set",
                f"recording.view_rate={rate}",
                "--out",
                f"v{rate}.mcap",
                "--rerun-save",
                f"v{rate}.rrd",
            )
            for rate in (100, 1000)
        ],
        tmp_path,
    )
    assert [p.returncode for p in procs] == [0, 0], [p.stderr for p in procs]
    for rate in (100, 1000):
        s = resolve(overrides={"duration": 2.0, "recording.view_rate": float(rate)})
        mcap, rrd = (tmp_path / f"v{rate}.mcap").stat().st_size, (tmp_path / f"v{rate}.rrd").stat().st_size
        assert mcap <= recording_bytes(s) < 1.3 * mcap + 1e6, (rate, mcap)
        assert rrd <= recording_bytes(s, rrd=True) < 1.3 * rrd + 1e6, (rate, rrd)


def test_a_disk_too_small_for_view_rate_1000_is_refused_before_the_run(tmpfs):
    disk = tmpfs("8m")
    proc = cli("run", "--duration", "8.5", "--set", "recording.view_rate=1000", "--out", "x.mcap", cwd=disk)
    rejected(proc, "not enough disk space")
    assert list(disk.iterdir()) == []


def test_the_rrd_target_is_checked_for_space(tmpfs, tmp_path):
    disk = tmpfs("2m")
    proc = cli("run", "--duration", "3", "--out", "big.mcap", "--rerun-save", str(disk / "x.rrd"), cwd=tmp_path)
    rejected(proc, "not enough disk space", str(disk))
    assert list(disk.iterdir()) == [] and not (tmp_path / "big.mcap").exists()


@pytest.mark.parametrize("rrd_too", [False, True], ids=["mcap", "mcap+rrd"])
def test_a_disk_filling_during_a_run_ends_it_as_a_fault(tmpfs, rrd_too):
    disk = tmpfs("40m")
    extra = ["--rerun-save", "x.rrd"] if rrd_too else []
    proc = start("run", "--controller", "pd", "--duration", "20", "--out", "x.mcap", *extra, cwd=disk)
    wait_growing(disk / "x.mcap")
    fill(disk)
    done = finish(proc)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == EXIT_FAULT, (done.stdout, done.stderr)
    assert "status: fault (writing the recording failed (No space left on device): recorded to t=" in done.stdout
    assert "recording: x.mcap (partial)" in done.stdout
    rec = read_recording(disk / "x.mcap")  # what was flushed stays readable
    assert 1000 <= len(rec.rows) < 20_000
    if rrd_too:  # a cut .rrd is never left behind
        assert not (disk / "x.rrd").exists() or _rrd_readable(disk / "x.rrd")
    assert [p.name for p in disk.iterdir() if p.name not in ("x.mcap", "x.rrd", "filler")] == []


def test_an_rrd_disk_filling_during_a_run_leaves_no_cut_rrd(tmpfs, tmp_path):
    disk = tmpfs("10m")
    proc = start(
        "run",
        "--controller",
        "pd",
        "--duration",
        "10",
        "--out",
        "x.mcap",
        "--rerun-save",
        str(disk / "x.rrd"),
        cwd=tmp_path,
    )
    wait_growing(tmp_path / "x.mcap")
    wait_for(lambda: (disk / "x.rrd").exists() and (disk / "x.rrd").stat().st_size > 100_000, 60, "the .rrd")
    fill(disk)
    done = finish(proc)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == EXIT_FAULT, (done.stdout, done.stderr)
    assert "x.rrd could not be written" in done.stdout
    assert not (disk / "x.rrd").exists()
    rec = read_recording(tmp_path / "x.mcap")
    assert rec.complete and rec.status["status"] == "fault" and len(rec.rows) == 10_000


def _rrd_readable(path: Path) -> bool:
    from rerun.chunk import RrdReader

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = bool(RrdReader(str(path)).recordings())
    return ok and not any("no footer" in str(w.message) for w in caught)


# ==================================================================== 6. one line, not a traceback


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("rec")
    proc = cli("run", "--duration", "0.3", "--out", "r.mcap", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "r.mcap"


def test_bad_paths_and_sizes_are_one_line(tmp_path, tmpfs, recording):
    ro = tmpfs("100m", ro=True)
    (tmp_path / "dir.mcap").mkdir()
    (tmp_path / "afile").write_text("x")
    long = "n" * 300
    cases = {
        "out-is-a-folder": (("run", "--duration", "0.1", "--out", "dir.mcap"), ["is a folder"]),
        "out-name-too-long": (("run", "--duration", "0.1", "--out", f"{long}.mcap"), ["longer than"]),
        "out-empty": (("run", "--duration", "0.1", "--out", ""), ["--out ''"]),
        "block-ticks": (
            ("run", "--duration", "0.1", "--set", "recording.block_ticks=1000000000"),
            ["recording.block_ticks=1000000000", "allowed 1 to"],
        ),
        "compare-read-only": (("compare", "--duration", "0.1", "--out", str(ro / "g")), ["cannot create"]),
        "compare-read-only-existing": (("compare", "--duration", "0.1", "--out", str(ro)), [str(ro)]),
        "compare-out-is-a-file": (("compare", "--duration", "0.1", "--out", "afile"), ["afile", "is a file"]),
        "replay-read-only": (("replay", str(recording), "--save", str(ro / "x.rrd")), ["not writable"]),
        "replay-missing-folder": (("replay", str(recording), "--save", "nope/x.rrd"), ["does not exist"]),
        "smoke-junit-missing-folder": (("smoke", "--junit", "nope/r.xml"), ["does not exist"]),
        "scheduler-unreachable": (
            (
                "sweep",
                "--param",
                "d_scale",
                "--values",
                "0",
                "--controllers",
                "pd",
                "--duration",
                "0.1",
                "--backend",
                "dask",
                "--scheduler",
                "tcp://127.0.0.1:9",
                "--out",
                "dask",
            ),
            ["--scheduler tcp://127.0.0.1:9", "cannot connect"],
        ),
    }
    started = time.monotonic()
    procs = {name: cli(*args, cwd=tmp_path) for name, (args, _) in cases.items()}
    assert time.monotonic() - started < 60
    for name, (_, needles) in cases.items():
        proc = procs[name]
        assert proc.returncode == EXIT_USAGE, (name, proc.stdout, proc.stderr)
        line = one_error_line(proc)
        assert all(n in line for n in needles), (name, line)
    # The Dask grid made its folder (and lock) before it found the scheduler unreachable.
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != ro.name) in (
        ["afile", "dir.mcap"],
        ["afile", "dask", "dir.mcap"],
    )
    assert list(ro.iterdir()) == []


# ==================================================================== 7. damaged recordings


def _set(group: str, key: str, value: str):
    return lambda name, values: dict(values, **{key: value}) if name == group else values


def _drop(group: str, key: str):
    return lambda name, values: {k: v for k, v in values.items() if k != key} if name == group else values


DAMAGES = {
    "layout-not-json": {"metadata": _set("run", "layout", '[["t", 1], ')},
    "layout-not-groups": {"metadata": _set("run", "layout", '{"t": 1}')},
    "layout-negative-size": {"metadata": _set("run", "layout", '[["t", -5]]')},
    "no-controller": {"metadata": _drop("settings", "controller")},
    "block-ticks-0": {"metadata": _set("settings", "recording.block_ticks", "0")},
    "view-rate-0": {"metadata": _set("settings", "recording.view_rate", "0")},
    "status-not-json": {"message": lambda topic, data: b"{oops" if topic == "/run/status" else data},
    "payload-garbled": {"message": lambda topic, data: data[:9] + b"\xff" + data[10:] if topic == "/force" else data},
    "payload-short": {"message": lambda topic, data: data[:-3] if topic == "/tcp" else data},
    "mjcf-malformed": {"attachment": lambda name, data: b"<mujoco><worldbody><body" if name == "scene.xml" else data},
}


@pytest.fixture(scope="module")
def damaged(recording, tmp_path_factory):
    """Each damaged copy replayed with --save. In this process, as what is checked is the exit
    code, the line and the files, except the malformed MJCF: that one is found after Rerun's
    SDK has started a recording, whose state is process-wide (tests/rerun_helpers.py)."""
    folder = tmp_path_factory.mktemp("damaged")
    for name, how in DAMAGES.items():
        rewrite(recording, folder / f"{name}.mcap", **how)
    return folder, {
        name: (cli_process if name == "mjcf-malformed" else cli)(
            "replay", f"{name}.mcap", "--save", f"{name}.rrd", cwd=folder
        )
        for name in DAMAGES
    }


@pytest.mark.parametrize("name", list(DAMAGES))
def test_a_damaged_recording_is_one_line_and_leaves_no_rrd(damaged, name):
    folder, procs = damaged
    rejected(procs[name], f"{name}.mcap")
    assert not (folder / f"{name}.rrd").exists()
    assert [p.name for p in folder.iterdir() if not p.name.endswith(".mcap")] == []


def test_readback_of_damaged_layouts_and_payloads_is_a_recording_error(damaged):
    folder, _ = damaged
    for name in (
        "layout-not-json",
        "layout-not-groups",
        "layout-negative-size",
        "no-controller",
        "status-not-json",
        "payload-garbled",
        "payload-short",
    ):
        with pytest.raises(RecordingError):
            read_recording(folder / f"{name}.mcap")


def test_replay_is_bounded_by_the_data_not_the_recorded_duration(recording, tmp_path):
    rewrite(recording, tmp_path / "long.mcap", metadata=_set("settings", "duration", "10000000.0"))
    started = time.monotonic()
    proc = cli("replay", "long.mcap", "--save", "long.rrd", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "replayed 300 ticks" in proc.stdout
    assert time.monotonic() - started < 30
    assert (tmp_path / "long.rrd").stat().st_size < 5_000_000


# ==================================================================== 8. bad input leaves no traces


def test_bad_input_creates_no_folder(tmp_path):
    procs = [
        cli(*args, cwd=tmp_path)
        for args in (
            ("run", "--duration", "1e12"),
            ("compare", "--duration", "-1", "--out", "c"),
            ("sweep", "--param", "wall.nope", "--values", "1", "--out", "s"),
            ("sweep", "--param", "d_scale", "--values", "0", "--duration", "1e12", "--out", "s2"),
            ("compare", "--duration", "0.1", "--out", ""),
        )
    ]
    for proc in procs:
        assert proc.returncode == EXIT_USAGE, (proc.args, proc.stderr)
        one_error_line(proc)
    assert list(tmp_path.iterdir()) == []


# ==================================================================== 9. a sweep over what the grid varies


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--param", "controller", "--values", "pd", "--controllers", "smc,backstepping"], "--controllers"),
        (["--param", "disturbance_seed", "--values", "1,2", "--repeat", "2"], "--repeat"),
        (["--param", "scenario", "--values", "1,2", "--scenario", "3"], "give it once"),
        (["--param", "d_scale", "--values", "0,1", "--set", "d_scale=0.5"], "give it once"),
    ],
    ids=["controller", "seed-with-repeat", "scenario-twice", "set-twice"],
)
def test_sweep_refuses_a_parameter_the_grid_already_sets(tmp_path, args, needle):
    proc = cli("sweep", *args, "--duration", "0.2", "--out", "g", cwd=tmp_path)
    rejected(proc, "--param", needle)
    assert list(tmp_path.iterdir()) == []


def test_settings_hash_is_stored_in_the_recording(recording):
    rec = read_recording(recording)
    from puma_contact.recording.recorder import settings_hash
    from puma_contact.settings import unflatten

    assert rec.metadata["run"]["settings_hash"] == settings_hash(unflatten(rec.settings))
    assert json.loads(rec.metadata["settings"]["duration"]) == 0.3
