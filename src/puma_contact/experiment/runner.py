"""One recorded run: experiment + MCAP recorder (and the viewers asked for), each output a
`interfaces.Sink` closed with the run's final status."""

from __future__ import annotations

import contextlib
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from puma_contact.experiment.loop import Experiment, RunResult
from puma_contact.experiment.sinks import BlockSink
from puma_contact.interfaces import RunStatus, Sink
from puma_contact.recording.outputs import check_new_file, existing_ancestor, free_bytes, open_exclusive
from puma_contact.recording.recorder import McapRecorder
from puma_contact.recording.targets import RerunTargets
from puma_contact.robot.resources import assets_dir
from puma_contact.settings import Settings, SettingsError
from puma_contact.tasks.tasks import desired_path

MJCF_FILES = ("scene.xml", "puma560.xml")
# Bytes per simulated second = BASE + PER_VIEW_HZ * recording.view_rate, about 10 % above
# what 5 s ARHFPC runs wrote (the largest controller record): MCAP 0.718 MB/s at 100 Hz and
# 1.034 MB/s at 1000 Hz, .rrd 0.560 and 0.840 MB/s (tests/recording/test_output_files.py checks).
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


class _Closing:
    """The status a run's outputs are closed with, as run_recorded's ExitStack closes them
    (the last started first): until the run starts, the output that could not start; then
    the run's own, which an output that could not be written turns into a fault."""

    def __init__(self, experiment: Experiment) -> None:
        self.experiment = experiment
        self.status = RunStatus("error", "", 0.0, 0)
        self.started = False
        self.result: RunResult | None = None
        self.output_failed = False

    def starting(self, what: str) -> None:
        """Before an output starts: if it cannot, the others close with this reason."""
        self.status = RunStatus("error", f"{what} could not start", 0.0, 0)

    def settle(self, recorder: McapRecorder) -> None:
        """The run's status, before the first output closes."""
        r, detail = self.result, self.experiment.failure_detail
        if r is None:
            reason = "the run stopped on an unexpected error"
            self.status = RunStatus("error", reason, self.experiment.plant.time, recorder.ticks_written, detail)
        else:
            self.status = RunStatus(r.status, r.reason, r.sim_time, r.ticks, detail)
        error = recorder.write_error
        if error and (self.status.status != "fault" or self.status.reason == error):
            # a block did not fit on the disk (the last one, if the loop did not stop for it)
            reason = f"{error}, simulated to t={self.status.sim_time:.3f} s"
            self.status = self.status._replace(status="fault", reason=reason)

    def fail_with(self, error: str | None) -> None:
        if error and self.status.status != "fault":
            self.status = self.status._replace(status="fault", reason=error)

    def note(self, warning: str | None) -> None:
        if warning and self.result is not None:
            self.result.warnings.append(warning)

    def close_recording(self, recorder: McapRecorder) -> None:
        """Close the MCAP file; a run that never started leaves none behind."""
        error = recorder.close(self.status)
        if not self.started:
            recorder.path.unlink(missing_ok=True)
        self.fail_with(error)  # the summary did not fit

    def release(self, rrd: Path) -> None:
        """A claimed .rrd of a run that never started is removed."""
        if not self.started:
            rrd.unlink(missing_ok=True)

    def close_viewer(self, viewer: Sink, rrd: Path | None) -> None:
        """Close the Rerun stream; never leave a cut .rrd behind a run that looks fine."""
        warning = viewer.close(self.status)
        problem = _rrd_problem(str(rrd)) if rrd is not None else None
        if problem is not None and rrd is not None:
            rrd.unlink(missing_ok=True)
            warning = f"the Rerun recording {rrd} could not be written ({problem}); removed it"
            if self.status.status == "completed":
                self.status = self.status._replace(status="fault", reason=warning)
                self.output_failed = True
        self.note(warning)

    def close(self, sink: Sink) -> None:
        self.note(sink.close(self.status))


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
    layout, groups = experiment.layout, experiment.controller.internal_groups
    config, mjcf = experiment.sections.recording, mjcf_files()
    rrd = Path(rerun.save) if rerun is not None and rerun.save else None
    closing = _Closing(experiment)
    with contextlib.ExitStack() as outputs:
        # The recording is claimed first (exclusively): a second writer stops here, before Rerun.
        recorder = McapRecorder(path, layout, groups, config, mjcf, force)
        outputs.callback(closing.close_recording, recorder)
        if rrd is not None:
            closing.starting("Rerun")
            open_exclusive("--rerun-save", rrd, force).close()
            outputs.callback(closing.release, rrd)
        live, viewer = None, None
        if rerun is not None and rerun.foxglove_port is not None:
            from puma_contact.recording.foxglove import FoxgloveServer

            closing.starting("Foxglove")
            live = FoxgloveServer(rerun.foxglove_port, config, layout, groups, mjcf)
            outputs.callback(closing.close, live)
        if rerun is not None and rerun.any:
            from puma_contact.recording.rerun_log import RerunSink

            closing.starting("Rerun")
            viewer = RerunSink(rerun, config, layout, mjcf, desired_path(experiment.task, settings["duration"]))
            outputs.callback(closing.close_viewer, viewer, rrd)
        closing.started = True
        outputs.callback(closing.settle, recorder)  # the first to run at the end
        if live is not None and rerun is not None and rerun.foxglove_wait:
            print(f"waiting for a Foxglove client at {live.url} (Ctrl-C to stop)", file=sys.stderr, flush=True)
            live.wait_for_client()  # a stop request while waiting stops the run at its first chunk
        sinks: tuple[BlockSink, ...] = tuple(s for s in (recorder, viewer, live) if s is not None)
        result = experiment.simulate(sinks=sinks, keep_rows=keep_rows, progress=progress, realtime=realtime)
        closing.result = result
    result.status, result.reason = closing.status.status, closing.status.reason
    result.output_failed = closing.output_failed or recorder.write_error is not None
    return result
