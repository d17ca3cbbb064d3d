"""`puma-contact replay`: a recording into Rerun, offline.

An .mcap recording is decoded (also when cut short) and logged with the same entities as a
live run, the geometry built from the MJCF attached to the recording. An .rrd file is
checked and opened in a viewer (or sent to one).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
from pathlib import Path

from puma_contact.interfaces import RunStatus
from puma_contact.recording.outputs import describe, link_into_place, temporary_file
from puma_contact.recording.readback import RecordingError, StreamedRecording, stream_recording
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import SettingsError, recording_settings, unflatten, validate
from puma_contact.tasks.tasks import desired_path, make_task

REPLAY_BLOCK = 1000  # ticks per logged block (not the recorded block_ticks, which may be damaged)


def replay_mcap(path: Path, targets: RerunTargets, force: bool = False) -> str:
    """Log an MCAP recording to Rerun; returns a line saying how much was recovered.

    A damaged recording is a RecordingError (one line) and leaves no .rrd: the file is
    written under a temporary name and linked into place (renamed with force) at the end. The
    recording is read chunk by chunk (twice: checked, then logged), never whole in memory."""
    rec = stream_recording(path)
    if rec.ticks == 0:
        raise SettingsError(f"{path}: no complete control tick could be read from this recording")
    try:
        settings = validate(unflatten(rec.settings))
    except (SettingsError, KeyError, TypeError) as exc:
        raise RecordingError(f"{path}: the recorded settings are damaged ({exc})") from None
    period = settings["control_period"]
    # Bounded by the data present, whatever the recorded settings claim.
    settings["duration"] = min(settings["duration"], rec.t_last + period)
    save = Path(targets.save) if targets.save else None
    tmp = None
    if save is not None:
        try:
            fd, tmp = temporary_file(save, ".part")
        except OSError as exc:
            raise SettingsError(f"--save {save}: cannot write into {save.parent} ({describe(exc)})") from None
        os.close(fd)
        targets = dataclasses.replace(targets, save=str(tmp))
    try:
        line, warning = _log(path, rec, settings, targets)
        if tmp is not None and save is not None:
            try:
                link_into_place(tmp, save, force)
            except FileExistsError:
                raise SettingsError(f"--save {save}: the file exists (use --force to overwrite)") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return line + (f"\nwarning: {warning}" if warning else "")


def _log(path: Path, rec: StreamedRecording, settings: dict, targets: RerunTargets) -> tuple[str, str | None]:
    from puma_contact.recording.rerun_log import RerunSink

    try:
        path_d = desired_path(make_task(settings), settings["duration"])
        config = recording_settings(settings)
        sink = RerunSink(targets, config, rec.layout, rec.attachments_text(), path_d, recording_id=path.stem)
    except Exception as exc:
        raise RecordingError(
            f"{path}: the recording's MJCF or layout cannot be shown ({type(exc).__name__}: {exc})".splitlines()[0]
        ) from None
    for rows in rec.blocks():
        for start in range(0, len(rows), REPLAY_BLOCK):
            sink(rows[start : start + REPLAY_BLOCK])
    if rec.status is not None:
        t_end = float(rec.status["sim_time"])
        warning = sink.close(RunStatus(str(rec.status["status"]), str(rec.status["reason"]), t_end, rec.ticks))
        return f"replayed {rec.ticks} ticks ({t_end:.3f} s), run {rec.status['status']}", warning
    t_end = rec.t_last + settings["control_period"]
    warning = sink.close(RunStatus("truncated", "the recording was cut short (killed run?)", t_end, rec.ticks))
    return f"recovered {rec.ticks} ticks ({t_end:.3f} s simulated) from a truncated recording", warning


def replay_rrd(path: Path, connect: str | None) -> str:
    """Check an .rrd file (it must hold a recording), then open it in a viewer or send it."""
    from rerun.chunk import RrdReader

    try:
        recordings = RrdReader(str(path)).recordings()
    except Exception as exc:  # the reader raises several types for a damaged file
        raise SettingsError(f"{path}: not a readable .rrd file ({exc})") from None
    if not recordings:
        raise SettingsError(f"{path}: the file holds no recording")
    if connect:
        import rerun as rr

        rec = rr.RecordingStream("puma_contact")
        rec.connect_grpc(connect)
        rec.log_file_from_path(str(path))
        rec.flush(timeout_sec=30.0)
        rec.disconnect()
        return f"{path}: {len(recordings)} recording(s) sent to {connect}"
    from rerun_cli import __file__ as cli_init  # the real viewer binary, not the Python launcher

    subprocess.Popen([str(Path(cli_init).parent / "rerun"), str(path)], start_new_session=True)
    return f"{path}: {len(recordings)} recording(s) opened in a viewer"
