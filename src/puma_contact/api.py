"""The Python API: run experiments, read recordings, run grids, from a script or a notebook.

    import puma_contact
    result = puma_contact.run(scenario=2, d_scale=0.0, duration=5.0)
    a = result.arrays()            # {"t": (n,) s, "force": (n,) N, "q": (n, 3) rad, ...}

Units everywhere: SI (s, rad, rad/s, N, N m, m); settings as in experiments/defaults.toml.
See docs/api.md.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from puma_contact import settings as settings_mod
from puma_contact.experiment.loop import Experiment, RunResult
from puma_contact.experiment.runner import check_output, run_recorded
from puma_contact.grid.compare import GridOptions, run_compare, run_sweep
from puma_contact.plugins import register_controller
from puma_contact.recording.readback import Recording, StreamedRecording, read_recording, stream_recording
from puma_contact.recording.targets import RerunTargets


def resolved_settings(overrides: dict[str, Any] | None = None, **kwargs: Any) -> dict[str, Any]:
    """The resolved, validated settings of a run (defaults, scenario, preset, then overrides).

    `overrides` takes dotted keys ({"wall.k_e": 300}); keyword arguments take plain ones
    (scenario=2, d_scale=0.0). A bad value raises SettingsError naming it."""
    return settings_mod.resolve(overrides=dict(overrides or {}, **kwargs))


def run(
    overrides: dict[str, Any] | None = None,
    *,
    controller: str | type | None = None,
    out: str | Path | None = None,
    force: bool = False,
    keep_rows: bool = True,
    progress: Callable[[int], None] | None = None,
    rerun: RerunTargets | None = None,
    **kwargs: Any,
) -> RunResult:
    """Run one experiment and return its RunResult (metrics, status, and the rows if kept).

    - overrides / kwargs: settings, as for `resolved_settings()`.
    - controller: a built-in or plugin name, or a controller class (HybridController's
      interface; it is registered under its `name` attribute).
    - out: write the MCAP recording there (refused if it exists, unless force); without it
      nothing is written.
    - progress(ticks_done) is called once per recorded block; rerun streams to Rerun (needs out).
    """
    chosen = dict(overrides or {}, **kwargs)
    if isinstance(controller, type):
        chosen["controller"] = register_controller(controller)
    elif controller is not None:
        chosen["controller"] = controller
    s = settings_mod.resolve(overrides=chosen)
    if out is None:
        return Experiment(s).simulate(keep_rows=keep_rows, progress=progress)
    path = Path(out)
    check_output(path, force)
    return run_recorded(s, path, keep_rows=keep_rows, progress=progress, rerun=rerun)


__all__ = [
    "GridOptions",
    "Recording",
    "RerunTargets",
    "RunResult",
    "StreamedRecording",
    "read_recording",
    "register_controller",
    "resolved_settings",
    "run",
    "run_compare",
    "run_sweep",
    "stream_recording",
]
