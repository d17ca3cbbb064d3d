"""One recorded run: experiment + MCAP recorder, closed with the run's final status."""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from puma_contact.experiment.loop import Experiment, RunResult
from puma_contact.recording.outputs import check_new_file, existing_ancestor, free_bytes, open_exclusive
from puma_contact.recording.recorder import McapRecorder
from puma_contact.recording.targets import RerunTargets
from puma_contact.robot.resources import assets_dir
from puma_contact.settings import Settings, SettingsError, recording_settings
from puma_contact.tasks.tasks import desired_path

MJCF_FILES = ("scene.xml", "puma560.xml")
# Bytes per simulated second = BASE + PER_VIEW_HZ * recording.view_rate, about 10 % above
# what 5 s ARHFPC runs wrote (the largest controller record): MCAP 0.718 MB/s at 100 Hz and
# 1.034 MB/s at 1000 Hz, .rrd 0.560 and 0.840 MB/s (tests/test_reliability_files.py checks).
MCAP_BASE, MCAP_PER_VIEW_HZ = 750_000, 400
RRD_BASE, RRD_PER_VIEW_HZ = 600_000, 350
HEADER_BYTES = 200_000  # metadata, MJCF attachments, static scene: less than this
MAX_BLOCK_TICKS = 100_000  # rows buffered in memory before a write (100 s at 1 kHz)


def mjcf_files() -> dict[str, str]:
    """The exact MJCF files of the scene (attached to every recording)."""
    return {name: (assets_dir() / name).read_text() for name in MJCF_FILES}


def default_recording_path(settings: Settings, folder: Path = Path("recordings")) -> Path:
    """recordings/s1_arhfpc_20261213-031907.mcap, with a counter if that name is taken."""
    stem = f"s{settings['scenario']}_{settings['controller']}_{time.strftime('%Y%m%d-%H%M%S')}"
    path = folder / f"{stem}.mcap"
    n = 1
    while path.exists():
        path = folder / f"{stem}_{n}.mcap"
        n += 1
    return path


def check_output(path: Path, force: bool, option: str = "--out") -> None:
    """Before a run: the recording may be created there (nothing is created yet)."""
    if path.suffix != ".mcap":
        raise SettingsError(f"{option} {path}: the recording must be a .mcap file")
    check_new_file(option, path, force)


def check_sizes(settings: Settings) -> None:
    """Sizes the settings allow but memory does not (checked before any run starts)."""
    block = settings["recording"]["block_ticks"]
    if block > MAX_BLOCK_TICKS:
        raise SettingsError(f"setting recording.block_ticks={block}: allowed 1 to {MAX_BLOCK_TICKS}")


def recording_bytes(settings: Settings, rrd: bool = False) -> float:
    """About how many bytes a run's MCAP (or with rrd, its .rrd) takes, on the high side."""
    base, per_hz = (RRD_BASE, RRD_PER_VIEW_HZ) if rrd else (MCAP_BASE, MCAP_PER_VIEW_HZ)
    return (base + per_hz * settings["recording"]["view_rate"]) * settings["duration"] + HEADER_BYTES


def check_disk_space(folder: Path, sim_seconds: float) -> None:
    """One run's MCAP at the default view rate (100 Hz) in `folder` (benchmarks/long_run.py)."""
    check_space([(folder, (MCAP_BASE + MCAP_PER_VIEW_HZ * 100.0) * sim_seconds + HEADER_BYTES)])


def check_space(needs: list[tuple[Path, float]]) -> None:
    """Refuse to start runs whose outputs would not fit: (folder, bytes) summed per disk."""
    per_disk: dict[int, list] = {}
    for folder, need in needs:
        entry = per_disk.setdefault(existing_ancestor(folder).stat().st_dev, [folder, 0.0])
        entry[1] += need
    for folder, need in per_disk.values():
        free = free_bytes(folder)
        if free < need:
            raise SettingsError(
                f"not enough disk space in {folder}: the recordings need about {need / 1e6:.0f} MB, "
                f"{free / 1e6:.0f} MB are free"
            )


