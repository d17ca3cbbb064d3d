"""The commands: one function per command of the parser (parser.py), each given the parsed
arguments and returning the exit code. Bad input raises `SettingsError` (main() prints it as
one line, exit 2); a run that ends in a fault returns 3, one stopped by SIGINT or SIGTERM 130
or 143.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

from puma_contact import settings as settings_mod
from puma_contact.grid import BACKENDS, FORMATS
from puma_contact.grid.folders import default_folder, grid_folder, open_folder, tune_folder
from puma_contact.interfaces import EXIT_CODES, StopRequest, install_stop_handlers
from puma_contact.plugins import controller_names
from puma_contact.recording.outputs import check_new_file, check_path, make_folder
from puma_contact.recording.targets import (
    SERVE_MEMORY_MIB,
    RerunTargets,
    require_display,
    require_free_port,
    require_reachable,
)
from puma_contact.robot.resources import experiments_dir
from puma_contact.settings import SettingsError

EXIT_USAGE = 2
EXIT_FAULT = 3
EXIT_INTERRUPTED = 130
FOXGLOVE_PORT = 8765  # the Foxglove app's default WebSocket port
MAX_FPS = 120  # frames per second of a video (a frame is drawn in a few tenths of a second)


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    overrides = dict(settings_mod.parse_override(text) for text in args.set)
    for key in ("controller", "task", "hybrid", "duration", "dt", "config"):
        value = getattr(args, key)
        if value is not None:
            overrides[key] = value
    if args.scenario is not None:
        overrides["scenario"] = settings_mod.parse_override(f"scenario={args.scenario}")[1]
    return overrides


def _progress(total: int, unit: str = "tick", scale: float = 1.0, scale_unit: str = ""):
    """A progress bar on a terminal; off a terminal (CI logs, pipes) a line every ~10 %.
    Returns (update(n_done), close)."""
    if not sys.stderr.isatty():
        state = {"tenth": 0}

        def line(n: int) -> None:
            tenth = int(10 * n / max(total, 1))
            if tenth > state["tenth"]:
                state["tenth"] = tenth
                done = f"{n * scale:g} of {total * scale:g} {scale_unit}" if scale_unit else f"{n} of {total} {unit}s"
                print(f"progress: {100 * n // max(total, 1)} % ({done})", file=sys.stderr, flush=True)

        return line, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, unit_scale=unit == "tick", leave=False)
    state = {"n": 0}

    def update(n: int) -> None:
        bar.update(n - state["n"])
        state["n"] = n

    return update, bar.close


def _rerun_targets(args: argparse.Namespace) -> RerunTargets:
    save = getattr(args, "rerun_save", None)
    if save is not None:
        if not save.endswith(".rrd"):
            raise SettingsError(f"--rerun-save {save}: the file must end in .rrd")
        check_new_file("--rerun-save", Path(save), args.force)
        folder = Path(save).parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise SettingsError(f"--rerun-save {save}: the folder {folder} does not exist or is not writable")
    connect = getattr(args, "rerun_connect", None)
    if connect is not None and not connect.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise SettingsError(f"--rerun-connect {connect}: expected rerun+http://HOST:PORT/proxy")
    if connect is not None:
        require_reachable("--rerun-connect", connect)
    port = getattr(args, "rerun_serve", None)
    wait = getattr(args, "rerun_serve_wait", False)
    if wait and port is None:
        port = 9876
    if port is not None and not 0 < port < 65536:
        raise SettingsError(f"--rerun-serve {port}: a port is 1 to 65535")
    if port is not None:
        require_free_port("--rerun-serve", port)
    memory = getattr(args, "rerun_serve_memory", None)
    if memory is not None and port is None:
        raise SettingsError("--rerun-serve-memory: only with --rerun-serve")
    if memory is not None and memory < 1:
        raise SettingsError(f"--rerun-serve-memory {memory}: a whole number of MiB, at least 1")
    spawn = getattr(args, "rerun_spawn", False)
    if spawn:
        require_display("--rerun-spawn")
    foxglove_port = getattr(args, "foxglove_serve", None)
    foxglove_wait = getattr(args, "foxglove_serve_wait", False)
    if foxglove_wait and foxglove_port is None:
        foxglove_port = FOXGLOVE_PORT
    if foxglove_port is not None and not 0 < foxglove_port < 65536:
        raise SettingsError(f"--foxglove-serve {foxglove_port}: a port is 1 to 65535")
    return RerunTargets(
        save=save,
        connect=connect,
        serve_port=port,
        spawn=spawn,
        serve_wait=wait,
        serve_memory_mib=SERVE_MEMORY_MIB if memory is None else memory,
        foxglove_port=foxglove_port,
        foxglove_wait=foxglove_wait,
    )


def _realtime(text: str | None) -> float | None:
    """--realtime FACTOR: the wall-time pace (1 = real time), or None for as fast as it goes."""
    if text is None:
        return None
    try:
        factor = float(text)
    except ValueError:
        factor = math.nan
    if not (math.isfinite(factor) and factor > 0):
        raise SettingsError(f"--realtime {text}: allowed a number > 0 (1 = real time, 0.5 = half speed)")
    return factor


def _video_options(args: argparse.Namespace) -> dict[str, Any] | None:
    """The checked --video options (None without --video): before the run, also whether an
    encoder and a GL backend are there, so that a run never ends without its video."""
    from puma_contact.recording import video

    if args.video is None:
        return None
    out = Path(args.video)
    if out.suffix != ".mp4":
        raise SettingsError(f"--video {out}: the video must be a .mp4 file")
    check_new_file("--video", out, args.force)
    if not out.parent.is_dir():
        raise SettingsError(f"--video {out}: the folder {out.parent} does not exist")
    if not (math.isfinite(args.fps) and 0 < args.fps <= MAX_FPS):
        raise SettingsError(f"--fps {args.fps:g}: allowed more than 0 to {MAX_FPS}")
    if args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be >= 1")
    options = {
        "out": out,
        "fps": args.fps,
        "camera": video.check_camera(args.camera),
        "size": video.parse_size(args.size),
        "jobs": args.jobs,
    }
    video.require_encoder()
    video.gl_backend()
    return options


def _write_video(recording: Path, options: dict[str, Any], force: bool) -> str:
    from puma_contact.recording.video import read_source, write_video

    source = read_source(recording, options["fps"])
    update, close = _progress(len(source.frames), unit="frame")
    try:
        return write_video(source, force=force, progress=update, **options)
    finally:
        close()


def _stopped_before_start() -> int:
    print(f"puma-contact: stopped by {StopRequest.signal_name} before anything started", file=sys.stderr)
    return EXIT_CODES.get(StopRequest.signal_name or "", EXIT_INTERRUPTED)


def cmd_run(args: argparse.Namespace) -> int:
    from puma_contact.experiment.runner import (
        check_output,
        check_sizes,
        check_space,
        default_recording_path,
        recording_bytes,
        run_recorded,
    )
    from puma_contact.experiment.summary import provenance, run_summary
    from puma_contact.tasks.tasks import make_task

    overrides = _overrides(args)
    s = settings_mod.resolve(overrides=overrides)
    check_sizes(s)
    if args.out == "":
        raise SettingsError("--out '': give a file name")
    path = Path(args.out) if args.out is not None else default_recording_path(s)
    check_output(path, args.force)
    targets = _rerun_targets(args)
    realtime = _realtime(args.realtime)
    video = _video_options(args)
    needs = [(path.parent, recording_bytes(s))]
    if targets.save:
        needs.append((Path(targets.save).parent, recording_bytes(s, rrd=True)))
    check_space(needs)
    if StopRequest.signal_name:
        return _stopped_before_start()
    make_task(s)  # an unreachable wall or path is a SettingsError: before the start line
    created = not path.parent.exists()
    make_folder("--out", path.parent)  # only now: bad input leaves no folder behind
    if created:
        print(f"created the folder {path.parent} for --out", flush=True)
    print(f"starting: {provenance(s, overrides)}; {s['duration']:g} s simulated -> {path}", flush=True)
    if targets.serve_url:
        print(f"serving the Rerun stream; join with: rerun {targets.serve_url}", flush=True)
    if targets.foxglove_port is not None:
        print(
            f"serving live to Foxglove at ws://127.0.0.1:{targets.foxglove_port} "
            "(Foxglove app: Open connection > Foxglove WebSocket)",
            flush=True,
        )
    update, close = _progress(
        round(s["duration"] / s["control_period"]), scale=s["control_period"], scale_unit="s simulated"
    )
    try:
        result = run_recorded(s, path, progress=update, rerun=targets, force=args.force, realtime=realtime)
    finally:
        close()
    print(run_summary(result, overrides))
    print(f"recording: {path}" + (" (partial)" if result.status != "completed" else ""))
    if targets.save:
        print(f"rerun recording: {targets.save}")
    if video is not None and result.status != "interrupted" and result.ticks:
        print(_write_video(path, video, args.force))
    if targets.serve_wait and result.status != "interrupted":
        from puma_contact.recording.rerun_log import serve_until_stopped

        print(f"still serving at {targets.serve_url}; Ctrl-C to stop", flush=True)
        serve_until_stopped()
        return 0
    if result.status == "interrupted":
        return EXIT_CODES.get(StopRequest.signal_name or "SIGINT", EXIT_INTERRUPTED)
    return EXIT_FAULT if result.status == "fault" else 0


def cmd_smoke(args: argparse.Namespace) -> int:
    import tempfile

    from puma_contact.grid.backends import GridInterrupted, write_atomic
    from puma_contact.grid.smoke import junit_xml, run_smoke, smoke_cells

    if not args.duration > 0:
        raise SettingsError(f"--duration {args.duration}: must be > 0")
    config = settings_mod.resolve(config=args.config or "")["config"]  # a bad config stops here
    install_stop_handlers()
    if args.junit is not None:  # checked before the runs, not after them
        check_new_file("--junit", Path(args.junit), args.force)
        if not Path(args.junit).parent.is_dir():
            raise SettingsError(f"--junit {args.junit}: the folder {Path(args.junit).parent} does not exist")
    if args.out is not None:
        check_path("--out", Path(args.out))
        check_path("--out", Path(args.out) / "x")
        taken = [c.path.name for c in smoke_cells(args.duration, Path(args.out)) if c.path.exists()]
        if taken and not args.force:
            raise SettingsError(
                f"--out {args.out}: holds recordings of an earlier smoke ({taken[0]}, ...); use --force to replace them"
            )
    if StopRequest.signal_name:
        return _stopped_before_start()
    with tempfile.TemporaryDirectory(prefix="puma-smoke-") as tmp:
        folder = Path(args.out) if args.out is not None else Path(tmp)
        make_folder("--out", folder)
        try:
            rows = run_smoke(args.duration, folder, args.jobs, config, args.force)
        except GridInterrupted as exc:
            print(f"puma-contact: smoke stopped by {exc}", file=sys.stderr)
            return EXIT_CODES.get(str(exc), EXIT_INTERRUPTED)
    for r in rows:
        verdict = "ok  " if r["ok"] else "FAIL"
        line = f"{verdict} {r['task']:11s} scenario {r['scenario']} {r['controller']:12s} {r['seconds']:5.2f} s"
        print(line + (f"  {r['problems']}" if r["problems"] else ""))
    failed = sum(not r["ok"] for r in rows)
    print(f"smoke: {len(rows) - failed} passed, {failed} failed")
    if args.junit:
        write_atomic(Path(args.junit), junit_xml(rows), replace=args.force)
    return 1 if failed else 0


def cmd_replay(args: argparse.Namespace) -> int:
    from puma_contact.recording.replay import replay_mcap, replay_rrd

    path = Path(args.file)
    if not path.is_file():
        raise SettingsError(f"replay {path}: no such file")
    if path.suffix not in (".rrd", ".mcap"):
        raise SettingsError(f"replay {path}: expected a .mcap or .rrd file")
    if args.save and path.suffix == ".rrd":
        raise SettingsError(f"--save {args.save}: goes with a .mcap input; {path} is already a Rerun recording")
    if args.save and not args.save.endswith(".rrd"):
        raise SettingsError(f"--save {args.save}: the file must end in .rrd")
    if args.connect:
        require_reachable("--connect", args.connect)
    if args.spawn or (path.suffix == ".rrd" and not args.connect):
        require_display("replay --spawn" if args.spawn else f"replay {path}")
    if args.video is not None:
        if path.suffix != ".mcap":
            raise SettingsError(f"--video {args.video}: goes with a .mcap input; {path} is a Rerun recording")
        if args.save or args.connect or args.spawn:
            raise SettingsError(f"--video {args.video}: give it alone, without --save, --connect or --spawn")
        print(_write_video(path, _video_options(args) or {}, args.force))
        return 0
    if path.suffix == ".rrd":
        print(replay_rrd(path, args.connect))
        return 0
    if args.save is not None:
        check_new_file("--save", Path(args.save), args.force)
        if not Path(args.save).parent.is_dir():
            raise SettingsError(f"--save {args.save}: the folder {Path(args.save).parent} does not exist")
    if not (args.save or args.connect or args.spawn):
        raise SettingsError("replay: say where to: --spawn, --save OUT.rrd, --connect URL or --video OUT.mp4")
    print(replay_mcap(path, RerunTargets(save=args.save, connect=args.connect, spawn=args.spawn), args.force))
    if args.save:
        print(f"wrote {args.save}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    import mujoco
    import numpy as np

    from puma_contact.robot.model import NominalTerms, load_scene_model
    from puma_contact.tasks.tasks import make_task

    s = settings_mod.resolve(overrides=_overrides(args))
    m = load_scene_model()
    print(f"model: {m.nbody - 1} bodies, {m.njnt} joints, {m.nu} actuators, timestep {s['dt']} s")
    rigid = [n for i in range(1, m.nbody) if m.body_jntnum[i] == 0 and (n := m.body(i).name).startswith("link")]
    scene = [m.joint(j).name for j in range(m.njnt) if not m.body(m.jnt_bodyid[j]).name.startswith("link")]
    print(
        f"robot: a PUMA 560; {m.nu} of its 6 joints are actuated (joint1-joint{m.nu}), "
        f"its wrist ({', '.join(rigid)}) is rigid; the scene's other joints: {', '.join(scene)} (the wall)"
    )
    for i in range(1, m.nbody):
        print(f"  body {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i):7s} mass {m.body_mass[i]:.6g} kg")
    for j in range(m.njnt):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        lo, hi = m.jnt_range[j]
        unit = "m" if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE else "rad"
        print(f"  joint {name:8s} range [{lo:.4f}, {hi:.4f}] {unit}, armature {m.dof_armature[j]:.6f}")
    print("torque limits (9): " + ", ".join(f"+-{x:g}" for x in s["torque_limit"]) + " N m")
    task = make_task(s)
    q0 = task.initial_q()
    nominal = NominalTerms()
    nominal.update(q0, np.zeros(3))
    with np.printoptions(precision=4, suppress=True):
        print(f"start pose ({s['task']}): q0 = {q0} rad, TCP = {nominal.tcp} m")
        print(f"M(q0) [kg m^2]:\n{nominal.M}")
        print(f"G(q0) = {nominal.G} N m")
    w = s["wall"]
    print(f"wall: plate face at x_e = {w['x_e']} m, k_e = {w['k_e']} N/m, friction {w['friction']}")
    from puma_contact.tasks.tasks import PlateSweep, static_holding_torque

    if isinstance(task, PlateSweep):
        for label, reach in (("nearest", task.min_reach), ("farthest", task.max_reach)):
            torque = static_holding_torque(task, NominalTerms(), reach)
            print(
                f"holding {s['lambda_d']:g} N at the {label} reach ({reach:.4f} m) takes "
                + ", ".join(f"{x:.2f}" for x in torque)
                + " N m (limits "
                + ", ".join(f"{x:g}" for x in s["torque_limit"])
                + ")"
            )
    return 0


def _list(text: str, setting: str, allowed: tuple) -> list:
    values = [settings_mod.parse_override(f"v={item}")[1] for item in text.split(",") if item.strip()]
    bad = [v for v in values if v not in allowed]
    if bad or not values:
        options = ", ".join(str(a) for a in allowed)
        raise SettingsError(f"{setting} {text!r}: allowed values are {options}")
    return values


def _check_backend(args: argparse.Namespace) -> None:
    """--backend, --scheduler and --jobs of a grid or a tune."""
    if args.backend not in BACKENDS:
        raise SettingsError(f"--backend {args.backend}: allowed values are {', '.join(BACKENDS)}")
    if args.scheduler is not None and args.backend != "dask":
        raise SettingsError("--scheduler goes with --backend dask")
    if args.scheduler is not None and args.scheduler.startswith("local:"):
        n = args.scheduler.split(":", 1)[1]
        if not n.isdigit() or int(n) < 1:
            raise SettingsError(f"--scheduler {args.scheduler}: expected local:N with N >= 1, or an address")
    if args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be >= 1")


def _grid_options(args: argparse.Namespace):
    from puma_contact.grid.compare import GridOptions

    _check_backend(args)
    if args.repeat < 1:
        raise SettingsError(f"--repeat {args.repeat}: must be >= 1")
    if args.figure_format not in FORMATS:
        raise SettingsError(f"--figure-format {args.figure_format}: allowed values are {', '.join(FORMATS)}")
    return GridOptions(
        jobs=args.jobs,
        backend=args.backend,
        scheduler=args.scheduler,
        resume=args.resume,
        repeat=args.repeat,
        rrd=args.rerun_save,
        force=args.force,
        figure_format=args.figure_format,
        figures=not args.no_figures,
    )


def _check_grid(cells: list, folder: Path, option: str) -> None:
    """Validate every cell's settings, its task's reach, distinct cells and the disk space
    before any run starts."""
    from puma_contact.experiment.runner import check_sizes, check_space, recording_bytes
    from puma_contact.recording.recorder import settings_hash
    from puma_contact.tasks.tasks import make_task

    total = 0.0
    seen: dict[Any, dict] = {}
    for cell in cells:
        s = settings_mod.resolve(overrides=cell.overrides)
        check_sizes(s)
        make_task(s)  # an unreachable wall or path is a SettingsError
        for key in (cell.path, settings_hash(s)):  # two cells on one file, or one run twice
            if key in seen:
                raise SettingsError(f"{option}: {cell.label} and {seen[key]} are the same run; give distinct values")
            seen[key] = cell.label
        total += recording_bytes(s) + (recording_bytes(s, rrd=True) if cell.rrd else 0.0)
    check_space([(folder, total)])


def _grid_overrides(args: argparse.Namespace) -> dict[str, Any]:
    overrides = dict(settings_mod.parse_override(text) for text in args.set)
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.config is not None:
        overrides["config"] = args.config
    settings_mod.resolve(overrides=overrides)  # a bad config or --set stops before any folder is made
    return overrides


def _run_grid_command(kind: str, folder: Path, cells: list, run, strict: bool, resume: bool) -> int:
    """Run a grid with a progress bar and stop handlers; map its outcome to an exit code.

    A fault is a result (it stands in the table): exit 0 unless a run crashed or was lost,
    or `strict` is set and a run faulted."""
    from puma_contact.grid.backends import GridInterrupted
    from puma_contact.grid.compare import resumable

    total = len(cells)
    skipped = resumable(cells, folder) if resume else 0
    if skipped:
        print(f"resume: {skipped} of {total} runs already done in {folder}, skipping them", flush=True)
    if StopRequest.signal_name:
        return _stopped_before_start()
    with open_folder(folder):  # held until the command returns
        print(f"starting: {kind} of {total} runs -> {folder}", flush=True)
        update, close = _progress(total, unit="run")
        try:
            rows = run(update)
        except GridInterrupted as exc:
            print(
                f"puma-contact: {kind} stopped by {exc}; finished recordings are in {folder}, no table written",
                file=sys.stderr,
            )
            return EXIT_CODES.get(str(exc), EXIT_INTERRUPTED)
        finally:
            close()
        faults = sum(r["status"] == "fault" for r in rows)
        failed = sum(r["status"] not in ("completed", "fault") for r in rows)
        if faults:
            print(f"{faults} of {len(rows)} runs ended in a fault", file=sys.stderr)
        if failed:
            print(
                f"{failed} of {len(rows)} runs failed (a recording could not be written), crashed or were lost",
                file=sys.stderr,
            )
        return EXIT_FAULT if failed or (strict and faults) else 0


# Grid options that say where and how a grid runs, not what it computes (their number of
# values): left out of the command its tables and figures show, so that a figure is the same
# wherever it was made and a --resume that only redraws it leaves its command as it was.
HOW_OPTIONS = {
    "--out": 1,
    "--jobs": 1,
    "--backend": 1,
    "--scheduler": 1,
    "--figure-format": 1,
    "--no-figures": 0,
    "--resume": 0,
    "--force": 0,
    "--strict": 0,
    "--rerun-save": 0,
}


def _shown_command(kind: str, argv: list[str]) -> str:
    """`puma-contact KIND ...` with the command line's HOW_OPTIONS left out."""
    shown, skip = [], 0
    for arg in argv:
        if skip:
            skip -= 1
        elif arg.split("=", 1)[0] in HOW_OPTIONS:
            skip = 0 if "=" in arg else HOW_OPTIONS[arg]
        else:
            shown.append(arg)
    return " ".join(["puma-contact", kind, *shown])


