"""Command line: `puma-contact run|compare|sweep|tune|smoke|replay|info|settings|feasibility|wall-mjcf`.

The parser: each command's options, their help (defaults from the packaged settings and
the declared choices), and the function of commands.py that runs it.
"""

from __future__ import annotations

import argparse
from typing import Any, NoReturn

from puma_contact import settings as settings_mod
from puma_contact.cli.commands import (
    EXIT_USAGE,
    cmd_compare,
    cmd_feasibility,
    cmd_info,
    cmd_replay,
    cmd_run,
    cmd_settings,
    cmd_smoke,
    cmd_sweep,
    cmd_tune,
    cmd_wall_mjcf,
)
from puma_contact.grid import BACKENDS, FORMATS, default_jobs
from puma_contact.plugins import BUILT_IN
from puma_contact.recording.targets import SERVE_MEMORY_MIB


class _Formatter(argparse.HelpFormatter):
    """Shows an option's default in --help where it has one worth showing."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, [], argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _alternatives(setting: str) -> str:
    """The values a setting allows, as --help shows them: from settings.CHOICES."""
    return " | ".join(str(v) for v in settings_mod.CHOICES[setting])


def _add_run_options(p: argparse.ArgumentParser) -> None:
    d = settings_mod.resolve()  # the packaged defaults, shown in --help
    p.add_argument("--scenario", help=f"{_alternatives('scenario')} (default: {d['scenario']})")
    p.add_argument("--controller", help=f"{' | '.join(BUILT_IN)} | a plugin (default: {d['controller']})")
    p.add_argument("--task", help=f"{_alternatives('task')} (default: {d['task']})")
    p.add_argument("--hybrid", help=f"{_alternatives('hybrid')} (default: {d['hybrid']})")
    p.add_argument("--duration", type=float, metavar="SECONDS", help=f"simulated time (default: {d['duration']:g})")
    p.add_argument("--dt", type=float, metavar="SECONDS", help=f"physics step, <= 0.001 (default: {d['dt']:g})")
    _add_config_option(p)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any setting of experiments/defaults.toml (dotted keys for tables)",
    )


def _add_config_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        metavar="NAME|PATH",
        help="an experiment TOML: a name in experiments/ (paper_sim, table) or a path of your own; "
        "applied after the scenario and preset, before --set",
    )


def _add_grid_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controllers", default=",".join(BUILT_IN), help="comma-separated list")
    p.add_argument("--duration", type=float, metavar="SECONDS", help="simulated time of every run")
    p.add_argument("--out", metavar="FOLDER", help="output folder (default: recordings/<kind>_<time>)")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.add_argument("--jobs", type=int, default=default_jobs(), help="worker processes (default: all cores)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a setting")
    _add_config_option(p)
    p.add_argument("--backend", default="local", help=f"{' | '.join(BACKENDS)}: a process pool here, or Dask")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: a scheduler address, or local:N")
    p.add_argument("--resume", action="store_true", help="skip runs already in the folder with the same settings")
    p.add_argument("--rerun-save", action="store_true", help="also save every run's Rerun stream (.rrd)")
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="N runs per cell with seeded disturbance phases (disturbance_seed 1..N)",
    )
    p.add_argument("--strict", action="store_true", help="exit 3 when a run ended in a fault")
    p.add_argument("--figure-format", default="png", metavar="|".join(FORMATS), help="file format of the figures")
    p.add_argument("--no-figures", action="store_true", help="write the tables and recordings only: a quicker grid")


def _add_tune_options(p: argparse.ArgumentParser) -> None:
    from puma_contact.grid import OBJECTIVES, RECORD

    p.add_argument("--controller", required=True, help=" | ".join(BUILT_IN))
    p.add_argument("--trials", type=int, required=True, metavar="N", help="the budget: trials that run to their end")
    p.add_argument("--objective", default="i_rse", help=f"the metric to minimise: {' | '.join(OBJECTIVES)}")
    _add_config_option(p)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a setting of every trial, or a gain's range: tune.CONTROLLER.GAIN=[low, high] as factors "
        "(experiments/search_space.toml)",
    )
    p.add_argument("--duration", type=float, metavar="SECONDS", help="simulated time of every trial")
    p.add_argument("--jobs", type=int, default=default_jobs(), help="trials at a time (default: all cores)")
    p.add_argument("--backend", default="local", help=f"{' | '.join(BACKENDS)}: a process pool here, or Dask")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: a scheduler address, or local:N")
    p.add_argument("--out", metavar="FOLDER", help="output folder (default: recordings/tune_<controller>_<time>)")
    p.add_argument("--resume", action="store_true", help="continue the study in --out")
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed (default: 0)")
    p.add_argument(
        "--record", default="metrics", help=f"{' | '.join(RECORD)}: metrics records the best trial, full every one"
    )


def _add_video_options(p: argparse.ArgumentParser, option: str, text: str) -> None:
    from puma_contact.recording import video

    p.add_argument(option, metavar="OUT.mp4", help=text)
    p.add_argument("--fps", type=float, default=video.DEFAULT_FPS, help="with --video: frames per second")
    p.add_argument("--camera", default=video.DEFAULT_CAMERA, help=f"with --video: {' | '.join(video.CAMERAS)}")
    p.add_argument("--size", default="{}x{}".format(*video.DEFAULT_SIZE), metavar="WxH", help="with --video: pixels")
    p.add_argument(
        "--jobs", type=int, default=default_jobs(), help="with --video: worker processes that draw the frames"
    )


def build_parser() -> argparse.ArgumentParser:
    from puma_contact import __version__

    parser = _Parser(
        prog="puma-contact",
        description=__doc__.splitlines()[0],
        epilog="What is simulated and how runs are scored: docs/experiment.md; the Python API: docs/api.md.",
    )
    parser.add_argument("--version", action="version", version=f"puma-contact {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run one experiment and record it")
    _add_run_options(run)
    run.add_argument("--out", metavar="PATH.mcap", help="recording path (default: recordings/<unique>.mcap)")
    run.add_argument("--force", action="store_true", help="overwrite an existing recording")
    run.add_argument("--rerun-spawn", action="store_true", help="stream live to a new Rerun viewer")
    run.add_argument(
        "--rerun-connect", metavar="URL", help="stream live to a running viewer (rerun+http://HOST:PORT/proxy)"
    )
    run.add_argument(
        "--rerun-serve",
        type=int,
        nargs="?",
        const=9876,
        metavar="PORT",
        help="serve the stream over gRPC on 127.0.0.1:PORT (default 9876) for a viewer to join",
    )
    run.add_argument(
        "--rerun-serve-wait", action="store_true", help="with --rerun-serve: keep serving after the run until Ctrl-C"
    )
    run.add_argument(
        "--rerun-serve-memory",
        type=int,
        metavar="MIB",
        help=f"with --rerun-serve: MiB of the stream the server keeps for late viewers, the oldest dropped first "
        f"(default {SERVE_MEMORY_MIB})",
    )
    run.add_argument("--rerun-save", metavar="PATH.rrd", help="save the Rerun stream to an .rrd file")
    run.add_argument(
        "--foxglove-serve",
        type=int,
        metavar="PORT",
        help="serve the run live to the Foxglove app on ws://127.0.0.1:PORT (same topics as the MCAP)",
    )
    run.add_argument(
        "--foxglove-serve-wait",
        action="store_true",
        help="with --foxglove-serve (default port 8765): wait for the first client before the run starts",
    )
    run.add_argument(
        "--realtime",
        nargs="?",
        const="1",
        metavar="FACTOR",
        help="pace the run to wall time for live viewers: 1 = real time (bare --realtime), 0.5 = half speed",
    )
    _add_video_options(run, "--video", "after the run, render it to this .mp4 file (offscreen, [video] extra)")
    run.set_defaults(func=cmd_run)
    compare = sub.add_parser("compare", help="run controllers x scenarios, write table and figures")
    _add_grid_options(compare)
    compare.add_argument(
        "--scenarios", default=",".join(map(str, settings_mod.CHOICES["scenario"])), help="comma-separated list"
    )
    compare.set_defaults(func=cmd_compare)
    sweep = sub.add_parser("sweep", help="run controllers over the values of one setting")
    _add_grid_options(sweep)
    sweep.add_argument("--param", required=True, help="the setting to sweep (as for --set)")
    sweep.add_argument("--values", required=True, help="comma-separated values")
    sweep.add_argument("--scenario", help=f"{_alternatives('scenario')} (default 1)")
    sweep.set_defaults(func=cmd_sweep)
    smoke = sub.add_parser("smoke", help="every controller, scenario and task briefly, with invariant checks")
    smoke.add_argument("--duration", type=float, default=0.5, metavar="SECONDS", help="per run (default 0.5)")
    smoke.add_argument("--junit", metavar="PATH.xml", help="write a JUnit XML report")
    smoke.add_argument("--out", metavar="FOLDER", help="keep the recordings here (default: a temporary folder)")
    _add_config_option(smoke)
    smoke.add_argument("--force", action="store_true", help="overwrite --junit and the recordings in --out")
    smoke.add_argument("--jobs", type=int, default=default_jobs(), help="worker processes (default: all cores)")
    smoke.set_defaults(func=cmd_smoke)
    replay = sub.add_parser("replay", help="show a .mcap or .rrd recording in Rerun")
    replay.add_argument("file", metavar="FILE", help="a .mcap recording of puma-contact, or an .rrd file")
    replay.add_argument("--spawn", action="store_true", help="open a Rerun viewer")
    replay.add_argument("--save", metavar="OUT.rrd", help="write an .rrd file (from a .mcap)")
    replay.add_argument("--connect", metavar="URL", help="send to a running viewer")
    replay.add_argument("--force", action="store_true", help="overwrite --save or --video")
    _add_video_options(replay, "--video", "render the recording to this .mp4 file (offscreen, [video] extra)")
    replay.set_defaults(func=cmd_replay)
    info = sub.add_parser("info", help="print the model summary")
    _add_run_options(info)
    info.set_defaults(func=cmd_info)
    tune = sub.add_parser("tune", help="tune one controller's gains (Optuna TPE), write best.toml and trials.csv")
    _add_tune_options(tune)
    tune.set_defaults(func=cmd_tune)
    shown = sub.add_parser("settings", help="print the resolved settings as TOML, with each value's source")
    _add_run_options(shown)
    shown.set_defaults(func=cmd_settings)
    feasible = sub.add_parser("feasibility", help="the largest d_scale any controller can track exactly (d_max)")
    _add_run_options(feasible)
    feasible.add_argument(
        "--out", metavar="FOLDER", help="for feasibility.json and .png (default: recordings/feasibility_<time>)"
    )
    feasible.add_argument("--force", action="store_true", help="overwrite feasibility.json in --out")
    feasible.set_defaults(func=cmd_feasibility)
    wall = sub.add_parser("wall-mjcf", help="print MJCF for a wall of stiffness k in N/m (docs/compliant-contact.md)")
    wall.add_argument("--k", type=float, required=True, help="stiffness, N/m")
    wall.add_argument("--damping", type=float, help="plate damping, N s/m (or --damping-ratio)")
    wall.add_argument("--damping-ratio", type=float, help="plate damping ratio (or --damping)")
    wall.add_argument("--mass", type=float, default=0.2, help="plate mass, kg")
    wall.add_argument("--travel", type=float, default=0.5, help="how far the plate can be pushed in, m")
    wall.add_argument("--two-sided", action="store_true", help="no stop at rest: the plate moves both ways")
    wall.add_argument("--normal", default="0,0,-1", help="the face's outward normal x,y,z")
    wall.add_argument("--at", default="0", help="the face's centre x,y,z in m, or a height h for (0, 0, h)")
    wall.add_argument("--size", default="0.5,0.5,0.005", help="plate half sizes x,y,z in m (z: half thickness)")
    wall.add_argument("--name", default="wall", help="the plate's body and geom name")
    wall.add_argument("--probe", metavar="GEOM", help="the probe geom: adds the contact pair and a force sensor")
    wall.set_defaults(func=cmd_wall_mjcf)
    return parser