def _rrd_problem(path: str) -> str | None:
    """Why a saved .rrd is not a readable recording (a full disk cuts it), or None."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            found = RrdReader(path).recordings()
    except Exception as exc:
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if any("no footer" in str(w.message) for w in caught):  # a file Rerun did not finish
        return "it was cut short: no footer"
    return None if found else "it holds no recording"


def run_recorded(
    settings: Settings,
    path: Path,
    keep_rows: bool = False,
    progress: Callable[[int], None] | None = None,
    rerun: RerunTargets | None = None,
    force: bool = False,
    realtime: float | None = None,
) -> RunResult:
    """Run one experiment and record it to `path` (and to Rerun if asked); every output is
    closed with the run's final status whatever happens. Without force an existing output is
    an OutputError (exit 2), also one another writer created a moment ago. With realtime the
    run is paced to wall time (Experiment.simulate); with rerun.foxglove_wait it starts when
    the first Foxglove client subscribes."""
    experiment = Experiment(settings)
    ctrl = experiment.controller
    mjcf = mjcf_files()
    # The recording is claimed first (exclusively): a second writer stops here, before Rerun.
    config = recording_settings(settings)
    recorder = McapRecorder(path, experiment.layout, ctrl.internal_groups, config, mjcf, force)
    viewer, claimed = None, False
    rrd = Path(rerun.save) if rerun is not None and rerun.save else None
    try:
        if rrd is not None:
            open_exclusive("--rerun-save", rrd, force).close()
            claimed = True
        if rerun is not None and rerun.any:
            from puma_contact.recording.rerun_log import RerunSink

            path_d = desired_path(experiment.task, settings["duration"])
            viewer = RerunSink(rerun, config, experiment.layout, mjcf, path_d)
    except BaseException:  # if Rerun cannot start, no recording is left behind
        recorder.close("error", "Rerun could not start", 0.0, 0)
        path.unlink(missing_ok=True)
        if claimed and rrd is not None:
            rrd.unlink(missing_ok=True)
        raise
    live = None
    if rerun is not None and rerun.foxglove_port is not None:
        from puma_contact.recording.foxglove import FoxgloveServer

        try:
            live = FoxgloveServer(rerun.foxglove_port, config, experiment.layout, ctrl.internal_groups, mjcf)
        except BaseException:  # the port cannot be served: no recording is left behind
            recorder.close("error", "Foxglove could not start", 0.0, 0)
            path.unlink(missing_ok=True)
            if viewer is not None:
                viewer.close("error", "Foxglove could not start", 0.0)
            if claimed and rrd is not None:
                rrd.unlink(missing_ok=True)
            raise
    sinks = [recorder.write_block] + [s for s in (viewer, live) if s is not None]
    result, output_failed = None, False
    try:
        if live is not None and rerun is not None and rerun.foxglove_wait:
            print(f"waiting for a Foxglove client at {live.url} (Ctrl-C to stop)", file=sys.stderr, flush=True)
            live.wait_for_client()  # a stop request while waiting stops the run at its first chunk
        result = experiment.simulate(sinks=tuple(sinks), keep_rows=keep_rows, progress=progress, realtime=realtime)
    finally:
        status: list[Any]
        if result is None:
            status = ["error", "the run stopped on an unexpected error", experiment.plant.time, recorder.ticks_written]
        else:
            status = [result.status, result.reason, result.sim_time, result.ticks]
        if recorder.write_error and (status[0] != "fault" or status[1] == recorder.write_error):
            # a block did not fit on the disk (the last one, if the loop did not stop for it)
            status[:2] = ["fault", f"{recorder.write_error}, simulated to t={status[2]:.3f} s"]
        if viewer is not None:
            warning = viewer.close(*status[:3])
            problem = _rrd_problem(str(rrd)) if rrd is not None else None
            if problem is not None and rrd is not None:  # never leave a cut .rrd behind a run that looks fine
                rrd.unlink(missing_ok=True)
                warning = f"the Rerun recording {rrd} could not be written ({problem}); removed it"
                if status[0] == "completed":
                    status[:2] = ["fault", warning]
                    output_failed = True
            if warning and result is not None:
                result.warnings.append(warning)
        recorder.close(status[0], status[1], status[2], status[3], detail=experiment.failure_detail)
        if live is not None:
            warning = live.close(*status)
            if warning and result is not None:
                result.warnings.append(warning)
        if recorder.write_error and status[0] != "fault":  # the summary did not fit
            status[:2] = ["fault", recorder.write_error]
        if result is not None:
            result.status, result.reason = status[0], status[1]
            result.output_failed = output_failed or recorder.write_error is not None
    return result