def cmd_compare(args: argparse.Namespace) -> int:
    from puma_contact.grid.compare import compare_cells, run_compare

    controllers = _list(args.controllers, "--controllers", controller_names())
    scenarios = _list(args.scenarios, "--scenarios", settings_mod.CHOICES["scenario"])
    overrides = _grid_overrides(args)
    options = _grid_options(args)
    folder = grid_folder(args.out, "compare", args.force, args.resume)
    cells = compare_cells(controllers, scenarios, overrides, folder, options)
    _check_grid(cells, folder, "--controllers/--scenarios")
    command = _shown_command("compare", args.argv[1:])

    def run(update):
        rows, table, figures = run_compare(controllers, scenarios, overrides, folder, options, command, update)
        print(table)
        print(f"wrote {folder}/table.md, table.csv, {len(figures)} figures and {len(rows)} recordings")
        return rows

    return _run_grid_command("compare", folder, cells, run, args.strict, args.resume)


def cmd_sweep(args: argparse.Namespace) -> int:
    from puma_contact.grid.compare import run_sweep, sweep_cells, sweep_table

    controllers = _list(args.controllers, "--controllers", controller_names())
    values = [settings_mod.parse_override(f"v={item}")[1] for item in args.values.split(",") if item.strip()]
    if not values:
        raise SettingsError("--values: give at least one value")
    overrides = _grid_overrides(args)
    if args.scenario is not None:
        overrides["scenario"] = settings_mod.parse_override(f"scenario={args.scenario}")[1]
    options = _grid_options(args)
    _check_sweep_param(args.param, overrides, options)
    folder = grid_folder(args.out, "sweep", args.force, args.resume)
    cells = sweep_cells(args.param, values, controllers, overrides, folder, options)
    _check_grid(cells, folder, "--values")

    command = _shown_command("sweep", args.argv[1:])

    def run(update):
        rows, figures = run_sweep(args.param, values, controllers, overrides, folder, options, update, command)
        print(sweep_table(rows, args.param))
        print(f"wrote {folder}: sweep CSV, {len(figures)} figures and {len(rows)} recordings")
        return rows

    return _run_grid_command("sweep", folder, cells, run, args.strict, args.resume)


