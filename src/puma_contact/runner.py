"""One recorded run: experiment + MCAP recorder, closed with the run's final status."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

from puma_contact.loop import Experiment, RunResult
from puma_contact.recording import McapRecorder
from puma_contact.targets import RerunTargets
from puma_contact.resources import assets_dir
from puma_contact.settings import Settings, SettingsError

MJCF_FILES = ("scene.xml", "puma560.xml")
BYTES_PER_SIM_SECOND = 800_000  # measured: about 0.72 MB per simulated second of MCAP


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


def check_output(path: Path, force: bool) -> None:
    """Refuse to overwrite without force; make sure the folder exists and is writable."""
    if path.suffix != ".mcap":
        raise SettingsError(f"--out {path}: the recording must be a .mcap file")
    if path.exists() and not force:
        raise SettingsError(f"--out {path}: the file exists (use --force to overwrite)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SettingsError(f"--out {path}: cannot create the folder ({exc.strerror})") from None
    if not os.access(path.parent, os.W_OK):
        raise SettingsError(f"--out {path}: the folder {path.parent} is not writable")


def check_disk_space(folder: Path, sim_seconds: float) -> None:
    """Refuse to start a run whose recording would not fit on the disk."""
    need = BYTES_PER_SIM_SECOND * sim_seconds + 1_000_000
    free = shutil.disk_usage(folder).free
    if free < need:
        raise SettingsError(
            f"not enough disk space in {folder}: the recording needs about {need / 1e6:.0f} MB, "
            f"{free / 1e6:.0f} MB are free"
        )


def run_recorded(
    settings: Settings, path: Path, keep_rows: bool = False,
    progress: Callable[[int], None] | None = None, rerun: RerunTargets | None = None,
) -> RunResult:
    """Run one experiment and record it to `path` (and to Rerun if asked); every output is
    closed with the run's final status whatever happens."""
    experiment = Experiment(settings)
    ctrl = experiment.controller
    mjcf = mjcf_files()
    viewer = None
    if rerun is not None and rerun.any:  # first: if Rerun cannot start, no recording is left behind
        from puma_contact.rerun_log import RerunSink

        viewer = RerunSink(rerun, settings, experiment.layout, mjcf)
    live = None
    if rerun is not None and rerun.foxglove_port is not None:
        from puma_contact.foxglove import FoxgloveServer

        live = FoxgloveServer(rerun.foxglove_port, settings, experiment.layout, ctrl.internal_groups, mjcf)
    recorder = McapRecorder(path, experiment.layout, ctrl.internal_groups, settings, mjcf)
    sinks = [recorder.write_block] + [s for s in (viewer, live) if s is not None]
    result = None
    try:
        result = experiment.simulate(sinks=tuple(sinks), keep_rows=keep_rows, progress=progress)
    finally:
        if result is None:
            status = ("error", "the run stopped on an unexpected error", experiment.plant.time, recorder.ticks_written)
        else:
            status = (result.status, result.reason, result.sim_time, result.ticks)
        recorder.close(*status)
        if live is not None:
            live.close(*status)
        if viewer is not None:
            warning = viewer.close(*status[:3])
            if warning and result is not None:
                result.warnings.append(warning)
    return result