def _check_sweep_param(param: str, overrides: dict[str, Any], options) -> None:
    """A swept setting must be one the grid leaves alone: else runs would be mislabelled."""
    varied = {"controller": "--controllers"}
    if options.repeat > 1:
        varied["disturbance_seed"] = "--repeat"
    if param in varied:
        raise SettingsError(f"--param {param}: the grid already varies it (use {varied[param]})")
    if param in overrides:
        raise SettingsError(f"--param {param}: also given by --set/--duration/--scenario; give it once")


def cmd_tune(args: argparse.Namespace) -> int:
    from puma_contact.grid import OBJECTIVES, RECORD
    from puma_contact.grid.backends import GridInterrupted
    from puma_contact.grid.tune import STUDY_FILE, TuneOptions, run_tune

    pairs = [settings_mod.parse_override(text) for text in args.set]
    overrides = {k: v for k, v in pairs if not k.startswith("tune.")}
    for key in ("controller", "duration", "config"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    base = settings_mod.resolve(overrides=overrides)
    space = settings_mod.search_space(base, {k: v for k, v in pairs if k.startswith("tune.")})
    if args.objective not in OBJECTIVES:
        raise SettingsError(f"--objective {args.objective}: allowed values are {', '.join(OBJECTIVES)}")
    if args.record not in RECORD:
        raise SettingsError(f"--record {args.record}: allowed values are {', '.join(RECORD)}")
    if args.trials < 1:
        raise SettingsError(f"--trials {args.trials}: must be >= 1")
    _check_backend(args)
    from puma_contact.tasks.tasks import make_task

    make_task(base)  # an unreachable wall or path is a SettingsError
    folder = tune_folder(args.out, base["controller"], args.resume, STUDY_FILE)
    options = TuneOptions(
        base, tuple(space), args.trials, args.objective, args.seed, args.jobs, args.backend, args.scheduler, args.record
    )
    options.check()
    if StopRequest.signal_name:
        return _stopped_before_start()
    with open_folder(folder):  # held until the command returns
        free = sum(not g.fixed for g in space)
        print(
            f"starting: tune {base['controller']}, {args.trials} trials of {base['duration']:g} s, "
            f"{free} gains, minimising {args.objective} -> {folder}",
            flush=True,
        )
        command = _shown_command("tune", args.argv[1:])
        try:
            result = run_tune(options, folder, args.resume, lambda line: print(line, flush=True), command)
        except GridInterrupted as exc:
            print(
                f"puma-contact: tune stopped by {exc}; the study is kept in {folder} (--resume goes on)",
                file=sys.stderr,
            )
            return EXIT_CODES.get(str(exc), EXIT_INTERRUPTED)
        print(f"wrote {', '.join(str(p) for p in result.files)}")
        if result.best is None:
            print("tune: no trial completed, so no best gains", file=sys.stderr)
            return EXIT_FAULT
        best = result.best
        found = f"{args.objective} {best['objective']:.4g}"
        print(f"best: trial {best['trial']}, {found}; --config {folder}/best.toml runs it")
        return 0


def cmd_settings(args: argparse.Namespace) -> int:
    s, sources = settings_mod.resolve_sources(overrides=_overrides(args))
    print("# puma-contact settings: the resolved settings; each value's source is its comment")
    print(f"# ({', '.join(settings_mod.SOURCES)}). Saved as a file, it runs again with --config PATH.")
    print(f"# packaged settings in use: {experiments_dir()}")
    print(settings_mod.to_toml(s, sources), end="")
    return 0


def cmd_feasibility(args: argparse.Namespace) -> int:
    from puma_contact.grid import feasibility

    s = settings_mod.resolve(overrides=_overrides(args))
    folder = Path(args.out) if args.out else default_folder("feasibility")
    target = folder / "feasibility.json"
    if target.exists() and not args.force:
        raise SettingsError(f"--out {folder}: feasibility.json exists (use --force to overwrite)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SettingsError(f"--out {folder}: cannot create the folder ({exc.strerror})") from None
    if not os.access(folder, os.W_OK):
        raise SettingsError(f"--out {folder}: the folder is not writable")
    result = feasibility.analyse(s)
    print(feasibility.report(result))
    feasibility.write_json(result, target)
    feasibility.figure(result, folder / "feasibility.png")
    print(f"wrote {target} and {folder / 'feasibility.png'}")
    return 0


def cmd_wall_mjcf(args: argparse.Namespace) -> int:
    from puma_contact.plant import walls

    def numbers(option: str, text: str) -> list[float]:
        try:
            return [float(item) for item in text.split(",")]
        except ValueError:
            raise SettingsError(f"{option} {text!r}: allowed are comma-separated numbers") from None

    options = {"probe_geom": "--probe"}
    at = numbers("--at", args.at)
    try:
        print(
            walls.compliant_wall(
                args.k,
                damping=args.damping,
                damping_ratio=args.damping_ratio,
                mass=args.mass,
                travel=args.travel,
                one_sided=not args.two_sided,
                normal=numbers("--normal", args.normal),
                at=at[0] if len(at) == 1 else at,
                size=numbers("--size", args.size),
                name=args.name,
                probe_geom=args.probe,
            ),
            end="",
        )
    except walls.WallError as exc:
        option = options.get(exc.parameter, "--" + exc.parameter.replace("_", "-"))
        raise SettingsError(f"{option}{str(exc).removeprefix(exc.parameter)}") from None
    return 0
